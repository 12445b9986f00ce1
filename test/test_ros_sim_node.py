"""sim_node in process: holds home without a command, follows a small commanded motion."""
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from predictive_ik.config import load_config
from predictive_ik.ros.conversions import arrays_to_trajectory_point, JointStateMapper
from predictive_ik.ros.sim_node import SimNode
from ros_harness import RosEnv

TIMEOUT = 5.0  # [s] bound of each wait
CONFIG = load_config()
HOME = CONFIG.robot.q_home
DELTA = 0.05  # commanded step of every joint [rad]
SETTLE_TICKS = 1000  # ticks after the first command: the P-PI step response settles in ~0.5 s
STAMP_SLACK_NS = 2_000_000  # [ns] the last states may still be in flight


@pytest.fixture
def env():
    with RosEnv() as e:
        yield e


def _sim(env, **params):
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return env.add(SimNode(context=env.context, namespace=env.namespace,
                           parameter_overrides=overrides))


def test_holds_home_and_follows_command(env):
    sim = _sim(env)
    probe = env.probe()
    states = probe.listen('joint_states', JointState, qos=100)
    poses = probe.listen('mujoco_sim/tcp_pose', PoseStamped, qos=100)
    talker = env.node('ik')
    pub = talker.create_publisher(JointTrajectoryPoint, 'predictive_ik/joint_command', 10)
    mapper = JointStateMapper(CONFIG.robot.joints)

    # no command: 300 ticks at home
    assert env.spin_until(lambda: len(states) >= 300 and len(poses) >= 10, TIMEOUT)
    q_all = np.array([mapper.read(m)[0] for m in states])
    assert np.max(np.abs(q_all - HOME)) < 1e-3
    assert list(states[-1].name) == list(CONFIG.robot.joints)
    assert sim.commands_received == 0
    # the pose is the TCP of the home configuration, in the world frame
    p = poses[-1].pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], sim.plant.tcp_position(), atol=1e-3)
    assert poses[-1].header.frame_id == 'world'

    # command a small step of all joints, hold it with zero velocity
    target = HOME + DELTA
    assert env.spin_until(lambda: pub.get_subscription_count() == 1, TIMEOUT)
    n_before = len(states)
    msg = arrays_to_trajectory_point(target, np.zeros(9), np.zeros(9))

    first_tick = []

    def keep_commanding():
        pub.publish(msg)
        if sim.commands_received and not first_tick:
            first_tick.append(sim.ticks)
        return bool(first_tick) and sim.ticks >= first_tick[0] + SETTLE_TICKS

    assert env.spin_until(keep_commanding, TIMEOUT)
    # wait for the states published up to now (same clock: the sim stamps with its node clock)
    t_end = sim.get_clock().now().nanoseconds - STAMP_SLACK_NS

    def stamp_ns(m):
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    assert env.spin_until(lambda: stamp_ns(states[-1]) >= t_end, TIMEOUT)
    q_after = np.array([mapper.read(m)[0] for m in states[n_before:]])
    err_end = np.max(np.abs(q_after[-1] - target))
    assert err_end < 0.05 * DELTA, err_end
    assert np.all(q_after >= CONFIG.robot.q_min) and np.all(q_after <= CONFIG.robot.q_max)
    np.testing.assert_allclose(sim.q_ref, target)


def test_bad_command_is_ignored_and_clock_published(env):
    sim = _sim(env, publish_clock=True, realtime_factor=0.0)
    probe = env.probe()
    clock = probe.listen('/clock', Clock, qos=100)
    talker = env.node('ik')
    pub = talker.create_publisher(JointTrajectoryPoint, 'predictive_ik/joint_command', 10)
    assert env.spin_until(lambda: pub.get_subscription_count() == 1 and len(clock) > 5,
                          TIMEOUT)
    pub.publish(JointTrajectoryPoint(positions=[1.0, 2.0]))  # 2 of 9 joints
    assert env.spin_until(lambda: sim.ticks > 200, TIMEOUT)
    assert sim.commands_received == 0
    np.testing.assert_array_equal(sim.q_ref, HOME)
    t = np.array([c.clock.sec + 1e-9 * c.clock.nanosec for c in clock])
    # simulated time in whole ticks (as fast as possible: a slow subscriber may skip some)
    ticks = np.diff(t) / 1e-3
    assert np.all(ticks >= 1.0 - 1e-6)
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)


def test_parameters_have_ranges(env):
    sim = _sim(env)
    assert sim.get_parameter('realtime_factor').value == 1.0
    result = sim.set_parameters([Parameter('realtime_factor', value=1000.0)])[0]
    assert not result.successful
    result = sim.set_parameters([Parameter('sim.payload_mass', value=1.0)])[0]
    assert not result.successful  # read-only: the plant is built once
    assert sim.get_parameter('sim.payload_mass').value == CONFIG.sim.payload_mass
