"""The IK node's 1 kHz message I/O: joint states in, commands out (no allocation per tick).

:class:`StateInput` reads a JointState from its CDR bytes in place (``joint_state_cdr``) and
checks it; the detailed check (``following.JointStateCheck``) runs only when the fast one
fails, to name the bad field. :class:`CommandOutput` writes q, qd, qdd into messages built
once (numpy views of their ``array('d')`` fields) after a final guard: every published
command is finite and within the limits.
"""
import array
import math

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from predictive_ik.errors import BadInput
from predictive_ik.following import JointStateCheck
from predictive_ik.ros.conversions import JointStateMapper
from predictive_ik.ros.joint_state_cdr import JointStateCdr, JointStateReader

NS_PER_S = 1_000_000_000
#: Accepted excess of a measured position over its limit [rad] (sensor noise).
POSITION_SLACK = 1e-3
#: Accepted relative excess of a measured speed over its limit [-]. A P-PI loop overshoots
#: the commanded speed (13.5 % for a step, sim.controller; 10.4 % measured on the sim for
#: 16 ms), and more while it catches up after a stall of the plant (planar_2 at 2.31 rad/s,
#: 1.56 qd_max, measured with an outside client under normal scheduling); a speed beyond
#: 2 qd_max is not believed. The commands stay within qd_max.
VELOCITY_SLACK = 1.0
#: Slack of the final command guard over the limits (the QP keeps 1e-6 inside) [SI].
LIMIT_GUARD = 1e-6


class StateInput:
    """JointState (CDR bytes or a message) -> (q [rad], qd [rad/s]) in URDF order, checked."""

    def __init__(self, robot):
        """Set up the readers for ``robot`` (RobotConfig: joints and limits)."""
        self._cdr = JointStateCdr()
        self._fast = JointStateReader(robot.joints, robot.q_min - POSITION_SLACK,
                                      robot.q_max + POSITION_SLACK,
                                      robot.qd_max * (1.0 + VELOCITY_SLACK))
        self._check = JointStateCheck(JointStateMapper(robot.joints), robot.q_min,
                                      robot.q_max, robot.qd_max, POSITION_SLACK, VELOCITY_SLACK)

    def read(self, raw):
        """Return the reader holding ``q`` and ``qd`` of ``raw``.

        Raises:
            BadInput: not decodable, malformed, non-finite or outside the limits.
        """
        msg = raw
        if isinstance(raw, bytes):
            msg = self._cdr.parse(raw)
            if msg is None:                 # not plain little-endian CDR: let rclpy decode it
                try:
                    msg = deserialize_message(raw, JointState)
                except Exception as exc:  # noqa: BLE001 - any decoding failure rejects it
                    raise BadInput('JointState', f'{len(raw)} bytes',
                                   f'cannot be deserialized: {exc}') from exc
        if self._fast.read(msg):
            return self._fast
        self._check.read(msg)               # names the bad field
        return self._check


class CommandOutput:
    """The command messages, built once, and the final limit guard.

    Args:
        robot: RobotConfig (joint names, limits).
        frame_id: of the optional JointTrajectory.
    """

    def __init__(self, robot, frame_id: str):
        """Build the messages and the guard's bounds."""
        n = robot.n
        self._lo = np.stack([robot.q_min, -robot.qd_max, -robot.qdd_max]) - LIMIT_GUARD
        self._hi = np.stack([robot.q_max, robot.qd_max, robot.qdd_max]) + LIMIT_GUARD
        self.c3 = np.zeros((3, n))
        self._bad = np.zeros((3, n), dtype=bool)
        self._tmp = np.zeros((3, n), dtype=bool)
        self.point = JointTrajectoryPoint()
        for field in ('positions', 'velocities', 'accelerations'):
            setattr(self.point, field, array.array('d', bytes(8 * n)))
        self._views = tuple(np.frombuffer(a, dtype=float) for a in (
            self.point.positions, self.point.velocities, self.point.accelerations))
        self.trajectory = JointTrajectory(joint_names=list(robot.joints), points=[self.point])
        self.trajectory.header.frame_id = frame_id

    def guard(self, q, qd, qdd) -> bool:
        """Copy the command into ``c3``; True when it is finite and within the limits."""
        c3, b3, t3 = self.c3, self._bad, self._tmp
        c3[0], c3[1], c3[2] = q, qd, qdd
        np.less(c3, self._lo, out=b3)
        np.greater(c3, self._hi, out=t3)
        b3 |= t3
        return not b3.any() and math.isfinite(float(c3.sum()))

    def write(self, sigma: float, stamp_ns: int) -> None:
        """Write ``c3`` into the point, ``time_from_start`` = sigma [s], the header stamp."""
        for view, row in zip(self._views, self.c3):
            np.copyto(view, row)
        t = self.point.time_from_start
        t.sec, t.nanosec = divmod(int(sigma * NS_PER_S + 0.5), NS_PER_S)
        stamp = self.trajectory.header.stamp
        stamp.sec, stamp.nanosec = divmod(stamp_ns, NS_PER_S)
