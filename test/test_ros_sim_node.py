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

pytestmark = pytest.mark.dds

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


def _ramp_with_gap(sim, joint, speed, gap, ticks=400, gap_at=200):
    """Command joint at constant speed from home, with ``gap`` ticks without a command.

    The node's timer is not spun: each tick is one ``step()``, the commands go straight to the
    subscription callback. Returns the plant's measured speeds of that joint, one per tick.
    """
    T = sim.dt
    qd = np.zeros(9)
    qd[joint] = speed
    speeds = []
    for k in range(ticks):
        if not gap_at <= k < gap_at + gap:
            q = HOME.copy()
            q[joint] += speed * T * (k + 1)
            sim._on_command(arrays_to_trajectory_point(q, qd, np.zeros(9)))
        sim.step()
        speeds.append(sim.plant.qd[joint])
    return np.array(speeds)


def test_missed_commands_are_continued_at_their_velocity(env):
    joint, speed, gap = 4, 0.9 * CONFIG.robot.qd_max[4], 30      # iiwa_3, 30 ms of no command
    cont = _sim(env)                                 # default command_timeout 0.05 s > 30 ms
    held = env.add(SimNode(context=env.context, namespace=env.namespace + '/held',
                           parameter_overrides=[Parameter('command_timeout', value=0.0)]))
    v_cont = _ramp_with_gap(cont, joint, speed, gap)
    v_held = _ramp_with_gap(held, joint, speed, gap)
    limit = CONFIG.robot.qd_max[joint]
    # continued: the joint keeps its speed through the gap (P-PI transient of the start only)
    assert np.max(np.abs(v_cont[150:])) < 1.02 * speed, np.max(np.abs(v_cont[150:]))
    # held (command_timeout 0: the old behaviour): the joint lags, then overshoots its limit
    assert np.max(np.abs(v_held[150:])) > limit, np.max(np.abs(v_held[150:]))
    # the continuation is clipped to the joint range; after command_timeout it brakes to rest
    # at qdd_max (1 rad/s: 1 / qdd_max later), then holds
    cont._on_command(arrays_to_trajectory_point(CONFIG.robot.q_max - 1e-3, np.full(9, 1.0),
                                                np.zeros(9)))
    cont.step()
    timeout = int(round(0.05 / cont.dt))
    for _ in range(timeout - 1):
        q, qd, qdd = cont._reference()
        assert np.all(q <= CONFIG.robot.q_max) and not qdd.any()
        np.testing.assert_array_equal(qd, 1.0)
        cont.step()
    q0, qd0, qdd0 = (v.copy() for v in cont._reference())
    cont.step()
    q1, qd1, qdd1 = (v.copy() for v in cont._reference())
    np.testing.assert_allclose(qdd1, -CONFIG.robot.qdd_max)
    np.testing.assert_allclose(qd1, 1.0 - 2 * cont.dt * CONFIG.robot.qdd_max, rtol=0.6)
    for _ in range(int(1.0 / np.min(CONFIG.robot.qdd_max) / cont.dt) + 2):
        cont.step()
    q, qd, qdd = cont._reference()
    assert not qd.any() and not qdd.any() and np.array_equal(q, CONFIG.robot.q_max)
