"""Stalls of 80-250 ms on the MuJoCo robot: the path is finished; real faults still stop it.

The follower and the shipped controller run in a loop with the MuJoCo plant under its P-PI
loop (``predictive_ik.sim.robot_plant``), which takes the commands as sim_node does: a tick
without a new command continues the last one at its velocity for ``command_timeout``, then
brakes it to rest (``sim_node.continue_command``), and the loop's velocity command is clamped
to DRIVE_SPEED_FACTOR qd_max. Each tick: the plant steps and reports its state, the follower
supervises, the controller steps, the command goes to the plant. A stall withholds one of
these:

* ``commands``: the plant steps and reports, but gets no command (measured under
  ``--rt-priority 0``: a starved sim_node went 50-170 ms without taking a command);
* ``sim``: the plant neither steps nor reports (a frozen sim_node); up to 100 ticks are
  caught up at once afterwards, a longer backlog is dropped (sim_node's MAX_LAG_TICKS);
* ``ik``: the IK loop does not run; the plant continues the last command and reports.
"""
import numpy as np
import pytest
from test_following_state_machine import FollowerLoop, resume_in_process

from predictive_ik.config import load_config
from predictive_ik.core import make_controller
from predictive_ik.following import State
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.ros.parameters import SIM_NODE
from predictive_ik.ros.sim_node import continue_command, DRIVE_SPEED_FACTOR, MAX_LAG_TICKS
from predictive_ik.sim import robot_plant

CFG = load_config()
ROBOT = CFG.robot
T = CFG.ik.period
T_NS = int(round(T * 1e9))
LIMIT_TOL = 1e-6
#: The line of these tests: 0.5 m along y in 1 s from the home TCP (joint speeds up to about
#: 0.8 rad/s, so that a robot held for 100 ms lags by more than drift_tolerance).
LENGTH, T_TOT = 0.5, 1.0


@pytest.fixture(scope='module')
def kin():
    return default_kinematics(CFG, max_batch=16)


class SimRobot:
    """The MuJoCo plant taking commands as sim_node does (module doc)."""

    def __init__(self):
        self.plant = robot_plant(CFG, q0=ROBOT.q_home)
        self.plant.controller.qd_limit = DRIVE_SPEED_FACTOR * ROBOT.qd_max
        self.overspeed = 0.0                # largest measured |qd| / qd_max
        self.q_ref, self.qd_ref = ROBOT.q_home.copy(), np.zeros(ROBOT.n)
        self.qdd_ref = np.zeros(ROBOT.n)
        self.age = 0                      # ticks since the last command
        self.timeout = SIM_NODE['command_timeout'].default
        n = ROBOT.n
        self.out = (np.zeros(n), np.zeros(n), np.zeros(n))
        self.scratch = (np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool))

    def command(self, cmd):
        self.q_ref[:], self.qd_ref[:], self.qdd_ref[:] = cmd.q, cmd.qd, cmd.qdd
        self.age = 0

    def step(self):
        if self.age == 0:
            self.plant.step(self.q_ref, self.qd_ref, self.qdd_ref)
        else:
            self.plant.step(*continue_command(
                self.q_ref, self.qd_ref, self.age * T, self.timeout, ROBOT.qdd_max,
                ROBOT.q_min, ROBOT.q_max, self.out, self.scratch))
        self.age += 1


class SimLoop(FollowerLoop):
    """A PathFollower around the shipped controller, closed by :class:`SimRobot`."""

    MAX_TICKS = 8000

    def __init__(self, kin):
        super().__init__(make_controller(kin, ROBOT, CFG.ik, CFG.solver), kin)
        self.sim = SimRobot()
        self.cmds = []
        self.blocked = None               # (joint, q): a joint measured stuck there
        self.f.measured(self.sim.plant.q, self.sim.plant.qd, self.now)

    def report(self):
        q, qd = self.sim.plant.q.copy(), self.sim.plant.qd.copy()
        self.sim.overspeed = max(self.sim.overspeed, float(np.max(np.abs(qd) / ROBOT.qd_max)))
        if self.blocked is not None:
            q[self.blocked[0]], qd[self.blocked[0]] = self.blocked[1], 0.0
        self.f.measured(q, qd, self.now)

    def ik_tick(self, period_ns=T_NS, deliver=True):
        f = self.f
        resume_in_process(f, f.supervise(self.now, period_ns))
        cmd = f.ctl.step()
        self.cmds.append((cmd.q.copy(), cmd.qd.copy(), cmd.qdd.copy()))
        if deliver:
            self.sim.command(cmd)

    def tick(self, sim=True, report=True, deliver=True):
        self.now += T_NS
        if sim:
            self.sim.step()
            if report:
                self.report()
        self.ik_tick(deliver=deliver)

    def stall(self, what, ticks):
        """Withhold ``what`` (module doc) for ``ticks`` periods."""
        if what == 'commands':
            for _ in range(ticks):
                self.tick(deliver=False)
        elif what == 'sim':
            for _ in range(ticks):
                self.tick(sim=False)
            if ticks <= MAX_LAG_TICKS:          # the backlog is caught up, then reported
                for _ in range(ticks):
                    self.sim.step()
                self.report()
        else:
            for _ in range(ticks):
                self.now += T_NS
                self.sim.step()
                self.report()                   # queued: the loop takes the newest
            self.now += T_NS
            self.sim.step()
            self.report()
            self.ik_tick(period_ns=(ticks + 1) * T_NS)

    def assert_safe(self):
        q, qd, qdd = (np.array(v) for v in zip(*self.cmds))
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd))
        assert np.all(q >= ROBOT.q_min - LIMIT_TOL) and np.all(q <= ROBOT.q_max + LIMIT_TOL)
        assert np.all(np.abs(qd) <= ROBOT.qd_max + LIMIT_TOL), np.max(np.abs(qd))
        assert np.all(np.abs(qdd) <= ROBOT.qdd_max + LIMIT_TOL), np.max(np.abs(qdd))


def _tracking(kin):
    loop = SimLoop(kin)
    main, end = loop.line(length=LENGTH, t_tot=T_TOT)
    assert loop.f.adopt(main, what='started a line')
    assert loop.run_until(lambda: loop.f.ctl.cmd.sigma > 0.3)
    return loop, end


@pytest.mark.parametrize('what, ms', [('commands', 150), ('commands', 250), ('sim', 80),
                                      ('sim', 150), ('sim', 250), ('ik', 150)])
def test_a_stall_the_robot_recovers_from_does_not_cost_the_path(kin, what, ms):
    loop, end = _tracking(kin)
    f = loop.f
    loop.stall(what, ms)
    assert loop.run_until(lambda: f.state is State.DONE), list(f.events)
    assert f.drift_stops == 0, list(f.rejections)
    assert np.linalg.norm(kin.tcp(f.ctl.z[:, 0]) - end) < 1e-3
    # the robot itself comes to the end of the line, at rest
    loop.run_until(lambda: False, 1000)
    assert np.linalg.norm(kin.tcp(loop.sim.plant.q) - end) < 2e-3
    counted = {'commands': f.drift_excess, 'sim': f.state_gaps, 'ik': f.tick_gaps}[what]
    assert counted >= 1, f.values()
    # a frozen sim beyond state_brake_timeout (0.1 s) brakes; the rest of the path resumes
    assert f.state_stops == (1 if what == 'sim' and ms > 100 else 0), list(f.events)
    loop.assert_safe()
    print(what, ms, 'ms:', {k: v for k, v in f.values().items() if k in (
        'state_gaps', 'state_stops', 'drift_excess', 'tick_gaps')},
        f'measured |qd| up to {loop.sim.overspeed:.2f} qd_max')


def test_a_dead_joint_stops_the_path(kin):
    """A joint measured stuck while tracking: resynchronised, then braked, the path dropped."""
    loop, _ = _tracking(kin)
    f = loop.f
    k = 5                                       # iiwa_4: 0.58 rad left to go on the line
    loop.blocked = (k, float(loop.sim.plant.q[k]))
    t0 = f.ticks
    assert loop.run_until(lambda: f.state is State.STOPPING, 3000), list(f.events)
    assert f.drift_stops == 1 and f.stop_records[-1]['reason'] == 'drift'
    assert f.last_rejected[0] == 'JointState.position[iiwa_4]', f.last_rejected
    assert f.drift_excess >= 1                  # resynchronised before it was judged dead
    assert loop.run_until(lambda: f.state is State.IDLE, 3000)
    loop.run_until(lambda: False, 200)
    assert f.state is State.IDLE and f.resume_pending is None
    status = f.values()
    assert status['brakes'] == f.ctl.stats.brakes and status['torque_limited_brakes'] == \
        f.ctl.stats.torque_limited_brakes and status['torque_releases'] >= 0
    # the drift stop's brake (a hold, not counted in brakes) was cut into the torque limits
    assert status['torque_limited_brakes'] >= 1, status
    loop.assert_safe()
    print('dead joint: stopped after', f.stop_records[-1]['ticks'] - t0, 'ticks,',
          f.drift_excess, 'resynchronisations')
