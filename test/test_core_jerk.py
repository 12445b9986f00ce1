"""Jerk input (r = 3): recursive feasibility of the folded rows at tau_1, X1 against r = 2."""
import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.config import config_file
from predictive_ik.core import make_controller, run_closed_loop
from predictive_ik.core.formulation import PredictiveQP
from predictive_ik.core.horizon import Integrator, make_horizon, parabolic_instants
from predictive_ik.core.limits import JointLimits
from predictive_ik.evaluation.experiment import load_eval_path_file
from predictive_ik.evaluation.metrics import compute_metrics
from predictive_ik.paths import distance_to_path, path_x1, Trajectory
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.robot.static_ik import static_ik

T = 1e-3
CFG = load_config()
LIMITS = JointLimits.from_config(CFG.robot)
N = CFG.robot.n
LIMIT_TOL = 1e-6


def jerk_qp():
    h = make_horizon(3, parabolic_instants(3, 0.1, T))
    return PredictiveQP(h, LIMITS, 3, 'elbow_height', move_rate=True)


def first_move_box(qp, z):
    """Return the u_1 that the rows at tau_1 admit for state z.

    That is the box of set_first_move (the rows of position, velocity and (26) folded) and the
    acceleration row of (22).
    """
    p = qp.p
    qp.update(z, np.zeros((p, 3, N)), np.zeros((p, 3)), np.zeros(3), np.zeros((p, N)),
              np.zeros(p))
    qp.set_first_move(z, np.zeros(N), None)
    d = qp.data
    rows = qp._row_d[2] + np.arange(N)                 # qdd(tau_1) = c u_1 + free in [l, u]
    c = d.A[rows, np.arange(N)]
    return np.maximum(d.l[:N], d.l[rows] / c), np.minimum(d.u[:N], d.u[rows] / c)


def test_folded_rows_are_recursively_feasible():
    """From states the box admits, any admitted jerk leads to a state whose box is not empty.

    The states start near the lower viability line (24) of every joint, heading for it
    (qd < 0) with accelerations of either sign, the case in which the task level was
    infeasible on X1 (joint iiwa_5 at q -2.63 rad, qd -1.754 rad/s, qdd 6.9 rad/s^2, on the
    line). 300 ticks of random admitted jerks (half of them at a bound of the box) must keep
    every box non-empty, the velocity within its bounds and the state above the line.
    """
    qp = jerk_qp()
    alpha, beta, gamma, delta = LIMITS.viability()
    integ = Integrator(3, T)
    rng = np.random.default_rng(11)
    starts = 0
    for _ in range(60):
        z = np.zeros((N, 3))
        z[:, 1] = -rng.uniform(0.2, 1.0, N) * LIMITS.upper[1]
        z[:, 0] = (z[:, 1] - delta) / gamma + rng.uniform(0.0, 0.02, N)   # near the line
        z[:, 2] = rng.uniform(-1.0, 1.0, N) * LIMITS.upper[2]
        lo, hi = first_move_box(qp, z)
        if np.any(lo > hi):
            continue                  # not in the folded set: not a state the QP can produce
        starts += 1
        for k in range(300):
            lo, hi = first_move_box(qp, z)
            assert np.all(lo <= hi + 1e-9), (starts, k, np.flatnonzero(lo > hi))
            pick = rng.uniform(size=N)
            u = np.where(pick < 0.25, lo, np.where(pick > 0.75, hi, lo + pick * (hi - lo)))
            integ.step(z, u)
            assert np.all(z[:, 1] >= LIMITS.lower[1] - LIMIT_TOL)
            assert np.all(z[:, 1] - gamma * z[:, 0] >= delta - LIMIT_TOL)
            assert np.all(np.abs(z[:, 2]) <= LIMITS.upper[2] + LIMIT_TOL)
    assert starts >= 10


@pytest.fixture(scope='module', params=('weighted', 'hierarchical'))
def x1_runs(request):
    """X1 at T_tot = 2 s, p = 3, ideal plant, each form: r = 2 and r = 3 until rest.

    Measured (hierarchical, LEVEL_PROXIMAL_JERK): e_max 4.9e-7 m at r = 3, 4.0e-5 m at r = 2;
    RMS jerk 61 against 552 rad/s^3.
    """
    kin = default_kinematics(CFG)
    path = path_x1()
    q0 = static_ik(kin, CFG.robot, path.start)
    out = {}
    for order in (2, 3):
        cfg = CFG.with_ik(order=order, formulation=request.param)
        ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
        log = run_closed_loop(ctl, Trajectory(path, 2.0), q0, t_max=6.0, settle=0.05)
        out[order] = ctl, log
    return out


def test_jerk_order_keeps_x1_as_well_as_acceleration_order(x1_runs):
    """Issue 14: r = 3 e_max <= 2 x r = 2's, RMS jerk below r = 2's, finished, no failures."""
    e, jerk = {}, {}
    for order, (ctl, log) in x1_runs.items():
        assert ctl.stats.failures == 0 and ctl.stats.brakes == 0
        assert ctl.done                                   # at rest after T_tot
        assert np.all(np.abs(log.q) <= CFG.robot.q_max + LIMIT_TOL)
        assert np.all(np.abs(log.qd) <= CFG.robot.qd_max + LIMIT_TOL)
        assert np.all(np.abs(log.qdd) <= CFG.robot.qdd_max + LIMIT_TOL)
        e[order] = distance_to_path(path_x1(), log.tcp).max()
        jerk[order] = compute_metrics(log.as_dict(), path_x1(), 2.0, LIMITS.lower, LIMITS.upper,
                                      T)['jerk_rms']
    assert e[3] <= 2.0 * e[2], e
    assert jerk[3] < jerk[2], jerk
    # the jerk input itself stays within its bound: the applied acceleration moves by at most
    # qddd_max T a tick
    qdd = x1_runs[3][1].qdd
    assert np.all(np.abs(np.diff(qdd, axis=0)) <= CFG.robot.qddd_max * T + 1e-9)


@pytest.mark.parametrize('name, t_tot, e_bound, formulation', [
    ('figure8', 1.0, 3e-4, 'weighted'),   # fast: measured 1.2e-4 m at r = 3, 5.6e-4 at r = 2
    ('spline1', 4.0, 1e-4, 'weighted'),   # slow: measured 1.9e-5 m at r = 3, s_mean 0.96
    ('figure8', 1.0, 3e-4, 'hierarchical'),   # measured 2.7e-6 m (r = 2: 6.9e-4 m)
])
def test_jerk_order_on_path_set_cases(name, t_tot, e_bound, formulation):
    """Jerk input (r = 3) on a fast and a slow path it was not tuned on: finished, no failure."""
    kin = default_kinematics(CFG)
    path = load_eval_path_file(config_file('path_set.yaml'))[name].path
    cfg = CFG.with_ik(order=3, formulation=formulation)
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    log = run_closed_loop(ctl, Trajectory(path, t_tot), static_ik(kin, cfg.robot, path.start),
                          t_max=3.0 * t_tot + 2.0)
    assert ctl.done and ctl.stats.failures == 0
    assert np.all(np.abs(log.qd) <= cfg.robot.qd_max + LIMIT_TOL)
    assert np.all(np.abs(log.qdd) <= cfg.robot.qdd_max + LIMIT_TOL)
    assert distance_to_path(path, log.tcp).max() <= e_bound
