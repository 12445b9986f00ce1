"""Message streams from a bag as numpy arrays (time stamps in [ns] and [s], SI values).

Each function takes an iterable of :class:`~predictive_ik.bags.reader.BagMessage` (as yielded
by ``read_bag(path, topics=[topic])``) of one type and stacks it into a small NamedTuple.
"""
from typing import Iterable, NamedTuple, Optional, Sequence

import numpy as np

from predictive_ik.errors import InputError

NS_PER_S = 1_000_000_000  #: nanoseconds per second


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec / NS_PER_S


def _check_type(messages, msgtype: str) -> list:
    messages = list(messages)
    bad = [m.msgtype for m in messages if m.msgtype != msgtype]
    if bad:
        raise InputError(f'expected {msgtype} messages, got msgtype {bad[0]!r}')
    return messages


def _times(messages) -> np.ndarray:
    return np.array([m.t_ns for m in messages], dtype=np.int64)


class JointStateArrays(NamedTuple):
    """A sensor_msgs/JointState stream; rows are messages, columns the joints of ``names``."""

    t_ns: np.ndarray      #: receive (bag) time [ns], shape (N,)
    stamp: np.ndarray     #: header stamp [s], shape (N,)
    names: tuple          #: joint names of the columns
    position: np.ndarray  #: [rad], shape (N, n); NaN where a message has no positions
    velocity: np.ndarray  #: [rad/s], shape (N, n)
    effort: np.ndarray    #: [N m], shape (N, n)


def _field(values, index, n: int) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return np.full(n, np.nan)
    return values[index]


def joint_state_arrays(messages: Iterable, joint_names: Optional[Sequence[str]] = None
                       ) -> JointStateArrays:
    """Stack JointState messages, matching joints by name (any order, extra joints ignored).

    Args:
        messages: BagMessage items of type sensor_msgs/msg/JointState.
        joint_names: column order; the first message's names when None.

    Raises:
        InputError: a message lacks one of ``joint_names`` or has inconsistent array lengths.
    """
    messages = _check_type(messages, 'sensor_msgs/msg/JointState')
    if joint_names is None:
        joint_names = list(messages[0].msg.name) if messages else []
    names = tuple(joint_names)
    n = len(names)
    pos, vel, eff = (np.empty((len(messages), n)) for _ in range(3))
    last_names, index = None, None
    for i, m in enumerate(messages):
        msg = m.msg
        if msg.name != last_names:
            lookup = {name: k for k, name in enumerate(msg.name)}
            missing = [name for name in names if name not in lookup]
            if missing:
                raise InputError(f'JointState at t_ns={m.t_ns} lacks joints {missing}')
            index = np.array([lookup[name] for name in names], dtype=int)
            last_names = list(msg.name)
        for arr, values, label in ((pos, msg.position, 'position'),
                                   (vel, msg.velocity, 'velocity'),
                                   (eff, msg.effort, 'effort')):
            if len(values) not in (0, len(msg.name)):
                raise InputError(f'JointState at t_ns={m.t_ns}: {label} has {len(values)} '
                                 f'entries for {len(msg.name)} names')
            arr[i] = _field(values, index, n)
    stamps = np.array([_stamp_s(m.msg.header.stamp) for m in messages])
    return JointStateArrays(_times(messages), stamps, names, pos, vel, eff)


class TrajectoryPointArrays(NamedTuple):
    """A trajectory_msgs/JointTrajectoryPoint stream (the IK node's joint commands)."""

    t_ns: np.ndarray             #: receive time [ns], shape (N,)
    positions: np.ndarray        #: q_ref [rad], shape (N, n)
    velocities: np.ndarray       #: qd_ref [rad/s], (N, n), NaN where absent
    accelerations: np.ndarray    #: qdd_ref [rad/s^2], (N, n), NaN where absent
    time_from_start: np.ndarray  #: [s], shape (N,)


def trajectory_point_arrays(messages: Iterable) -> TrajectoryPointArrays:
    """Stack JointTrajectoryPoint messages (all with the same number of positions)."""
    messages = _check_type(messages, 'trajectory_msgs/msg/JointTrajectoryPoint')
    n = len(messages[0].msg.positions) if messages else 0
    out = [np.empty((len(messages), n)) for _ in range(3)]
    for i, m in enumerate(messages):
        for arr, label in zip(out, ('positions', 'velocities', 'accelerations')):
            values = np.asarray(getattr(m.msg, label), dtype=float)
            if values.size not in ((0, n) if label != 'positions' else (n,)):
                raise InputError(f'JointTrajectoryPoint at t_ns={m.t_ns}: {label} has '
                                 f'{values.size} entries, expected {n}')
            arr[i] = values if values.size else np.nan
    tfs = np.array([_stamp_s(m.msg.time_from_start) for m in messages])
    return TrajectoryPointArrays(_times(messages), *out, tfs)


class ScalarArrays(NamedTuple):
    """A std_msgs/Float64 stream (e.g. the task scaling s)."""

    t_ns: np.ndarray  #: receive time [ns], shape (N,)
    data: np.ndarray  #: values, shape (N,)


def float64_arrays(messages: Iterable) -> ScalarArrays:
    """Stack std_msgs/Float64 messages."""
    messages = _check_type(messages, 'std_msgs/msg/Float64')
    return ScalarArrays(_times(messages), np.array([m.msg.data for m in messages], dtype=float))


class PoseArrays(NamedTuple):
    """A geometry_msgs/PoseStamped stream (e.g. the simulated TCP pose)."""

    t_ns: np.ndarray         #: receive time [ns], shape (N,)
    stamp: np.ndarray        #: header stamp [s], shape (N,)
    position: np.ndarray     #: [m], shape (N, 3)
    orientation: np.ndarray  #: unit quaternion (x, y, z, w), shape (N, 4)


def pose_arrays(messages: Iterable) -> PoseArrays:
    """Stack geometry_msgs/PoseStamped messages."""
    messages = _check_type(messages, 'geometry_msgs/msg/PoseStamped')
    pos = np.array([[m.msg.pose.position.x, m.msg.pose.position.y, m.msg.pose.position.z]
                    for m in messages], dtype=float).reshape(-1, 3)
    quat = np.array([[m.msg.pose.orientation.x, m.msg.pose.orientation.y,
                      m.msg.pose.orientation.z, m.msg.pose.orientation.w]
                     for m in messages], dtype=float).reshape(-1, 4)
    stamps = np.array([_stamp_s(m.msg.header.stamp) for m in messages])
    return PoseArrays(_times(messages), stamps, pos, quat)
