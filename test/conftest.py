"""Test-wide settings and the helpers of the IK node tests.

Settings: DDS stays on loopback, logs in a temporary folder, a domain per run (set before
rclpy is imported). Helpers (import them with ``from conftest import ...``): an ideal echo
plant, test paths, command checks.
Markers (setup.cfg): ``dds`` (rclpy over DDS, in process or as processes), ``colcon`` (builds
the package); unmarked tests are fast unit tests without DDS (``pytest -m "not dds and not
colcon"``).
"""
import os
from pathlib import Path
import tempfile
import time
from typing import List, Optional

ROOT = Path(__file__).resolve().parent.parent

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(ROOT / 'config' / 'fastdds_localhost.xml')
os.environ['FASTDDS_DEFAULT_PROFILES_FILE'] = os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']
os.environ['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='predictive_ik_test_roslog_')
os.environ.setdefault('MUJOCO_GL', 'egl')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')   # see scripts/env.sh

import numpy as np  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402

from predictive_ik.config import load_config  # noqa: E402
from predictive_ik.robot.kinematics import default_kinematics  # noqa: E402
from predictive_ik.ros.conversions import arrays_to_joint_state, points_to_path  # noqa: E402
from predictive_ik.ros.runner import qos_profile  # noqa: E402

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
    JointState or None) replaces the message; ``offset`` [rad] is added to the published q.
    With ``continuing``, a timer tick without a new command continues the last one at its
    velocity over the wall time since the previous tick, as sim_node does over missed commands.
    """

    def __init__(self, context, namespace, q0=HOME, period=1e-3, continuing=False):
        super().__init__('echo_plant', namespace=namespace, context=context)
        self.continuing = continuing
        self.offset = np.zeros(len(q0))
        self._fresh = False
        self._last_tick = None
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
        self._fresh = True

    def _on_timer(self):
        now = time.monotonic()
        if self.continuing and not self._fresh and self._last_tick is not None:
            self.q += self.qd * (now - self._last_tick)
        self._fresh, self._last_tick = False, now
        if self.paused:
            return
        msg = self.override() if self.override is not None else None
        if msg is None:
            msg = arrays_to_joint_state(ROBOT.joints, self.q + self.offset, self.qd,
                                        msg=self._msg)
        self._pub.publish(msg)


def ik_node(env, **params):
    """Create an IKNode in the test environment with parameter overrides."""
    from predictive_ik.ros.ik_node import IKNode
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return env.add(IKNode(context=env.context, namespace=env.namespace,
                          parameter_overrides=overrides))


def path_publisher(env, timeout=10.0):
    """Create a helper node's Path publisher with default QoS, matched with the IK node.

    ``create_publisher(Path, topic, 10)``: RELIABLE, VOLATILE, depth 10, as a user writes it.
    Returns once the IK node's subscription is matched (a volatile subscription gets only
    what is published after the match).
    """
    from nav_msgs.msg import Path
    node = env.node('path_sender')
    pub = node.create_publisher(Path, 'predictive_ik/path', 10)
    assert env.spin_until(lambda: pub.get_subscription_count() > 0, timeout)
    return pub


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
