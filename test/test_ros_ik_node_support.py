"""Helpers of the IK node tests (no tests here): an ideal echo plant, paths, command checks."""
from typing import List, Optional

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from predictive_ik.config import load_config
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.ros.conversions import arrays_to_joint_state, points_to_path
from predictive_ik.ros.ik_node import IKNode
from predictive_ik.ros.runner import qos_profile

CONFIG = load_config()
ROBOT = CONFIG.robot
KIN = default_kinematics(CONFIG)
HOME = ROBOT.q_home
HOME_TCP = KIN.tcp(HOME)
#: Slack of the limit checks on published commands (the QP keeps 1e-6 inside) [SI].
LIMIT_TOL = 1e-6


class EchoPlant(Node):
    """An ideal robot: every 1 ms publishes joint_states = the last commanded (q, qd).

    ``paused`` stops the publications (stale state); ``override`` (a callable returning a
    JointState or None) replaces the message.
    """

    def __init__(self, context, namespace, q0=HOME, period=1e-3):
        super().__init__('echo_plant', namespace=namespace, context=context)
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(len(q0))
        self.paused = False
        self.override = None
        self.commands: List[JointTrajectoryPoint] = []
        self._msg = JointState()
        self._pub = self.create_publisher(JointState, 'joint_states', qos_profile(10))
        self._sub = self.create_subscription(JointTrajectoryPoint, 'predictive_ik/joint_command',
                                             self._on_command, qos_profile(100))
        self._timer = self.create_timer(period, self._on_timer)

    def _on_command(self, msg):
        self.commands.append(msg)
        self.q[:] = msg.positions
        self.qd[:] = msg.velocities

    def _on_timer(self):
        if self.paused:
            return
        msg = self.override() if self.override is not None else None
        if msg is None:
            msg = arrays_to_joint_state(ROBOT.joints, self.q, self.qd, msg=self._msg)
        self._pub.publish(msg)


def ik_node(env, **params) -> IKNode:
    """Create an IKNode in the test environment with parameter overrides."""
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return env.add(IKNode(context=env.context, namespace=env.namespace,
                          parameter_overrides=overrides))


def path_publisher(env):
    """Create a helper node's latched Path publisher (QoS of send_path)."""
    from nav_msgs.msg import Path
    node = env.node('path_sender')
    return node.create_publisher(Path, 'predictive_ik/path',
                                 qos_profile(1, transient_local=True))


def circle_points(center, radius, n=200, turns=1.0, phase=0.0):
    """Return n points of a circle in the plane x = center[0].

    The points are center + r (0, cos a, sin a), a from ``phase`` over ``turns`` turns [rad].
    """
    a = phase + np.linspace(0.0, 2 * np.pi * turns, n)
    c = np.asarray(center, dtype=float)
    return c + radius * np.c_[np.zeros(n), np.cos(a), np.sin(a)]


def path_msg(points, t_tot, stamp_ns=1_000_000_000, frame_id='world', t=None):
    """Build a Path through ``points`` with stamps evenly spread over ``t_tot`` [s]."""
    points = np.asarray(points, dtype=float)
    t = np.linspace(0.0, t_tot, len(points)) if t is None else t
    return points_to_path(points, t, frame_id, stamp_ns)


def command_arrays(cmds):
    """(q, qd, qdd, sigma) arrays of JointTrajectoryPoint messages."""
    q = np.array([m.positions for m in cmds])
    qd = np.array([m.velocities for m in cmds])
    qdd = np.array([m.accelerations for m in cmds])
    sigma = np.array([m.time_from_start.sec + 1e-9 * m.time_from_start.nanosec for m in cmds])
    return q, qd, qdd, sigma


def assert_commands_safe(cmds) -> Optional[np.ndarray]:
    """Every command finite and within the q, qd, qdd limits; returns the q array."""
    if not cmds:
        return None
    q, qd, qdd, _ = command_arrays(cmds)
    for name, arr in (('q', q), ('qd', qd), ('qdd', qdd)):
        assert np.all(np.isfinite(arr)), name
    assert np.all(q >= ROBOT.q_min - LIMIT_TOL) and np.all(q <= ROBOT.q_max + LIMIT_TOL)
    assert np.all(np.abs(qd) <= ROBOT.qd_max + LIMIT_TOL), np.max(np.abs(qd) - ROBOT.qd_max)
    assert np.all(np.abs(qdd) <= ROBOT.qdd_max + LIMIT_TOL), np.max(np.abs(qdd))
    return q


def status_dict(msg):
    """Return the KeyValue list of the first DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in msg.status[0].values}
