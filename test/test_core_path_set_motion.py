"""Shipped configuration on cases of the path set (config/path_set.yaml): finish, no chatter.

A fast and a slow case of shapes the method was not tuned on, both formulations, ideal plant,
from rest until rest. Chatter is the share of ticks on which some joint's applied
acceleration jumps by more than half its range in one tick; a swing is a joint's applied
acceleration going from one bound to the other and back within 50 ms (evaluation/metrics.py).
"""
import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.config import config_file
from predictive_ik.core import make_controller, run_closed_loop
from predictive_ik.evaluation.experiment import load_eval_path_file
from predictive_ik.evaluation.metrics import swing_count, SWING_WINDOW
from predictive_ik.paths import distance_to_path, Trajectory
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.robot.static_ik import static_ik

CFG = load_config()
PATHS = load_eval_path_file(config_file('path_set.yaml'))


@pytest.fixture(scope='module')
def kin():
    return default_kinematics(CFG)


@pytest.mark.parametrize('formulation', ['weighted', 'hierarchical'])
@pytest.mark.parametrize('name, t_tot, e_bound, s_min', [
    ('figure8', 1.0, 3e-3, 0.5),   # fast: the local method scales to s 0.67 and leaves by 5 cm
    ('spline1', 4.0, 1e-3, 0.995),  # slow: s ~ 1
])
def test_path_set_case_finishes_without_chatter(kin, name, t_tot, e_bound, s_min, formulation):
    """Finish, limits, chatter <= 0.5 %, swings <= 5 a second, e_max, s_mean.

    Measured on the figure-eight at 1 s: 2.0 / 2.9 swings a second (weighted / hierarchical);
    15 a second weighted before w4 weighed as the secondary task and left the task's
    velocity free (docs/motion_quality.md). The slow case: s_mean 0.998 / 0.999.
    """
    cfg = CFG.with_ik(formulation=formulation)
    path = PATHS[name].path
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    q0 = static_ik(kin, cfg.robot, path.start)
    log = run_closed_loop(ctl, Trajectory(path, t_tot), q0, t_max=12.0 * t_tot + 1.0)
    assert ctl.done, 'the path must be finished and the robot at rest'
    assert np.all(np.abs(log.qdd) <= cfg.robot.qdd_max + 1e-6)
    assert np.all(np.abs(log.qd) <= cfg.robot.qd_max + 1e-6)
    jumps = np.abs(np.diff(log.qdd, axis=0)).max(axis=1)
    assert np.mean(jumps > 0.5 * cfg.robot.qdd_max.max()) <= 0.005
    swings = swing_count(log.qdd, -cfg.robot.qdd_max, cfg.robot.qdd_max,
                         int(round(SWING_WINDOW / ctl.T)))
    assert swings / (log.t.size * ctl.T) <= 5.0
    assert distance_to_path(path, log.tcp).max() <= e_bound
    assert np.mean(log.s[log.sigma < t_tot]) >= s_min


@pytest.mark.parametrize('formulation', ['weighted', 'hierarchical'])
def test_fast_x2_does_not_crawl(kin, formulation):
    """X2 perturbed (seed 1) at 0.8 s, p = 3: the timing law keeps going, no plan outruns s_1.

    Before the rows s_i <= s_1 (NO_PLANNED_SPEEDUP) the hierarchical form stopped at
    sigma 0.33 with s_1 = 0 for 10 s (s_mean 0.031), the weighted one crawled (s_mean 0.091);
    measured after: 0.424 / 0.399, e_max 1.1e-3 / 5.3e-3 m.
    """
    from predictive_ik.paths import paper_path
    cfg = CFG.with_ik(formulation=formulation, instants=3)   # where the crawl was measured
    path, t_tot = paper_path('X2', 1), 0.8
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    qp = ctl.qp
    q0 = static_ik(kin, cfg.robot, path.start)
    ctl.warm_up(q0)
    ctl.start(Trajectory(path, t_tot), q0)
    s_task, outrun = [], 0.0
    for _ in range(int(6.0 / ctl.T)):
        ctl.step()
        s = ctl.x[qp.nu:qp.nv]
        outrun = max(outrun, float(np.max(s[1:] - s[0])))
        if ctl.cmd.sigma < t_tot:
            s_task.append(ctl.cmd.s)
        if ctl.done:
            break
    assert ctl.done, 'X2 at 0.8 s must finish within 6 s'
    assert np.mean(s_task) > 0.3
    assert outrun <= 1e-6


def test_weighted_recovers_from_a_corner_without_swinging(kin):
    """The rounded square at 1.2 s (weighted, p = 3) leaves the path at each corner by 2-3 cm.

    With K e_c of (19) the correction then asked up to 7.7 m/s, which the joints could not
    brake from, and the TCP swung through the path (measured: e_max 5.1e-2 m, e_mean
    8.8e-3 m). On the braking curve (controller.BRAKING_CORRECTION): 2.9e-2 m, 1.8e-3 m.
    """
    cfg = CFG.with_ik(formulation='weighted', instants=3)   # p = 5 does not leave the path
    path, t_tot = PATHS['square'].path, 1.2
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    q0 = static_ik(kin, cfg.robot, path.start)
    log = run_closed_loop(ctl, Trajectory(path, t_tot), q0, t_max=12.0 * t_tot + 1.0)
    assert ctl.done
    e = distance_to_path(path, log.tcp)
    assert e.max() <= 3.5e-2
    assert e.mean() <= 3e-3


def test_shipped_instants_see_a_turn_between_26_and_100_ms(kin):
    """X2 perturbed (seed 2) at 4 s, hierarchical, the shipped p = 5: within the slow limit.

    With p = 3 (1, 26, 100 ms) nothing asked the task between 26 and 100 ms; a turn there was
    seen at 26 ms, too late, and the TCP left the path by 3.25e-3 m with s_1 = 1. p = 5 has a
    row at 57 ms: 6.3e-5 m (docs/motion_quality.md, *Five prediction instants by default*).
    """
    from predictive_ik.paths import paper_path
    cfg = CFG.with_ik(formulation='hierarchical')
    assert cfg.ik.instants == 5
    path, t_tot = paper_path('X2', 2), 4.0
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    q0 = static_ik(kin, cfg.robot, path.start)
    log = run_closed_loop(ctl, Trajectory(path, t_tot), q0)
    assert ctl.done
    assert distance_to_path(path, log.tcp).max() <= 1e-3


def test_hierarchical_elbow_leaves_the_joints_room_to_turn():
    """spline2 perturbed (seed 1) at 4 s, hierarchical, shipped: within the slow limit.

    Alone on its level of (20) the elbow task took every joint velocity the levels above left
    it: planar_1 and iiwa_4 ran at their limits, and at a turn the TCP left the path by
    1.42e-3 m with s_1 = 1. With w4's share of (21) on the level (WEIGHTED_SECONDARY_LEVEL):
    2.1e-6 m, and the elbow still rises (1.391 m mean; it starts at 1.15 m).
    """
    from predictive_ik.evaluation.experiment import run, RunSpec
    spec = RunSpec('spline2', 4.0, 'shipped', 1, formulation='hierarchical',
                   path_file=str(config_file('path_set.yaml')))
    m = run(spec).metrics
    assert m['finished'] and m['limit_violations'] == 0 and m['solver_failures'] == 0
    assert m['e_max'] <= 1e-4, m['e_max']
    assert m['z_elb_mean'] >= 1.35, m['z_elb_mean']


def test_a_joint_held_on_its_position_bound_does_not_stop_the_path(kin):
    """The arch at 3.8 s, seed 1, weighted: iiwa_2 slips 3e-9 rad past its position bound row.

    The elbow task holds iiwa_2 on that row (path_set_holdout2.yaml). DAQP then declared every
    tick infeasible (HiGHS: feasible), the robot braked on 74328 ticks and never reached the
    path's end; the back end now retries such a tick with its rows relaxed by 1e-8
    (qp.INFEASIBLE_SLACK), well inside BOUND_MARGIN = 1e-6.
    """
    from predictive_ik.evaluation.experiment import run, RunSpec
    res = run(RunSpec('arch', 3.8, 'shipped', 1, path_file=config_file('path_set_holdout2.yaml'),
                      formulation='weighted'))
    m = res.metrics
    assert m['finished'] and m['solver_failures'] == 0 and m['limit_violations'] == 0
    q = np.asarray(res.log['q'])
    assert np.min(q[:, 3] + CFG.robot.q_max[3]) <= 2e-6     # iiwa_2 on its lower bound
