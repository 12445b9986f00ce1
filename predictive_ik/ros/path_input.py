"""Validation of a nav_msgs/Path for the IK node (message fields in, arrays out).

Every rejection raises :class:`~predictive_ik.errors.BadInput` naming the offending message
``field`` and ``value``, so that the node can log them and show them in its status.

* positions are the geometric path, orientations are ignored (3-D position task);
* ``t_i = stamp_i - stamp_0`` must increase strictly; ``T_tot = t_(N-1)`` [s];
* consecutive poses closer than ``DUPLICATE_DISTANCE`` are merged (a dwell in the stamps
  carries no geometry).

The path built from the points (knot thinning, spline, approach) is
``predictive_ik.paths.resample``'s; the reachability check ``predictive_ik.robot``'s.
"""
from typing import NamedTuple

import numpy as np

from predictive_ik.errors import BadInput

NS_PER_S = 1_000_000_000
#: Consecutive path points closer than this are merged [m] (well below any path error of
#: interest, above SplinePath's own 1e-9 m duplicate test).
DUPLICATE_DISTANCE = 1e-6

__all__ = ['BadInput', 'DUPLICATE_DISTANCE', 'PathRequest', 'parse_path']


class PathRequest(NamedTuple):
    """A validated Path: positions [m] (N, 3), relative stamps [s] (N,), identity key."""

    points: np.ndarray
    t: np.ndarray
    t_tot: float
    key: tuple


def parse_path(msg, frame_id: str, max_points: int) -> PathRequest:
    """Validate a nav_msgs/Path and read its positions [m] and relative stamps [s].

    Raises:
        BadInput: wrong frame, fewer than 2 or more than ``max_points`` poses, non-finite
            coordinates, stamps that do not increase strictly, all poses at one position.
    """
    if msg.header.frame_id != frame_id:
        raise BadInput('Path.header.frame_id', msg.header.frame_id, f'expected {frame_id!r}')
    n = len(msg.poses)
    if n < 2:
        raise BadInput('len(Path.poses)', n, 'a path needs at least 2 poses')
    if n > max_points:
        raise BadInput('len(Path.poses)', n, f'more than max_path_points = {max_points}')
    pts = np.empty((n, 3))
    ns = np.empty(n, dtype=np.int64)
    for i, ps in enumerate(msg.poses):
        p = ps.pose.position
        pts[i] = (p.x, p.y, p.z)
        ns[i] = ps.header.stamp.sec * NS_PER_S + ps.header.stamp.nanosec
        if ps.header.frame_id not in ('', frame_id):
            raise BadInput(f'Path.poses[{i}].header.frame_id', ps.header.frame_id,
                           f'expected {frame_id!r} (or empty)')
    bad = np.argwhere(~np.isfinite(pts))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise BadInput(f'Path.poses[{i}].pose.position.{"xyz"[j]}', float(pts[i, j]),
                       'coordinates must be finite')
    steps = np.diff(ns)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise BadInput(f'Path.poses[{i}].header.stamp', (ns[i] - ns[0]) / NS_PER_S,
                       f'not after poses[{i - 1}] at {(ns[i - 1] - ns[0]) / NS_PER_S} s '
                       '(stamps must increase strictly)')
    gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate(([True], gaps > DUPLICATE_DISTANCE))
    if keep.sum() < 2:
        raise BadInput('Path.poses[*].pose.position', pts[0].tolist(),
                       'all poses are at the same position')
    t = (ns - ns[0]) / NS_PER_S
    key = (frame_id, int(ns[0]), pts.tobytes(), ns.tobytes())
    # a dwell keeps the last stamp of the repeated point's run (the end time stays T_tot)
    return PathRequest(pts[keep], t[keep], float(t[-1]), key)
