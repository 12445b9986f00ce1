"""Validation of the IK node's inputs and of the paths built from them.

The inputs are nav_msgs/Path and sensor_msgs/JointState.

Every rejection raises :class:`BadInput` (an :class:`~predictive_ik.errors.InputError`) that
carries the offending message ``field`` and ``value`` so that the node can log them and show
them in its status.

Path handling (see :func:`parse_path`, :func:`build_path`):

* positions are the geometric path, orientations are ignored (3-D position task);
* ``t_i = stamp_i - stamp_0`` must increase strictly; ``T_tot = t_(N-1)`` [s];
* consecutive poses closer than ``DUPLICATE_DISTANCE`` are merged (a dwell in the stamps
  carries no geometry);
* two distinct points give a straight :class:`LinePath`, more a C^2
  :class:`~predictive_ik.paths.SplinePath` through at most ``max_knots`` of them (chosen evenly
  along the chord length, first and last always kept): the spline's arc-length table costs
  about 0.5 ms a knot to build, so dense paths (``send_path`` samples every 5 mm) are thinned;
* the trajectory is ``x(sigma) = p(L eta(sigma))`` with the timing law (27) of duration T_tot,
  the same law ``send_path`` samples its stamps from; intermediate stamps are only checked.
"""
import math
from typing import Any, NamedTuple, Optional, Sequence

import numpy as np

from predictive_ik.errors import InputError, UnreachableError
from predictive_ik.paths import GeometricPath, SplinePath, Trajectory
from predictive_ik.paths.geometric import PERTURBATION_AMPLITUDE

NS_PER_S = 1_000_000_000
#: Consecutive path points closer than this are merged [m] (well below any path error of
#: interest, above SplinePath's own 1e-9 m duplicate test).
DUPLICATE_DISTANCE = 1e-6
#: Ratio between the duration and the peak speed of the quintic timing law (27):
#: max |x'| = 15 L / (8 T), so T = APPROACH_TIME_FACTOR * L / v_max.
APPROACH_TIME_FACTOR = 15.0 / 8.0
#: Shortest approach segment [s] (50 IK periods: keeps the approach's jerk moderate).
MIN_APPROACH_TIME = 0.05
#: Spacing of the samples that define the remaining part of an interrupted path [m]
#: (that of send_path).
RESUME_SPACING = 0.005
#: Shortest remaining path worth resuming [m].
MIN_RESUME_LENGTH = 1e-4


class BadInput(InputError):
    """A rejected input; ``field`` names the message field, ``value`` its offending value."""

    def __init__(self, field: str, value: Any, reason: str):
        self.field, self.value, self.reason = field, value, reason
        super().__init__(f'{field} = {value!r}: {reason}')


class PathRequest(NamedTuple):
    """A validated Path: positions [m] (N, 3), relative stamps [s] (N,), identity key."""

    points: np.ndarray
    t: np.ndarray
    t_tot: float
    key: tuple


# --- geometry ---------------------------------------------------------------------------------

class LinePath(GeometricPath):
    """The straight segment p(l) = a + l (b - a) / |b - a|, l in [0, |b - a|] [m]."""

    def __init__(self, start, end):
        self._a = np.array(start, dtype=float).reshape(3)
        self._b = np.array(end, dtype=float).reshape(3)
        d = self._b - self._a
        self._L = float(np.linalg.norm(d))
        if not (math.isfinite(self._L) and self._L > 0.0):
            raise InputError(f'LinePath needs two distinct finite points, got {start!r}, {end!r}')
        self._t = d / self._L

    @property
    def length(self) -> float:
        return self._L

    def evaluate_into(self, ells, out_p, out_t=None, out_k=None) -> None:
        ell = np.clip(ells, 0.0, self._L)
        np.multiply(ell[:, None], self._t, out=out_p)
        out_p += self._a
        if out_t is not None:
            out_t[:] = self._t
        if out_k is not None:
            out_k[:] = 0.0

    def perturbed(self, rng: np.random.Generator,
                  amplitude: float = PERTURBATION_AMPLITUDE) -> 'LinePath':
        return LinePath(self._a + rng.uniform(-amplitude, amplitude, 3),
                        self._b + rng.uniform(-amplitude, amplitude, 3))

    def parameters(self) -> dict:
        return {'start': self._a.tolist(), 'end': self._b.tolist()}

    def exact_distance(self, X) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        ell = np.clip((X - self._a) @ self._t, 0.0, self._L)
        return np.linalg.norm(X - self._a - ell[:, None] * self._t, axis=1)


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


# --- nav_msgs/Path ----------------------------------------------------------------------------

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


def check_reachable(kin, robot, points: np.ndarray, samples: int, q_seed,
                    static_ik) -> np.ndarray:
    """Run static IK (elbow up) at the first, the last and ``samples`` evenly spread points.

    Args:
        kin: a Kinematics owned by the caller's thread.
        robot: RobotConfig (limits).
        points: (N, 3) [m].
        samples: interior samples checked [-].
        q_seed: seed of the first solve [rad]; each solve seeds the next.
        static_ik: the solver (``predictive_ik.robot.static_ik.static_ik``).

    Returns:
        The indices checked.

    Raises:
        BadInput: the first point that static IK cannot reach within the joint limits.
    """
    n = len(points)
    idx = np.unique(np.round(np.linspace(0, n - 1, samples + 2)).astype(int))
    q = q_seed
    for i in idx:
        try:
            q = static_ik(kin, robot, points[i], q_seed=q)
        except UnreachableError as exc:
            raise BadInput(f'Path.poses[{int(i)}].pose.position', points[i].tolist(),
                           f'outside the reachable workspace ({exc})') from exc
    return idx


# --- sensor_msgs/JointState -------------------------------------------------------------------

class JointStateCheck:
    """Reads a JointState into (q, qd) in URDF order and checks it against the limits.

    Hot path (1 kHz): the arrays are preallocated; detailed messages are built only on failure.

    Args:
        mapper: a :class:`~predictive_ik.ros.conversions.JointStateMapper`.
        q_min, q_max: position limits [rad], (n,).
        qd_max: speed limits [rad/s], (n,).
        position_slack: accepted excess over the position limits [rad].
        velocity_slack: accepted relative excess over the speed limits [-].
    """

    def __init__(self, mapper, q_min, q_max, qd_max, position_slack: float,
                 velocity_slack: float):
        self.mapper = mapper
        self.names = mapper.joint_names
        n = mapper.n
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self._lo = np.asarray(q_min, dtype=float) - position_slack
        self._hi = np.asarray(q_max, dtype=float) + position_slack
        self._vmax = np.asarray(qd_max, dtype=float) * (1.0 + velocity_slack)
        self._bad = np.zeros(n, dtype=bool)
        self._tmp = np.zeros(n, dtype=bool)
        self._absqd = np.zeros(n)

    def read(self, msg) -> None:
        """Fill ``q`` [rad] and ``qd`` [rad/s] (0 when absent) from ``msg``.

        Raises:
            BadInput: missing joints, wrong array lengths, non-finite values, positions or
                speeds outside the limits.
        """
        try:
            _, qd = self.mapper.read(msg, self.q, self.qd)
        except InputError as exc:
            field, value = self._structure_problem(msg)
            raise BadInput(field, value, str(exc)) from exc
        if qd is None:
            self.qd[:] = 0.0
        if not math.isfinite(float(self.q.sum()) + float(self.qd.sum())):
            for name, arr in (('position', self.q), ('velocity', self.qd)):
                bad = np.flatnonzero(~np.isfinite(arr))
                if bad.size:
                    k = int(bad[0])
                    raise BadInput(f'JointState.{name}[{self.names[k]}]', float(arr[k]),
                                   'must be finite')
        np.less(self.q, self._lo, out=self._bad)
        np.greater(self.q, self._hi, out=self._tmp)
        self._bad |= self._tmp
        if self._bad.any():
            k = int(np.flatnonzero(self._bad)[0])
            raise BadInput(f'JointState.position[{self.names[k]}]', float(self.q[k]),
                           f'outside the joint limits [{self._lo[k]:.4g}, {self._hi[k]:.4g}] rad')
        np.abs(self.qd, out=self._absqd)
        np.greater(self._absqd, self._vmax, out=self._bad)
        if self._bad.any():
            k = int(np.flatnonzero(self._bad)[0])
            raise BadInput(f'JointState.velocity[{self.names[k]}]', float(self.qd[k]),
                           f'above the speed limit {self._vmax[k]:.4g} rad/s')

    def _structure_problem(self, msg):
        names = list(msg.name)
        missing = [n for n in self.names if n not in names]
        if len(set(names)) != len(names):
            return 'JointState.name', names
        if missing:
            return 'JointState.name', names
        for field in ('position', 'velocity'):
            values = getattr(msg, field)
            if len(values) != len(names) and not (field == 'velocity' and len(values) == 0):
                return f'len(JointState.{field})', len(values)
        return 'JointState', names


def first_far_joint(a: np.ndarray, b: np.ndarray, names: Sequence[str]):
    """(name, |a - b|) of the joint where a and b differ most [rad]."""
    d = np.abs(a - b)
    k = int(np.argmax(d))
    return names[k], float(d[k])
