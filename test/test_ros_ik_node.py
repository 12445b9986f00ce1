"""ik_node in process: path following on the MuJoCo sim, idle hold, preemption, parameters.

The sim test runs on simulated time (sim_node publishes /clock at a reduced real-time factor,
the IK node uses it), so that a slow tick of the single-threaded test process slows the whole
loop down instead of desynchronising IK and robot. The other tests close the loop with an
ideal echo plant (joint_states = last command).
"""
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

from conftest import (assert_commands_safe, circle_points, command_arrays, EchoPlant, HOME,
                      HOME_TCP, ik_node, KIN, path_msg, path_publisher, ROBOT, status_dict)
from predictive_ik.ros.conversions import JointStateMapper
from predictive_ik.ros.sim_node import SimNode
from ros_harness import RosEnv

pytestmark = pytest.mark.dds

TIMEOUT = 30.0          # [s] bound of a wait (never reached by a passing test)
#: Real-time factor of the sim in the closed-loop test (the IK step costs about 1-2 ms here).
SIM_RTF = 0.3
RADIUS = 0.03           # [m] of the test circles
T_TOT = 1.0             # [s] nominal duration of the test paths
SETTLE = 200            # [states] skipped before measuring the sim's path error


@pytest.fixture
def env():
    with RosEnv() as e:
        yield e


def _circle_error(tcp, center, radius):
    """Distance [m] of points (N, 3) to the circle in the plane x = center[0]."""
    d = tcp - center
    return np.hypot(d[:, 0], np.hypot(d[:, 1], d[:, 2]) - radius)


def test_follows_path_on_sim(env):
    sim = env.add(SimNode(context=env.context, namespace=env.namespace, parameter_overrides=[
        Parameter('realtime_factor', value=SIM_RTF), Parameter('publish_clock', value=True)]))
    # no secondary task: this test is about the node (with the weighted form (21), the
    # minimum-norm task at lambda_3 = 10 competes with the scaling and slows this path a lot)
    ik = ik_node(env, use_sim_time=True, publish_joint_trajectory=True,
                 **{'ik.secondary_task': 'none'})
    probe = env.probe()
    status = probe.listen('predictive_ik/status', DiagnosticArray)
    scaling = probe.listen('predictive_ik/scaling', Float64, qos=1000)
    states = probe.listen('joint_states', JointState, qos=1000)
    jtraj = probe.listen('predictive_ik/joint_trajectory', JointTrajectory, qos=1000)
    pub = path_publisher(env)
    assert env.spin_until(lambda: ik.have_state and ik.ticks > 20, TIMEOUT)

    center = HOME_TCP + [0.0, 0.0, RADIUS + 0.01]   # first point 1 cm above the TCP
    pts = circle_points(center, RADIUS, n=100, phase=1.5 * np.pi)   # starts at the bottom
    assert abs(np.linalg.norm(pts[0] - HOME_TCP) - 0.01) < 1e-3
    pub.publish(path_msg(pts, T_TOT))
    marks = {}

    def finished():
        if ik.state == 'tracking' and 'track' not in marks:
            marks['track'] = len(states)
        return ik.state == 'done'

    assert env.spin_until(finished, TIMEOUT), list(ik.events)
    n_done = len(states)
    env.spin_until(lambda: len(status) >= 2 and status_dict(status[-1])['state'] == 'done', 2.0)
    events = ' | '.join(ik.events)
    assert 'approach' in events and 'tracking' in events and 'done' in events, events
    assert len(ik.rejections) == 0, list(ik.rejections)
    assert ik.stall_warnings == 0, list(ik.events)

    s = np.array([m.data for m in scaling])
    assert s.size > 100 and np.all((s >= 0.0) & (s <= 1.0))
    mapper = JointStateMapper(ROBOT.joints)
    q = np.array([mapper.read(m)[0] for m in states])
    assert np.all(q >= ROBOT.q_min) and np.all(q <= ROBOT.q_max)
    # measured path error during tracking, once the P-PI loop (4 Hz outer bandwidth) has
    # caught up with the end of the approach (SETTLE states of 1 ms)
    tcp = np.array([KIN.tcp(qq) for qq in q[marks['track'] + SETTLE:n_done:5]])
    err = _circle_error(tcp, center, RADIUS)
    assert err.max() < 5e-3, err.max()
    # the robot ends at the path's end (= its start, a closed circle)
    assert np.linalg.norm(KIN.tcp(q[-1]) - pts[-1]) < 2e-3
    # the reference itself is on the path to the solver's accuracy
    st = status_dict(status[-1])
    assert st['state'] == 'done' and float(st['progress']) == 1.0
    assert int(st['solver_failures']) == 0 and int(st['guard_trips']) == 0
    assert int(st['ticks']) > 1000
    assert jtraj and list(jtraj[-1].joint_names) == list(ROBOT.joints)
    assert len(jtraj[-1].points) == 1
    assert sim.ticks > ik.ticks * 0.9


def test_idle_hold(env):
    plant = env.add(EchoPlant(env.context, env.namespace, q0=HOME + 0.01))
    ik = ik_node(env)
    probe = env.probe()
    status = probe.listen('predictive_ik/status', DiagnosticArray)
    assert env.spin_until(lambda: len(plant.commands) >= 300 and len(status) >= 2, TIMEOUT)
    q, qd, qdd, _ = command_arrays(plant.commands)
    np.testing.assert_allclose(q, np.broadcast_to(HOME + 0.01, q.shape), atol=1e-12)
    assert np.all(qd == 0.0) and np.all(qdd == 0.0)
    st = status_dict(status[-1])
    assert st['state'] == 'idle' and st['last_rejected_field'] == ''
    assert ik.ctl.stats.brakes == 0


def test_no_command_before_first_state(env):
    ik = ik_node(env)
    env.spin_for(0.2)
    assert ik.commands_published == 0 and not ik.have_state


def test_preemption_is_continuous(env):
    plant = env.add(EchoPlant(env.context, env.namespace))
    ik = ik_node(env, approach_speed=0.3)
    pub = path_publisher(env)
    assert env.spin_until(lambda: ik.have_state and ik.ticks > 20, TIMEOUT)
    # path A: a circle through the TCP, 2 s; path B: a straight line, sent at mid-way of A
    pts_a = circle_points(HOME_TCP + [0.0, -RADIUS, 0.0], RADIUS, n=80)
    pub.publish(path_msg(pts_a, 2.0, stamp_ns=10))
    assert env.spin_until(lambda: ik.state == 'tracking' and ik.ctl.cmd.sigma > 0.8, TIMEOUT)
    n_before = len(plant.commands)
    q_ref = ik.ctl.z[:, 0].copy()
    start_b = KIN.tcp(q_ref) + [0.0, 0.0, 0.02]
    pts_b = start_b + np.linspace(0.0, 1.0, 20)[:, None] * [0.0, 0.05, 0.0]
    pub.publish(path_msg(pts_b, 0.6, stamp_ns=20))
    assert env.spin_until(lambda: ik.state == 'done', TIMEOUT), list(ik.events)
    env.spin_for(0.05)
    events = ' | '.join(ik.events)
    assert 'preempted by a path of 20 poses' in events, events
    q, qd, qdd, _ = command_arrays(plant.commands)
    assert_commands_safe(plant.commands)
    # continuity: consecutive commands differ by at most one tick of the limits
    T = ik.T
    dq = np.abs(np.diff(q, axis=0))
    dqd = np.abs(np.diff(qd, axis=0))
    assert np.all(dq <= ROBOT.qd_max * T + 0.5 * ROBOT.qdd_max * T ** 2 + 1e-9), dq.max()
    assert np.all(dqd <= ROBOT.qdd_max * T * (1 + 1e-6) + 1e-9), dqd.max()
    assert len(q) > n_before + 100
    # the node ends on path B
    assert np.linalg.norm(KIN.tcp(q[-1]) - pts_b[-1]) < 1e-3
    assert ik.ctl.stats.failures == 0


def test_parameters_have_ranges(env):
    env.add(EchoPlant(env.context, env.namespace))
    ik = ik_node(env)
    assert ik.get_parameter('ik.order').value == 2
    assert ik.get_parameter('approach_speed').value == pytest.approx(0.1)
    cases = [('approach_speed', 50.0), ('max_start_distance', -1.0), ('state_timeout', 0.0),
             ('max_path_points', 1), ('ik.order', 7), ('ik.instants', 0), ('ik.clik_gain', -1.0),
             ('solver.max_iter', 0), ('ik.viability_rho', 2.0), ('drift_tolerance', float('nan'))]
    if ik.has_parameter('ik.tie_release'):      # a field of IKConfig: declared from it
        cases.append(('ik.tie_release', 1.5))
    for name, value in cases:
        result = ik.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, name
        assert name in result.reason and str(value)[:3] in result.reason, result.reason
    bad = ik.set_parameters([Parameter('ik.formulation', value='nonsense')])[0]
    assert not bad.successful and 'ik.formulation' in bad.reason and 'nonsense' in bad.reason
    assert not ik.set_parameters([Parameter('ik.period', value=0.002)])[0].successful
    assert ik.get_parameter('approach_speed').value == pytest.approx(0.1)
    # in range: applied (node parameter at once; the IK is rebuilt at rest on the next tick)
    assert ik.set_parameters([Parameter('approach_speed', value=0.2)])[0].successful
    assert ik.params['approach_speed'] == 0.2
    assert env.spin_until(lambda: ik.have_state, TIMEOUT)
    assert ik.set_parameters([Parameter('ik.formulation', value='weighted')])[0].successful
    assert env.spin_until(lambda: ik.config.ik.formulation == 'weighted', TIMEOUT)
    assert ik.ctl.cfg.formulation == 'weighted'
    assert ik.set_parameters([Parameter('ik.clik_gain', value=150.0)])[0].successful
    assert env.spin_until(lambda: ik.ctl.cfg.clik_gain == 150.0, TIMEOUT)
    rows = ik.ctl.qp.torque_rows               # shipped: the torque rows are on
    assert rows.stop - rows.start == ik.ctl.qp.p * ik.ctl.n
    assert ik.set_parameters([Parameter('ik.torque_limits', value=False)])[0].successful
    assert env.spin_until(lambda: not ik.ctl.cfg.torque_limits, TIMEOUT)
    assert ik.ctl.qp.torque_rows.stop == ik.ctl.qp.torque_rows.start


def test_stalled_timing_law_is_warned_once(env):
    # a 3 cm circle in 5 ms asks for 38 m/s: s stays below STALL_SCALING
    env.add(EchoPlant(env.context, env.namespace))
    ik = ik_node(env, stall_warning_time=0.05)
    pub = path_publisher(env)
    assert env.spin_until(lambda: ik.have_state and ik.ticks > 20, TIMEOUT)
    center = HOME_TCP + [0.0, 0.0, RADIUS]
    pub.publish(path_msg(circle_points(center, RADIUS, n=100, phase=1.5 * np.pi), 0.005))
    assert env.spin_until(lambda: ik.stall_warnings > 0, TIMEOUT), list(ik.events)
    ticks = ik.ticks
    env.spin_until(lambda: ik.ticks > ticks + 300, TIMEOUT)     # still stalled: no repeat
    stalls = [e for e in ik.events if e.startswith('timing law stalled')]
    assert ik.stall_warnings == 1 and len(stalls) == 1, list(ik.events)
    assert ik.state == 'tracking' and ik.ctl.cmd.s < 0.05, (ik.state, ik.ctl.cmd.s)
    assert 'T_tot = 0.005 s' in stalls[0] and 'ik.preview = blended' in stalls[0], stalls
    assert ik.status_values()['stall_warnings'] == 1
