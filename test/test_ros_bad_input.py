"""Test ik_node under bad input.

Every case is logged with its field, the robot keeps its motion or holds, no command leaves
the limits; stale state and stop requests brake within the limits.

One module-wide environment (echo plant + IK node following a slow 60 s circle) serves the two
tables; the stale-state, stop/cancel and fuzz tests have their own.
"""
import copy

from geometry_msgs.msg import PoseStamped
from hypothesis import given, HealthCheck, settings, strategies as st
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from conftest import (assert_commands_safe, circle_points, command_arrays, EchoPlant, HOME_TCP,
                      ik_node, KIN, path_msg, path_publisher, ROBOT)
from predictive_ik.ros.conversions import arrays_to_joint_state
from predictive_ik.ros.runner import qos_profile
from ros_harness import RosEnv

pytestmark = pytest.mark.dds

TIMEOUT = 20.0      # [s] bound of a wait (never reached by a passing test)
#: state_timeout of the nodes whose test is not about stale states [s]: the single test
#: process on a loaded machine sometimes stalls beyond the default 20 ms
RELAXED_TIMEOUT = 0.2
#: Path error accepted when a stop along the path ends in holding [m] (see the stop test).
HOLD_PATH_TOL = 1e-3
RADIUS = 0.03       # [m]
NAMES = list(ROBOT.joints)


def _spin_until(env, ik, predicate, timeout=TIMEOUT):
    """Spin until ``predicate()``; the node must keep ticking meanwhile."""
    t0 = ik.ticks
    assert env.spin_until(predicate, timeout), (list(ik.events), list(ik.rejections)[-3:])
    return ik.ticks - t0


@pytest.fixture(scope='module')
def moving():
    """Provide an IK node tracking a slow circle (T_tot = 60 s) on an echo plant."""
    with RosEnv() as env:
        plant = env.add(EchoPlant(env.context, env.namespace))
        ik = ik_node(env, state_timeout=RELAXED_TIMEOUT)
        pub = path_publisher(env)
        bad_states = env.node('bad_state_sender').create_publisher(
            JointState, 'joint_states', qos_profile(10))
        assert env.spin_until(lambda: ik.have_state and ik.ticks > 20, TIMEOUT)
        msg = path_msg(circle_points(HOME_TCP + [0.0, -RADIUS, 0.0], RADIUS, n=120), 60.0)
        pub.publish(msg)
        assert env.spin_until(lambda: ik.state == 'tracking', TIMEOUT), list(ik.events)
        yield dict(env=env, ik=ik, plant=plant, pub=pub, states=bad_states, path=msg,
                   main=ik.follower.main)
        assert_commands_safe(plant.commands)


# --- bad paths --------------------------------------------------------------------------------

def _tcp_now(ik):
    return KIN.tcp(ik.ctl.z[:, 0])


def _line(ik, delta, n=5, t_tot=1.0, **kw):
    start = _tcp_now(ik)
    pts = start + np.linspace(0.0, 1.0, n)[:, None] * np.asarray(delta, dtype=float)
    return path_msg(pts, t_tot, **kw)


def _with(msg, edit):
    msg = copy.deepcopy(msg)
    edit(msg)
    return msg


def _nan_x(m):
    m.poses[3].pose.position.x = float('nan')


def _inf_z(m):
    m.poses[2].pose.position.z = float('inf')


def _stamps_back(m):
    m.poses[2].header.stamp.sec -= 1


def _stamps_equal(m):
    m.poses[3].header.stamp = copy.deepcopy(m.poses[2].header.stamp)


def _frame(m):
    m.header.frame_id = 'map'


def _pose_frame(m):
    m.poses[1].header.frame_id = 'base_link'


def _all_same(m):
    for p in m.poses:
        p.pose.position = copy.deepcopy(m.poses[0].pose.position)


BAD_PATHS = {
    # case: (build(ik) -> Path, expected field prefix, expected words in the reason)
    'empty': (lambda ik: Path(header=_line(ik, [0, 0.02, 0]).header), 'len(Path.poses)',
              'at least 2'),
    'single pose': (lambda ik: _with(_line(ik, [0, 0.02, 0]), lambda m: m.poses.__delitem__(
        slice(1, None))), 'len(Path.poses)', 'at least 2'),
    'nan coordinate': (lambda ik: _with(_line(ik, [0, 0.02, 0]), _nan_x),
                       'Path.poses[3].pose.position.x', 'finite'),
    'inf coordinate': (lambda ik: _with(_line(ik, [0, 0.02, 0]), _inf_z),
                       'Path.poses[2].pose.position.z', 'finite'),
    'stamps going back': (lambda ik: _with(_line(ik, [0, 0.02, 0]), _stamps_back),
                          'Path.poses[2].header.stamp', 'increase'),
    'stamps equal': (lambda ik: _with(_line(ik, [0, 0.02, 0]), _stamps_equal),
                     'Path.poses[3].header.stamp', 'increase'),
    'wrong frame': (lambda ik: _with(_line(ik, [0, 0.02, 0]), _frame), 'Path.header.frame_id',
                    'world'),
    'wrong pose frame': (lambda ik: _with(_line(ik, [0, 0.02, 0]), _pose_frame),
                         'Path.poses[1].header.frame_id', 'world'),
    'all at one point': (lambda ik: _with(_line(ik, [0, 0.02, 0]), _all_same),
                         'Path.poses[*].pose.position', 'same position'),
    'unreachable': (lambda ik: _line(ik, [0.0, 0.0, -2.5]), 'Path.poses[',
                    'reachable workspace'),
    'first point too far': (lambda ik: path_msg(_tcp_now(ik) + [[0.0, 0.5, 0.0],
                                                                [0.0, 0.55, 0.0]], 1.0),
                            'Path.poses[0].pose.position', 'max_start_distance'),
    # the cap is lowered for this case (a 10001-pose message takes the test 0.4 s to build)
    'too many points': (lambda ik: _line(ik, [0, 0.05, 0], n=CAP + 1, t_tot=10.0),
                        'len(Path.poses)', 'max_path_points'),
}
#: max_path_points while the 'too many points' case runs [-]
CAP = 50


@pytest.mark.parametrize('case', list(BAD_PATHS))
def test_bad_path_is_rejected_and_motion_continues(moving, case):
    env, ik = moving['env'], moving['ik']
    build, field, words = BAD_PATHS[case]
    n_rej = len(ik.rejections)
    sigma0 = ik.ctl.cmd.sigma
    default_cap = ik.params['max_path_points']
    if case == 'too many points':
        assert default_cap == 10000
        assert ik.set_parameters([Parameter('max_path_points', value=CAP)])[0].successful
    try:
        moving['pub'].publish(build(ik))
        _spin_until(env, ik, lambda: len(ik.rejections) > n_rej)
    finally:
        ik.set_parameters([Parameter('max_path_points', value=default_cap)])
    got_field, value, reason = ik.rejections[-1]
    assert got_field.startswith(field), (got_field, value, reason)
    assert words in reason, reason
    assert ik.last_rejected == ik.rejections[-1]
    # the robot keeps its motion along the first path
    env.spin_for(0.05)
    assert ik.state == 'tracking' and ik.follower.main is moving['main']
    assert ik.ctl.cmd.sigma > sigma0
    assert_commands_safe(moving['plant'].commands[-500:])


def test_duplicate_path_is_ignored(moving):
    env, ik = moving['env'], moving['ik']
    n_dup, n_rej = ik.duplicates, len(ik.rejections)
    moving['pub'].publish(moving['path'])          # the very message being tracked
    _spin_until(env, ik, lambda: ik.duplicates > n_dup)
    assert len(ik.rejections) == n_rej
    assert ik.state == 'tracking' and ik.follower.main is moving['main']


# --- bad joint states -------------------------------------------------------------------------

def _state(plant, names=None, q=None, qd=None):
    q = plant.q.copy() if q is None else q
    qd = plant.qd.copy() if qd is None else qd
    return arrays_to_joint_state(NAMES if names is None else names, q, qd)


def _raw_state(names, position, velocity=()):
    msg = JointState()
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    return msg


def _set(arr, k, value):
    arr = arr.copy()
    arr[k] = value
    return arr


BAD_STATES = {
    'missing joint': (lambda p: _raw_state(NAMES[:-1], p.q[:-1], p.qd[:-1]), 'JointState.name'),
    'unknown names': (lambda p: _raw_state([f'j{i}' for i in range(9)], p.q, p.qd),
                      'JointState.name'),
    'duplicate names': (lambda p: _raw_state(NAMES[:-1] + NAMES[:1], p.q, p.qd),
                        'JointState.name'),
    'empty message': (lambda p: JointState(), 'JointState.name'),
    'short position': (lambda p: _raw_state(NAMES, p.q[:5], p.qd), 'len(JointState.position)'),
    'long velocity': (lambda p: _raw_state(NAMES, p.q, list(p.qd) + [0.0]),
                      'len(JointState.velocity)'),
    'nan position': (lambda p: _state(p, q=_set(p.q, 3, np.nan)), 'JointState.position[iiwa_2]'),
    'inf velocity': (lambda p: _state(p, qd=_set(p.qd, 5, -np.inf)),
                     'JointState.velocity[iiwa_4]'),
    'position out of limits': (lambda p: _state(p, q=_set(p.q, 0, ROBOT.q_max[0] + 0.1)),
                               'JointState.position[planar_1]'),
    'speed over the limit': (lambda p: _state(p, qd=_set(p.qd, 8, 3 * ROBOT.qd_max[8])),
                             'JointState.velocity[iiwa_7]'),
}


@pytest.mark.parametrize('case', list(BAD_STATES))
def test_bad_joint_state_is_rejected(moving, case):
    env, ik, plant = moving['env'], moving['ik'], moving['plant']
    build, field = BAD_STATES[case]
    n_bad = ik.follower.states_rejected
    moving['states'].publish(build(plant))
    _spin_until(env, ik, lambda: ik.follower.states_rejected > n_bad)
    got_field, value, reason = ik.last_rejected
    assert got_field == field, (got_field, value, reason)
    env.spin_for(0.03)
    assert ik.state == 'tracking' and not ik.stale and ik.follower.main is moving['main']
    assert np.all(np.isfinite(ik.q_meas))
    assert_commands_safe(plant.commands[-300:])


def test_shuffled_state_with_extra_joints_is_accepted(moving):
    env, ik, plant = moving['env'], moving['ik'], moving['plant']
    n_bad = ik.follower.states_rejected
    order = np.random.default_rng(1).permutation(9)
    names = [NAMES[k] for k in order] + ['gripper', 'camera_tilt']

    def shuffled():
        return _raw_state(names, list(plant.q[order]) + [0.5, -0.2],
                          list(plant.qd[order]) + [0.0, 0.0])

    plant.override = shuffled
    env.spin_for(0.1)
    plant.override = None
    assert ik.follower.states_rejected == n_bad and not ik.stale
    assert ik.state == 'tracking'
    np.testing.assert_allclose(ik.q_meas, ik.ctl.z[:, 0], atol=0.01)


# --- stale state ------------------------------------------------------------------------------

def _braking_bound(qd, qdd_max, T):
    """Distance [rad] of braking from qd at qdd_max: qd^2 / (2 Qdd) plus one tick |qd| T."""
    return qd ** 2 / (2.0 * qdd_max) + np.abs(qd) * T


def test_stale_state_brakes_within_limits_and_resumes():
    with RosEnv() as env:
        plant = env.add(EchoPlant(env.context, env.namespace))
        ik = ik_node(env)
        pub = path_publisher(env)
        _spin_until(env, ik, lambda: ik.have_state and ik.ticks > 20)
        end = HOME_TCP + [0.0, 0.15, 0.0]
        pts = HOME_TCP + np.linspace(0.0, 1.0, 30)[:, None] * (end - HOME_TCP)
        pub.publish(path_msg(pts, 1.0))
        _spin_until(env, ik, lambda: ik.state == 'tracking' and ik.ctl.cmd.sigma > 0.45)
        plant.paused = True
        _spin_until(env, ik, lambda: ik.stale and ik.state == 'stopping')
        rec = ik.stop_records[-1]
        assert rec['reason'] == 'stale joint_states'
        assert ik.last_rejected[0] == 'joint_states'
        n0 = len(plant.commands)
        _spin_until(env, ik, lambda: ik.state == 'idle')
        q_rest = ik.ctl.z[:, 0].copy()
        moved = np.abs(q_rest - rec['q'])
        bound = _braking_bound(rec['qd'], ROBOT.qdd_max, ik.T)
        print(f'stale stop: |qd| max {np.abs(rec["qd"]).max():.3f} rad/s, distance max '
              f'{moved.max():.5f} rad, bound {bound.max():.5f} rad')
        assert np.abs(rec['qd']).max() > 0.05            # it was moving
        assert np.all(moved <= bound + 1e-9), (moved, bound)
        _, qd, qdd, _ = command_arrays(plant.commands[n0:])
        assert np.all(np.abs(qdd) <= ROBOT.qdd_max + 1e-9)
        env.spin_for(0.05)
        assert ik.state == 'idle' and np.all(ik.ctl.z[:, 1] == 0.0)
        # state back: the interrupted path resumes and ends at its end
        plant.paused = False
        _spin_until(env, ik, lambda: ik.state == 'done')
        assert any('resumed' in e for e in ik.events), list(ik.events)
        assert np.linalg.norm(KIN.tcp(ik.ctl.z[:, 0]) - end) < 1e-3
        assert_commands_safe(plant.commands)


# --- stop and cancel --------------------------------------------------------------------------

def _call(env, client):
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    assert env.spin_until(future.done, TIMEOUT)
    return future.result()


def test_stop_along_path_then_cancel():
    with RosEnv() as env:
        plant = env.add(EchoPlant(env.context, env.namespace))
        ik = ik_node(env, state_timeout=RELAXED_TIMEOUT)
        pub = path_publisher(env)
        probe = env.probe()
        scaling = probe.listen('predictive_ik/scaling', Float64, qos=1000)
        helper = env.node('caller')
        stop = helper.create_client(Trigger, 'predictive_ik/stop')
        cancel = helper.create_client(Trigger, 'predictive_ik/cancel')
        _spin_until(env, ik, lambda: ik.have_state and ik.ticks > 20)
        assert 'not moving' in _call(env, stop).message
        center = HOME_TCP + [0.0, -RADIUS, 0.0]
        msg = path_msg(circle_points(center, RADIUS, n=80), 1.5)
        pub.publish(msg)
        _spin_until(env, ik, lambda: ik.state == 'tracking' and ik.ctl.cmd.sigma > 0.5)
        n0 = len(plant.commands)
        n_s = len(scaling)
        assert 'stopping along the path' in _call(env, stop).message
        rec = ik.stop_records[-1]
        _spin_until(env, ik, lambda: ik.state == 'idle')
        q, qd, qdd, sigma = command_arrays(plant.commands[n0:])
        # the nominal time advances at most s0 stop_time / 2 under the ramp of the cap
        stop_time = ik.config.ik.stop_time
        dsigma = sigma.max() - rec['sigma']
        assert dsigma <= rec['s'] * stop_time / 2 + 2 * ik.T, (dsigma, rec['s'])
        # the TCP stays on the path while s ramps down (sigma still increasing), and when the
        # node switches to holding (the tolerance was 5e-3 m while the core's elbow task let
        # the TCP creep at s = 0; 1e-3 m again since the rate-bounded move, 3 of 3 runs)
        ramp = np.concatenate(([True], np.diff(sigma) > 0.0))
        assert rec['path_error_at_hold'] < HOLD_PATH_TOL, rec['path_error_at_hold']
        tcp = np.array([KIN.tcp(qq) for qq in q[ramp]])
        d = tcp - center
        err = np.hypot(d[:, 0], np.hypot(d[:, 1], d[:, 2]) - RADIUS)
        assert err.max() < 1e-3, err.max()
        moved = np.abs(ik.ctl.z[:, 0] - rec['q'])
        bound = _braking_bound(rec['qd'], ROBOT.qdd_max, ik.T)
        tcp_end = KIN.tcp(ik.ctl.z[:, 0]) - center
        off = np.hypot(tcp_end[0], np.hypot(tcp_end[1], tcp_end[2]) - RADIUS)
        print(f'stop along the path: dsigma {dsigma:.4f} s, distance max {moved.max():.4f} rad '
              f'(joint braking bound {bound.max():.4f} rad), path error {err.max():.2e} m '
              f'while s ramps, {off:.2e} m at rest after the joint-space hold')
        s = np.array([m.data for m in scaling[n_s:]])
        assert np.all((s >= 0.0) & (s <= 1.0)) and s[-1] == 0.0
        assert np.all(np.abs(qdd) <= ROBOT.qdd_max + 1e-9)
        # the same message again: ignored; after cancel: accepted
        n_dup = ik.duplicates
        pub.publish(msg)
        _spin_until(env, ik, lambda: ik.duplicates > n_dup)
        assert ik.state == 'idle'
        assert 'cancelled' in _call(env, cancel).message
        pub.publish(msg)
        _spin_until(env, ik, lambda: ik.state == 'tracking')
        _spin_until(env, ik, lambda: ik.ctl.cmd.sigma > 0.2)
        assert 'cancelled: stopping' in _call(env, cancel).message
        _spin_until(env, ik, lambda: ik.state == 'idle')
        assert_commands_safe(plant.commands)


# --- fuzz -------------------------------------------------------------------------------------

_coord = st.one_of(st.floats(-0.2, 0.2), st.sampled_from([np.nan, np.inf, -np.inf, 5.0]))


def _raw_path(points, stamps_ns, frame_id):
    """Build a Path field by field (no validation: NaN, unsorted stamps allowed)."""
    msg = Path()
    msg.header.frame_id = frame_id
    for p, ns in zip(points, stamps_ns):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(int(ns), 1_000_000_000)
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in p)
        msg.poses.append(pose)
    return msg


@st.composite
def _paths(draw):
    n = draw(st.integers(0, 12))
    base = HOME_TCP + draw(st.sampled_from([0.0, 0.05, 0.5]))
    frame_id = draw(st.sampled_from(['world', 'world', '', 'map']))
    stamps = draw(st.lists(st.integers(0, 3_000_000_000), min_size=n, max_size=n))
    if draw(st.booleans()):
        stamps = sorted(stamps)
    pts = [base + [draw(_coord), draw(_coord), draw(_coord)] for _ in range(n)]
    return _raw_path(pts, stamps, frame_id)


@st.composite
def _states(draw):
    k = draw(st.integers(0, 11))
    names = draw(st.permutations(NAMES + ['extra_a', 'extra_b']))[:k]
    values = st.one_of(st.floats(-4.0, 4.0), st.sampled_from([np.nan, np.inf, 1e300]))
    n_pos = draw(st.sampled_from([k, k, max(k - 1, 0), k + 1]))
    n_vel = draw(st.sampled_from([0, k, k + 2]))
    return _raw_state(names, draw(st.lists(values, min_size=n_pos, max_size=n_pos)),
                      draw(st.lists(values, min_size=n_vel, max_size=n_vel)))


def test_fuzz_paths_and_states_keep_node_alive_and_commands_safe():
    with RosEnv() as env:
        plant = env.add(EchoPlant(env.context, env.namespace))
        ik = ik_node(env, state_timeout=RELAXED_TIMEOUT)
        pub = path_publisher(env)
        states = env.node('fuzzer').create_publisher(JointState, 'joint_states',
                                                     qos_profile(10))
        _spin_until(env, ik, lambda: ik.have_state and ik.ticks > 20)

        @settings(max_examples=25, deadline=None, derandomize=True,
                  suppress_health_check=list(HealthCheck))
        @given(path=st.one_of(st.none(), _paths()), state=st.one_of(st.none(), _states()))
        def feed(path, state):
            t0 = ik.ticks
            if path is not None:
                pub.publish(path)
            if state is not None:
                states.publish(state)
            env.spin_until(lambda: ik.ticks >= t0 + 10, TIMEOUT)
            assert ik.ticks >= t0 + 10

        feed()
        _spin_until(env, ik, lambda: not ik._jobs.busy)
        env.spin_for(0.1)
        assert ik.commands_published > 250
        assert_commands_safe(plant.commands)
        assert ik.counters.guard_trips == 0
        print(f'fuzz: {len(ik.rejections)} rejections, {ik.follower.states_rejected} bad states, '
              f'events {len(ik.events)}')
