"""Path through a list of 3-D points: C^2 cubic spline, re-parameterised by arc length."""
import numpy as np
from scipy.interpolate import CubicSpline

from predictive_ik.paths.arclength import ArcLengthPath
from predictive_ik.paths.geometric import PERTURBATION_AMPLITUDE
from predictive_ik.paths.validation import check_points, check_positive

# Table segments per knot interval, and at least this many in total (see arclength.py).
SPLINE_SEGMENTS_PER_INTERVAL = 64
SPLINE_MIN_SEGMENTS = 4096
# Consecutive points closer than this are rejected as duplicates [m].
MIN_POINT_DISTANCE = 1e-9


class SplinePath(ArcLengthPath):
    """C^2 cubic spline through ``points`` (scipy ``CubicSpline``, not-a-knot ends).

    The spline c(u) is parameterised by the cumulative chord length u_j = sum |P_j - P_{j-1}|
    [m] at the points P_j, then re-parameterised by its true arc length (see arclength.py).
    Two points give the straight segment, three a parabola.

    Args:
        points: (n, 3) [m], n >= 2, no two consecutive points equal.
    """

    def __init__(self, points):
        self._P = check_points(points, 'points', min_distance=MIN_POINT_DISTANCE)
        chords = np.linalg.norm(np.diff(self._P, axis=0), axis=1)
        knots = np.concatenate(([0.0], np.cumsum(chords)))
        self._knots = knots
        self._cs = CubicSpline(knots, self._P, axis=0)
        self._cs1 = self._cs.derivative(1)
        self._cs2 = self._cs.derivative(2)
        per = max(SPLINE_SEGMENTS_PER_INTERVAL,
                  -(-SPLINE_MIN_SEGMENTS // (len(knots) - 1)))
        self._build_table(knots, per)

    def native_evaluate(self, u, out_p, out_d1=None, out_d2=None) -> None:
        """Evaluate the spline and its derivatives in the chord-length parameter u [m]."""
        out_p[...] = self._cs(u)
        if out_d1 is not None:
            out_d1[...] = self._cs1(u)
        if out_d2 is not None:
            out_d2[...] = self._cs2(u)

    @property
    def control_points(self) -> np.ndarray:
        """The interpolated points (n, 3) [m]."""
        return self._P

    def parameters(self) -> dict:
        return {'points': self._P.tolist()}

    def perturbed(self, rng: np.random.Generator,
                  amplitude: float = PERTURBATION_AMPLITUDE) -> 'SplinePath':
        """Every coordinate of every point shifted by U(-a, a) [m] (row-major draw order)."""
        amplitude = check_positive(amplitude, 'amplitude')
        return SplinePath(self._P + rng.uniform(-amplitude, amplitude, size=self._P.shape))
