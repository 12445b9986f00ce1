"""Message <-> numpy conversions: JointState, JointTrajectoryPoint, nav_msgs/Path, durations.

All arrays are ordered as the URDF joints (``robot.joints`` in the config); messages may list
joints in any order and carry extra joints, which are ignored. Times are SI seconds unless a
name says ``_ns``.
"""
import array
from typing import NamedTuple, Optional, Sequence, Tuple

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from predictive_ik.errors import InputError

NS_PER_S = 1_000_000_000  #: nanoseconds per second


# --- time -------------------------------------------------------------------------------------

def seconds_to_duration(t: float, msg: Optional[Duration] = None) -> Duration:
    """builtin_interfaces/Duration of ``t`` [s] (negative values keep sec < 0, nanosec >= 0)."""
    msg = Duration() if msg is None else msg
    ns = int(round(t * NS_PER_S))
    msg.sec, msg.nanosec = divmod(ns, NS_PER_S)
    return msg


def duration_to_seconds(msg) -> float:
    """Seconds [s] of a builtin_interfaces Duration or Time: ``sec + nanosec * 1e-9``."""
    return msg.sec + msg.nanosec / NS_PER_S


def ns_to_time(t_ns: int, msg: Optional[Time] = None) -> Time:
    """builtin_interfaces/Time of ``t_ns`` [ns] since the clock's epoch."""
    msg = Time() if msg is None else msg
    msg.sec, msg.nanosec = divmod(int(t_ns), NS_PER_S)
    return msg


def time_to_ns(msg) -> int:
    """Nanoseconds [ns] of a builtin_interfaces Time or Duration."""
    return msg.sec * NS_PER_S + msg.nanosec


time_to_seconds = duration_to_seconds


def _doubles(values) -> array.array:
    """``array('d')`` of ``values`` via a byte copy (the fast path of rclpy's setters)."""
    return array.array('d', np.ascontiguousarray(values, dtype=float).tobytes())


# --- JointState -------------------------------------------------------------------------------

def _check_length(field: str, values, n_names: int, allow_empty: bool = True) -> None:
    if len(values) != n_names and not (allow_empty and len(values) == 0):
        raise InputError(f'JointState.{field} has {len(values)} entries for {n_names} names')


class JointStateMapper:
    """Reads JointState messages into arrays ordered as ``joint_names``.

    The index map from a message's name list to ``joint_names`` is cached and rebuilt only
    when the names change, so the 1 kHz path costs one fancy-indexing copy per field.
    """

    def __init__(self, joint_names: Sequence[str]):
        """Set up the mapper for ``joint_names``.

        Args:
            joint_names: wanted joint order (URDF order).
        """
        self.joint_names = tuple(joint_names)
        if len(set(self.joint_names)) != len(self.joint_names):
            raise InputError(f'joint_names has duplicates: {list(self.joint_names)}')
        self._names = None
        self._index = np.zeros(len(self.joint_names), dtype=np.intp)

    @property
    def n(self) -> int:
        """Number of mapped joints."""
        return len(self.joint_names)

    def _update_index(self, names) -> None:
        names = list(names)
        if names == self._names:
            return
        lookup = {name: k for k, name in enumerate(names)}
        if len(lookup) != len(names):
            raise InputError(f'JointState.name has duplicates: {names}')
        missing = [name for name in self.joint_names if name not in lookup]
        if missing:
            raise InputError(f'JointState.name lacks joints {missing} (got {names})')
        self._index[:] = [lookup[name] for name in self.joint_names]
        self._names = names

    def read(self, msg: JointState, q_out: Optional[np.ndarray] = None,
             qd_out: Optional[np.ndarray] = None) -> Tuple[np.ndarray, Optional[np.ndarray]]:
        """Positions q [rad] and velocities qd [rad/s] of ``msg`` in ``joint_names`` order.

        Args:
            msg: the JointState.
            q_out: (n,) array written in place (allocated when None).
            qd_out: (n,) array for the velocities (allocated when None).

        Returns:
            ``(q, qd)``; ``qd`` is None when the message carries no velocities.

        Raises:
            InputError: missing joints, or position/velocity lengths that differ from the names.
        """
        self._update_index(msg.name)
        _check_length('position', msg.position, len(msg.name), allow_empty=False)
        _check_length('velocity', msg.velocity, len(msg.name))
        q = np.empty(self.n) if q_out is None else q_out
        np.take(np.asarray(msg.position, dtype=float), self._index, out=q)
        if len(msg.velocity) == 0:
            return q, None
        qd = np.empty(self.n) if qd_out is None else qd_out
        np.take(np.asarray(msg.velocity, dtype=float), self._index, out=qd)
        return q, qd


def joint_state_to_arrays(msg: JointState, joint_names: Sequence[str]
                          ) -> Tuple[np.ndarray, Optional[np.ndarray]]:
    """One-off version of :meth:`JointStateMapper.read`: ``(q [rad], qd [rad/s] or None)``."""
    return JointStateMapper(joint_names).read(msg)


def arrays_to_joint_state(joint_names: Sequence[str], q, qd=None, effort=None,
                          stamp_ns: Optional[int] = None,
                          msg: Optional[JointState] = None) -> JointState:
    """Build a JointState with ``name = joint_names``, position q [rad], velocity qd [rad/s].

    Args:
        joint_names: names, same length as q.
        q, qd, effort: (n,) arrays; qd and effort may be None (left empty).
        stamp_ns: header stamp [ns] (left unchanged when None).
        msg: message to fill in place (its name list is set only when it differs).
    """
    n = len(joint_names)
    for field, values in (('position', q), ('velocity', qd), ('effort', effort)):
        if values is not None and len(values) != n:
            raise InputError(f'{field} has {len(values)} entries for {n} joint names')
    msg = JointState() if msg is None else msg
    if len(msg.name) != n or list(msg.name) != list(joint_names):
        msg.name = list(joint_names)
    msg.position = _doubles(q)
    if qd is not None:
        msg.velocity = _doubles(qd)
    if effort is not None:
        msg.effort = _doubles(effort)
    if stamp_ns is not None:
        ns_to_time(stamp_ns, msg.header.stamp)
    return msg


# --- JointTrajectoryPoint ---------------------------------------------------------------------

def arrays_to_trajectory_point(q, qd=None, qdd=None, time_from_start: float = 0.0,
                               msg: Optional[JointTrajectoryPoint] = None
                               ) -> JointTrajectoryPoint:
    """Build a JointTrajectoryPoint (URDF joint order).

    It has positions q [rad], velocities qd [rad/s], accelerations qdd [rad/s^2] and
    ``time_from_start`` [s].

    Raises:
        InputError: qd or qdd of another length than q.
    """
    n = len(q)
    for field, values in (('velocities', qd), ('accelerations', qdd)):
        if values is not None and len(values) != n:
            raise InputError(f'{field} has {len(values)} entries, positions has {n}')
    msg = JointTrajectoryPoint() if msg is None else msg
    msg.positions = _doubles(q)
    if qd is not None:
        msg.velocities = _doubles(qd)
    if qdd is not None:
        msg.accelerations = _doubles(qdd)
    seconds_to_duration(time_from_start, msg.time_from_start)
    return msg


def trajectory_point_to_arrays(msg: JointTrajectoryPoint, n: int, q_out=None, qd_out=None,
                               qdd_out=None) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q_ref, qd_ref, qdd_ref)`` of a joint command; absent velocities/accelerations -> 0.

    Args:
        msg: the command.
        n: expected number of joints.
        q_out, qd_out, qdd_out: (n,) arrays written in place (allocated when None).

    Raises:
        InputError: positions not of length n, velocities/accelerations neither empty nor n,
            or non-finite values.
    """
    if len(msg.positions) != n:
        raise InputError(f'JointTrajectoryPoint.positions has {len(msg.positions)} entries, '
                         f'expected {n}')
    outs = []
    for field, out in (('positions', q_out), ('velocities', qd_out),
                       ('accelerations', qdd_out)):
        values = getattr(msg, field)
        out = np.empty(n) if out is None else out
        if len(values) == 0:
            out[:] = 0.0
        elif len(values) == n:
            out[:] = values
        else:
            raise InputError(f'JointTrajectoryPoint.{field} has {len(values)} entries, '
                             f'expected 0 or {n}')
        if not np.all(np.isfinite(out)):
            raise InputError(f'JointTrajectoryPoint.{field} is not finite: {list(values)}')
        outs.append(out)
    return tuple(outs)


# --- nav_msgs/Path ----------------------------------------------------------------------------

class PathPoints(NamedTuple):
    """The positions and nominal times of a nav_msgs/Path."""

    points: np.ndarray  #: TCP positions [m], shape (N, 3)
    t: np.ndarray       #: pose stamps relative to the first pose [s], shape (N,)
    t0_ns: int          #: stamp of the first pose [ns]
    frame_id: str       #: the Path's header.frame_id


def path_to_points(msg: Path) -> PathPoints:
    """Positions and relative stamps of a Path: ``t_i = stamp_i - stamp_0`` [s].

    Raises:
        InputError: an empty path, or stamps that decrease.
    """
    if len(msg.poses) == 0:
        raise InputError('Path.poses is empty')
    pts = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                    for p in msg.poses], dtype=float)
    ns = np.array([time_to_ns(p.header.stamp) for p in msg.poses], dtype=np.int64)
    t = (ns - ns[0]) / NS_PER_S
    bad = np.flatnonzero(np.diff(t) < 0.0)
    if bad.size:
        raise InputError(f'Path.poses[{bad[0] + 1}].header.stamp goes back in time: '
                         f'{t[bad[0] + 1]} s < {t[bad[0]]} s')
    return PathPoints(pts, t, int(ns[0]), msg.header.frame_id)


def points_to_path(points, t, frame_id: str = 'world', stamp_ns: int = 0) -> Path:
    """Build a Path through ``points`` [m] (N, 3).

    Pose i is stamped ``stamp_ns + t[i]`` [s]. Orientations are identity (the task is the
    TCP position, m = 3).

    Raises:
        InputError: shapes that do not match, or non-finite values.
    """
    points = np.asarray(points, dtype=float)
    t = np.asarray(t, dtype=float).reshape(-1)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] != t.size:
        raise InputError(f'points must have shape ({t.size}, 3), got {points.shape}')
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(t))):
        raise InputError('points and t must be finite')
    msg = Path()
    msg.header.frame_id = frame_id
    ns_to_time(stamp_ns, msg.header.stamp)
    for p, ti in zip(points, t):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        ns_to_time(stamp_ns + int(round(ti * NS_PER_S)), pose.header.stamp)
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, p)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg
