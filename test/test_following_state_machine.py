"""The path-following state machine without ROS: the real controller, an ideal plant in a loop.

Each tick: ``supervise`` (stale state, drift, phase changes), ``ctl.step()``, then the ideal
plant reports the commanded state back as the measurement one period later, unless a test
withholds or falsifies it.
"""
from types import SimpleNamespace

import numpy as np
import pytest

from predictive_ik.config import load_config
from predictive_ik.core import make_controller
from predictive_ik.errors import BadInput
from predictive_ik.following import JointStateCheck, PathFollower, RecordingLog, State
from predictive_ik.paths import (approach_table, LinePath, remaining_trajectory,
                                 SampledTrajectory, Trajectory)
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.ros.conversions import JointStateMapper
from predictive_ik.ros.parameters import IK_NODE

CFG = load_config()
ROBOT = CFG.robot
T_NS = 1_000_000
LIMIT_TOL = 1e-6


@pytest.fixture(scope='module')
def kin():
    return default_kinematics(CFG, max_batch=16)


def resume_in_process(f, resume, max_knots=64):
    """Do here what ik_node's path worker does with a resume job of ``f.supervise``."""
    if resume is None:
        return
    rest = remaining_trajectory(resume[0], resume[1], max_knots)
    if rest is None:
        f.nothing_to_resume()
    else:
        f.adopt(SampledTrajectory(rest), what='resumed the interrupted path', resume=True)


class FollowerLoop:
    """A PathFollower around ctl (the IK node's parameters); subclasses close it by tick()."""

    #: run_until's default tick budget
    MAX_TICKS = 5000

    def __init__(self, ctl, kin, **params):
        ctl.warm_up(ROBOT.q_home)
        self.params = {name: spec.default for name, spec in IK_NODE.items()}
        self.params.update(params)
        self.log = RecordingLog()
        self.f = PathFollower(ctl, kin, ROBOT, self.params, self.log,
                              lambda tcp, start, p: approach_table(
                                  tcp, start, p['approach_speed'], p['approach_threshold']))
        self.now = 0

    def tick(self):
        raise NotImplementedError

    def run_until(self, predicate, max_ticks=None):
        for _ in range(self.MAX_TICKS if max_ticks is None else max_ticks):
            if predicate():
                return True
            self.tick()
        return predicate()

    def line(self, offset=(0.0, 0.0, 0.0), length=0.1, t_tot=0.5, direction=(0.0, 1.0, 0.0)):
        """Return a line from TCP + offset [m] along the unit ``direction``, tabulated."""
        start = self.f.kin.tcp(self.f.ctl.z[:, 0]) + np.asarray(offset)
        end = start + length * np.asarray(direction)
        return SampledTrajectory(Trajectory(LinePath(start, end), t_tot)), end


class Loop(FollowerLoop):
    """A follower around the shipped controller, closed by an ideal plant."""

    def __init__(self, kin, **params):
        super().__init__(make_controller(kin, ROBOT, CFG.ik.__class__(**{
            **CFG.ik.__dict__, 'secondary_task': 'none'}), CFG.solver), kin, **params)
        self.meas = (ROBOT.q_home.copy(), np.zeros(ROBOT.n))
        self.feed = True            # the plant reports its state
        self.offset = np.zeros(ROBOT.n)
        self.cmds = []
        self.f.measured(*self.meas, self.now)

    def tick(self, stall_ns=0):
        """Run one tick, after a stall of the loop of ``stall_ns`` [ns].

        During a stall the plant goes on with the last command at its velocity (as sim_node).
        """
        f = self.f
        self.now += T_NS + stall_ns
        if stall_ns:
            self.meas = (self.meas[0] + self.meas[1] * stall_ns * 1e-9, self.meas[1])
        if self.feed:
            f.measured(self.meas[0] + self.offset, self.meas[1], self.now)
        resume_in_process(f, f.supervise(self.now, T_NS + stall_ns))
        cmd = f.ctl.step()
        self.cmds.append((cmd.q.copy(), cmd.qd.copy(), cmd.qdd.copy(), cmd.s))
        self.meas = (cmd.q.copy(), cmd.qd.copy())
        return cmd

    def assert_safe(self):
        q, qd, qdd, s = (np.array(v) for v in zip(*self.cmds))
        assert np.all(q >= ROBOT.q_min - LIMIT_TOL) and np.all(q <= ROBOT.q_max + LIMIT_TOL)
        assert np.all(np.abs(qd) <= ROBOT.qd_max + LIMIT_TOL)
        assert np.all(np.abs(qdd) <= ROBOT.qdd_max + LIMIT_TOL)
        assert np.all((s >= 0.0) & (s <= 1.0))


def _states(loop):
    return [e.split(':')[0] for e in loop.f.events if e.startswith('state ')]


def test_idle_approach_tracking_done(kin):
    loop = Loop(kin)
    assert loop.f.state is State.IDLE and loop.f.state == 'idle'
    main, end = loop.line([0.0, 0.0, 0.01])
    assert loop.f.adopt(main, key='a', what='started a path of 2 poses')
    assert loop.f.state is State.APPROACH
    assert loop.run_until(lambda: loop.f.state is State.DONE)
    assert _states(loop) == ['state approach', 'state tracking', 'state done']
    assert np.linalg.norm(kin.tcp(loop.f.ctl.z[:, 0]) - end) < 1e-3
    assert loop.f.known_keys() == ('a',) and loop.f.progress() == 1.0
    loop.assert_safe()


def test_far_start_is_rejected(kin):
    loop = Loop(kin)
    main, _ = loop.line([0.0, 0.0, 0.5])
    assert not loop.f.adopt(main)
    assert loop.f.state is State.IDLE
    assert loop.f.last_rejected[0] == 'Path.poses[0].pose.position'
    assert 'max_start_distance' in loop.f.last_rejected[2]


def test_stale_state_brakes_then_the_path_resumes(kin):
    loop = Loop(kin)
    main, end = loop.line([0.0, 0.0, 0.0], length=0.15, t_tot=1.0)
    loop.f.adopt(main, what='started a path of 2 poses')
    assert loop.run_until(lambda: loop.f.ctl.cmd.sigma > 0.45)
    loop.feed = False
    assert loop.run_until(lambda: loop.f.state is State.STOPPING)
    assert loop.f.stale and loop.f.stop_records[-1]['reason'] == 'stale joint_states'
    # s slowed down from state_timeout on, the brake came at state_brake_timeout
    assert loop.f.state_gaps == 1 and loop.f.state_stops == 1
    assert loop.f.ticks - loop.f.stop_records[-1]['ticks'] == 0
    assert loop.f.last_rejected[0] == 'joint_states'
    assert loop.run_until(lambda: loop.f.at_rest())
    assert loop.f.resume_pending is not None
    loop.feed = True
    assert loop.run_until(lambda: loop.f.state is State.DONE)
    assert any(e.startswith('joint_states are back after') for e in loop.f.events)
    assert any('resumed the interrupted path' in e for e in loop.f.events)
    assert np.linalg.norm(kin.tcp(loop.f.ctl.z[:, 0]) - end) < 1e-3
    loop.assert_safe()


@pytest.mark.parametrize('offset, max_ticks', [(0.8, 3), (0.1, 260)])
def test_large_or_sustained_drift_brakes_and_drops_the_path(kin, offset, max_ticks):
    """A gap above drift_abort (0.5 rad) brakes at once; 0.1 rad after drift_time (0.2 s)."""
    loop = Loop(kin)
    main, _ = loop.line([0.0, 0.0, 0.0], t_tot=1.0)
    loop.f.adopt(main)
    assert loop.run_until(lambda: loop.f.ctl.cmd.sigma > 0.3)
    loop.offset[4] = offset                 # a joint this far from its reference [rad]
    assert loop.run_until(lambda: loop.f.state is State.STOPPING, max_ticks)
    field, value, reason = loop.f.last_rejected
    assert field == 'JointState.position[iiwa_3]' and 'braking' in reason
    assert loop.f.drift_stops == 1 and loop.f.stop_records[-1]['reason'] == 'drift'
    loop.offset[:] = 0.0
    assert loop.run_until(lambda: loop.f.state is State.IDLE)
    loop.run_until(lambda: False, 100)
    assert loop.f.state is State.IDLE and loop.f.resume_pending is None   # dropped
    loop.assert_safe()


def test_after_a_drift_stop_the_dropped_path_can_be_sent_again(kin):
    """A path dropped 0.4 m from its start: the same path again is approached, not rejected."""
    loop = Loop(kin, approach_speed=0.3)
    main, end = loop.line([0.0, 0.0, 0.0], length=0.5, t_tot=1.0)
    loop.f.adopt(main, key='a')
    assert loop.run_until(lambda: np.linalg.norm(
        kin.tcp(loop.f.ctl.z[:, 0]) - main.path.start) > 0.4)
    loop.offset[4] = 0.8                    # a collision-size gap: drift stop at once
    assert loop.run_until(lambda: loop.f.state is State.STOPPING, 3)
    loop.offset[:] = 0.0
    assert loop.run_until(lambda: loop.f.state is State.IDLE)
    assert loop.f.known_keys() == ()        # the dropped path is not counted as run
    d = np.linalg.norm(kin.tcp(loop.f.q_meas) - main.path.start)
    assert d > loop.params['max_start_distance']
    far, _ = loop.line([0.0, 0.0, 0.5])     # another path that far away is still rejected
    assert not loop.f.adopt(far)
    assert loop.f.adopt(main, key='a', what='started a path of 2 poses')
    assert loop.f.state is State.APPROACH
    assert loop.run_until(lambda: loop.f.state is State.DONE, 10000), list(loop.f.events)
    assert np.linalg.norm(kin.tcp(loop.f.ctl.z[:, 0]) - end) < 1e-3
    loop.assert_safe()


def test_the_loops_own_stall_does_not_age_the_states(kin):
    """After a 150 ms stall of the loop the states are still queued: no brake, path done."""
    loop = Loop(kin)
    main, end = loop.line([0.0, 0.0, 0.0], length=0.2, t_tot=0.6)
    loop.f.adopt(main)
    assert loop.run_until(lambda: loop.f.ctl.cmd.sigma > 0.2)
    loop.feed = False                   # the first tick after the stall runs before the states
    loop.tick(stall_ns=150 * T_NS)
    loop.feed = True
    assert loop.run_until(lambda: loop.f.state is State.DONE)
    assert loop.f.state_stops == 0 and loop.f.tick_gaps == 1
    assert _states(loop) == ['state tracking', 'state done']
    loop.assert_safe()


@pytest.mark.parametrize('gap', ['states', 'ticks'])
def test_a_30_ms_gap_is_ridden_through(kin, gap):
    """30 ms without joint states, or a loop stalled 30 ms: s dips, the path is finished."""
    loop = Loop(kin)
    main, end = loop.line([0.0, 0.0, 0.0], length=0.2, t_tot=0.6)
    loop.f.adopt(main)
    assert loop.run_until(lambda: loop.f.ctl.cmd.sigma > 0.3)
    if gap == 'states':
        loop.feed = False
        loop.run_until(lambda: False, 30)
        loop.feed = True
    else:
        loop.tick(stall_ns=30 * T_NS)
    assert loop.run_until(lambda: loop.f.state is State.DONE)
    f = loop.f
    assert _states(loop) == ['state tracking', 'state done'], list(f.events)
    assert (f.state_gaps, f.tick_gaps) == ((1, 0) if gap == 'states' else (0, 1))
    assert f.state_stops == 0 and f.drift_stops == 0
    assert np.linalg.norm(kin.tcp(f.ctl.z[:, 0]) - end) < 1e-3
    loop.assert_safe()


def test_preemption_continues_from_the_reference(kin):
    loop = Loop(kin, approach_speed=0.3)
    main, _ = loop.line([0.0, 0.0, 0.0], t_tot=1.0)
    loop.f.adopt(main, what='started a path of 2 poses')
    assert loop.run_until(lambda: loop.f.ctl.cmd.sigma > 0.4)
    z = loop.f.ctl.z.copy()
    other, end = loop.line([0.0, 0.0, 0.02], length=0.05, t_tot=0.5, direction=(1, 0, 0))
    assert loop.f.adopt(other, what='started a path of 2 poses')
    np.testing.assert_array_equal(loop.f.ctl.z, z)          # same reference state
    assert loop.f.events[-1].startswith('state approach: preempted by a path of 2 poses')
    assert loop.run_until(lambda: loop.f.state is State.DONE)
    assert np.linalg.norm(kin.tcp(loop.f.ctl.z[:, 0]) - end) < 1e-3
    q, qd = np.array([c[0] for c in loop.cmds]), np.array([c[1] for c in loop.cmds])
    T = loop.f.T
    assert np.all(np.abs(np.diff(qd, axis=0)) <= ROBOT.qdd_max * T * (1 + 1e-6) + 1e-9)
    assert np.all(np.abs(np.diff(q, axis=0)) <= ROBOT.qd_max * T + ROBOT.qdd_max * T ** 2)


def test_stop_ramps_s_down_on_the_path_then_idles(kin):
    loop = Loop(kin)
    main, _ = loop.line([0.0, 0.0, 0.0], t_tot=1.0)
    loop.f.adopt(main)
    assert loop.run_until(lambda: loop.f.ctl.cmd.sigma > 0.3)
    assert loop.f.stop('stop requested') and loop.f.state is State.STOPPING
    n0 = len(loop.cmds)
    assert loop.run_until(lambda: loop.f.state is State.IDLE)
    s = np.array([c[3] for c in loop.cmds[n0:]])
    assert np.all(np.diff(s) <= loop.f.T / CFG.ik.stop_time + 1e-9) and s[-1] == 0.0
    assert 'path_error_at_hold' in loop.f.stop_records[-1]
    assert loop.f.stop_records[-1]['path_error_at_hold'] < 1e-3
    assert not loop.f.stop('again')                          # not moving
    loop.assert_safe()


def test_stalled_timing_law_is_warned_once(kin):
    loop = Loop(kin, stall_warning_time=0.05)
    main, _ = loop.line([0.0, 0.0, 0.0], length=0.3, t_tot=0.01)     # 56 m/s asked
    loop.f.adopt(main)
    loop.run_until(lambda: False, 300)
    assert loop.f.stall_warnings == 1 and loop.f.state is State.TRACKING
    assert sum(e.startswith('timing law stalled') for e in loop.f.events) == 1


def _msg(q, qd=None, names=ROBOT.joints):
    return SimpleNamespace(name=list(names), position=list(q),
                           velocity=[] if qd is None else list(qd))


@pytest.mark.parametrize('which, k, value, field', [
    ('q', 3, np.nan, 'JointState.position[iiwa_2]'),
    ('q', 0, 10.0, 'JointState.position[planar_1]'),
    ('qd', 2, 99.0, 'JointState.velocity[iiwa_1]')])
def test_joint_state_check_names_the_field(which, k, value, field):
    check = JointStateCheck(JointStateMapper(ROBOT.joints), ROBOT.q_min, ROBOT.q_max,
                            ROBOT.qd_max, 1e-3, 0.5)
    q, qd = ROBOT.q_home.copy(), np.zeros(ROBOT.n)
    check.read(_msg(q, qd))
    np.testing.assert_array_equal(check.q, q)
    (q if which == 'q' else qd)[k] = value
    with pytest.raises(BadInput) as info:
        check.read(_msg(q, qd))
    assert info.value.field == field
    with pytest.raises(BadInput, match='JointState.name'):
        check.read(_msg(ROBOT.q_home[:-1], names=ROBOT.joints[:-1]))


def test_a_measurement_past_a_limit_gives_a_reference_within_it(kin):
    """Measured q may exceed a limit by the accepted slack; the reference never does."""
    loop = Loop(kin)
    q = ROBOT.q_home.copy()
    q[1] = ROBOT.q_max[1] + 5e-4             # planar_2, within POSITION_SLACK (1e-3)
    loop.f.have_state = False                # as at the node's first joint state
    loop.f.measured(q, np.zeros(ROBOT.n), loop.now)
    assert loop.f.ctl.z[1, 0] == ROBOT.q_max[1]
    loop.meas = (q, np.zeros(ROBOT.n))
    loop.run_until(lambda: False, 20)        # idle: holds within the limits
    loop.assert_safe()
