"""Paths built from sampled points: knot thinning, approach lines, the rest of a trajectory.

* two distinct points give a straight :class:`~predictive_ik.paths.line.LinePath`, more a
  C^2 :class:`~predictive_ik.paths.SplinePath` through at most ``max_knots`` of them (chosen
  evenly along the chord length, first and last always kept): the spline's arc-length table
  costs about 0.5 ms a knot to build, so dense paths (``send_path`` samples every 5 mm) are
  thinned;
* an approach is a straight line at a given peak speed under the timing law (27);
* the rest of an interrupted trajectory is resampled from its arc length at sigma to its end.
"""
import math
from typing import Optional

import numpy as np

from predictive_ik.paths.geometric import GeometricPath
from predictive_ik.paths.line import LinePath
from predictive_ik.paths.sampled import SampledTrajectory
from predictive_ik.paths.spline import SplinePath
from predictive_ik.paths.trajectory import Trajectory

#: Ratio between the duration and the peak speed of the quintic timing law (27):
#: max |x'| = 15 L / (8 T), so T = APPROACH_TIME_FACTOR * L / v_max.
APPROACH_TIME_FACTOR = 15.0 / 8.0
#: Shortest approach segment [s] (50 IK periods: keeps the approach's jerk moderate).
MIN_APPROACH_TIME = 0.05
#: Knot intervals of an approach's table (exact for a line under the quintic law (27)).
APPROACH_TABLE_INTERVALS = 8
#: Spacing of the samples that define the remaining part of an interrupted path [m]
#: (that of send_path).
RESUME_SPACING = 0.005
#: Shortest remaining path worth resuming [m].
MIN_RESUME_LENGTH = 1e-4


def thin_indices(points: np.ndarray, max_knots: int) -> np.ndarray:
    """Return indices of at most ``max_knots`` points spread evenly along the chord length.

    The first and last points are always kept; with ``len(points) <= max_knots`` all are.
    """
    n = len(points)
    if n <= max_knots:
        return np.arange(n)
    chord = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
    wanted = np.linspace(0.0, chord[-1], max_knots)
    idx = np.unique(np.searchsorted(chord, wanted).clip(0, n - 1))
    idx[0], idx[-1] = 0, n - 1
    return np.unique(idx)


def geometric_path(points: np.ndarray, max_knots: int) -> GeometricPath:
    """Return a LinePath for 2 points, else a SplinePath through the thinned points."""
    if len(points) == 2:
        return LinePath(points[0], points[1])
    idx = thin_indices(points, max_knots)
    if len(idx) == 2:
        return LinePath(points[0], points[-1])
    return SplinePath(points[idx])


def approach_trajectory(start, end, speed: float) -> Trajectory:
    """Straight line from ``start`` to ``end`` [m] whose peak speed is ``speed`` [m/s].

    T = max(15 d / (8 v), MIN_APPROACH_TIME) for the timing law (27).
    """
    line = LinePath(start, end)
    return Trajectory(line, max(APPROACH_TIME_FACTOR * line.length / speed, MIN_APPROACH_TIME))


def remaining_trajectory(traj: Trajectory, sigma: float, max_knots: int) -> Optional[Trajectory]:
    """Return the part of ``traj`` after nominal time ``sigma`` [s].

    It is a new trajectory from rest, sampled every ``RESUME_SPACING`` from l(sigma) to L;
    duration T_tot (L - l) / L (the same mean speed). None when less than
    ``MIN_RESUME_LENGTH`` remains.
    """
    L = traj.length
    ell0 = float(traj.ell(min(max(sigma, 0.0), traj.duration)))
    rest = L - ell0
    if rest < MIN_RESUME_LENGTH:
        return None
    k = min(max(2, math.ceil(rest / RESUME_SPACING) + 1), max_knots)
    pts = traj.path.points(np.linspace(ell0, L, k))
    return Trajectory(geometric_path(pts, max_knots), traj.duration * rest / L)


def approach_table(start, end, speed: float, threshold: float) -> Optional[SampledTrajectory]:
    """Return the approach line from ``start`` to ``end`` [m] as a table, None when short.

    None when |end - start| <= ``threshold`` [m] (the CLIK term (19) removes such offsets);
    else :func:`approach_trajectory` at peak speed ``speed`` [m/s], tabulated with
    APPROACH_TABLE_INTERVALS knot intervals.
    """
    if float(np.linalg.norm(np.asarray(end) - start)) <= threshold:
        return None
    approach = approach_trajectory(start, end, speed)
    return SampledTrajectory(approach, approach.duration / APPROACH_TABLE_INTERVALS)
