"""Euclidean distance from points to the closest point of a geometric path.

This is the path error of Tables I and II ("Euclidean distance with respect to the closest
point on the desired path").

Generic method (any :class:`GeometricPath`):

1. coarse search: the path is sampled every ``spacing`` metres of arc length and the
   ``N_CANDIDATES`` nearest samples of each point are found with a k-d tree (memory O(N +
   samples));
2. refinement: golden-section search of |c(u) - x|^2 in the path's native parameter u over the
   two sample intervals around the nearest sample (clamped to the path's ends), run until the
   bracket is below ``GOLDEN_TOLERANCE`` of the native range; the same is done around each
   candidate that is not within ``N_CANDIDATES`` samples of a nearer one (another part of the
   path: the start of a closed curve whose end was nearest, or each branch through a
   crossing), and the smallest distance is kept. Refining only the two nearest parts measured
   a point 0.49 mm before the end of a 3:2 Lissajous curve (three branches through its centre)
   0.41 mm off the path, to the middle branch, where it was 6e-7 m.

The distance is second order in the location error, so it is accurate to rounding once the
minimiser is bracketed; the coarse step can only pick a wrong bracket when two distinct parts
of the path are within about spacing^2 * curvature of the same distance, which then bounds
the error too.

Paths with a closed form (the circle) use it unless ``method='generic'``.
"""
import math
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from predictive_ik.errors import InputError
from predictive_ik.paths.geometric import GeometricPath

# Coarse sample spacing along the path [m]; 1 mm keeps spacing^2 * curvature below 1e-7 m for
# curvature radii above ~1 cm (X2's smallest is about 8 mm).
DEFAULT_SPACING = 1e-3
# Fewest coarse samples, whatever the length.
MIN_SAMPLES = 64
# Nearest samples looked at per point in the coarse search.
N_CANDIDATES = 6
# Golden-section stop: bracket width relative to the native range.
GOLDEN_TOLERANCE = 1e-12
# Safety cap on the golden-section iterations (about 45 are needed).
MAX_GOLDEN_ITERATIONS = 200
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
_METHODS = ('auto', 'exact', 'generic')


class ClosestPoints(NamedTuple):
    """Closest points of a path to query points X (N, 3)."""

    distance: np.ndarray  # (N,) [m]
    ell: np.ndarray       # (N,) arc length of the closest point [m]
    point: np.ndarray     # (N, 3) closest point [m]


def _check_points(X) -> np.ndarray:
    arr = np.asarray(X, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f'X must have shape (N, 3), got {np.shape(X)}')
    if not np.all(np.isfinite(arr)):
        raise InputError('X must be finite, got non-finite entries')
    return arr


def _native_points(path: GeometricPath, u: np.ndarray) -> np.ndarray:
    out = np.empty((u.shape[0], 3))
    path.native_evaluate(u, out)
    return out


def closest_points(path: GeometricPath, X, spacing: float = DEFAULT_SPACING) -> ClosestPoints:
    """Closest point of ``path`` to each row of X (N, 3) [m], generic method (see module doc).

    Ties (a point equidistant from several parts of the path, e.g. the centre of a circle or
    a circle of several turns) return one of them.
    """
    X = _check_points(X)
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise InputError(f'spacing must be > 0, got {spacing!r}')
    n_samples = max(MIN_SAMPLES, int(math.ceil(path.length / spacing)) + 1)
    u_samples = path.native_of_ell(np.linspace(0.0, path.length, n_samples))
    P = _native_points(path, u_samples)
    # Nearest samples (k-d tree); besides the nearest, the nearest one more than k samples
    # away from it along the path is refined too, so that a point close to two parts of the
    # path (the start and end of a closed curve, overlapping turns) gets both.
    k = min(N_CANDIDATES, n_samples)
    _, idx = cKDTree(P).query(X, k=k)
    idx = idx.reshape(X.shape[0], k)
    # a candidate is refined unless a nearer one lies within k samples of it (the same part)
    near = np.abs(idx[:, :, None] - idx[:, None, :]) <= k           # (N, k, k)
    own = ~np.any(np.tril(near, -1), axis=2)                        # (N, k): first of its part
    own[:, 0] = False                                               # the nearest: below
    rows, cols = np.nonzero(own)
    best = np.concatenate((idx[:, 0], idx[rows, cols]))
    Xq = np.concatenate((X, X[rows]))
    lo = u_samples[np.maximum(best - 1, 0)]
    hi = u_samples[np.minimum(best + 1, n_samples - 1)]
    u0, u1 = path.native_range()
    tol = GOLDEN_TOLERANCE * (u1 - u0)

    def f(u):
        diff = _native_points(path, u) - Xq
        return np.einsum('ij,ij->i', diff, diff)

    c = hi - _INV_PHI * (hi - lo)
    d = lo + _INV_PHI * (hi - lo)
    fc, fd = f(c), f(d)
    for _ in range(MAX_GOLDEN_ITERATIONS):
        if np.max(hi - lo) <= tol:
            break
        left = fc < fd                       # keep [lo, d], else keep [c, hi]
        lo = np.where(left, lo, c)
        hi = np.where(left, d, hi)
        # The surviving interior point is reused; only the other one is evaluated.
        new_c = np.where(left, hi - _INV_PHI * (hi - lo), d)
        new_d = np.where(left, c, lo + _INV_PHI * (hi - lo))
        f_new = f(np.where(left, new_c, new_d))
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
        c, d = new_c, new_d
    u_best = np.where(fc <= fd, c, d)
    pts = _native_points(path, u_best)
    dist = np.linalg.norm(pts - Xq, axis=1)
    N = X.shape[0]
    if rows.size:
        # per point, its nearest other part (rows is sorted): the first of each run by distance
        order = np.lexsort((dist[N:], rows))
        lead = order[np.r_[True, rows[order][1:] != rows[order][:-1]]]
        i, j = rows[lead], N + lead
        pick = dist[j] < dist[i]
        i, j = i[pick], j[pick]
        dist[i], u_best[i], pts[i] = dist[j], u_best[j], pts[j]
    return ClosestPoints(dist[:N], path.ell_of_native(u_best[:N]), pts[:N])


def distance_to_path(path: GeometricPath, X, method: str = 'auto',
                     spacing: float = DEFAULT_SPACING) -> np.ndarray:
    """Distance [m] from each row of X (N, 3) [m] to the closest point of ``path``, (N,).

    Args:
        path: the geometric path.
        X: query points (N, 3) (or one point (3,)) [m].
        method: 'auto' (closed form if the path has one, else generic), 'exact' (closed form,
            InputError if none) or 'generic' (sampling + golden section, see module doc).
        spacing: coarse sample spacing of the generic method [m].
    """
    if method not in _METHODS:
        raise InputError(f'method must be one of {_METHODS}, got {method!r}')
    X = _check_points(X)
    if method != 'generic':
        exact = path.exact_distance(X)
        if exact is not None:
            return exact
        if method == 'exact':
            raise InputError(f'method exact: {type(path).__name__} has no closed-form distance')
    return closest_points(path, X, spacing).distance
