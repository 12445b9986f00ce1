"""The offline timing bound of docs/experiments/scaling_bound.py keeps its constraints.

The acceleration's Jacobian is checked against central differences. On the first 0.2 s of
nominal time of X2 at 0.8 s (shipped weighted form, seed 1), the first guess taken from the run
gives the run's s_mean, and the bound's knots keep the TCP on x(sigma_k), every joint within its
position, velocity and acceleration bounds (from rest, q_0 fixed), s <= 1, and take the window
in less wall time than the run (measured: 0.2436 s against 0.2453 s in 15 programs).
"""
import numpy as np
import pytest
from script_loader import load_script

from predictive_ik import load_config
from predictive_ik.evaluation.experiment import resolve_path, run, RunSpec
from predictive_ik.paths import Trajectory
from predictive_ik.robot.kinematics import default_kinematics

#: the test window [s of nominal time] and its knots
WINDOW, KNOTS = 0.2, 51
#: X2's nominal duration in the test [s]
T_TOT = 0.8
#: HiGHS' feasibility tolerance, relative to a bound (the rows are in rad/s^2 and rad)
ROUND = 1e-6


def _module():
    return load_script('docs/experiments/scaling_bound.py')


@pytest.fixture(scope='module')
def case():
    cfg = load_config()
    spec = RunSpec('X2', T_TOT, 'shipped', 1, formulation='weighted')
    r = run(spec)
    traj = Trajectory(resolve_path(spec).path, T_TOT)
    return cfg, default_kinematics(cfg), traj, r


def test_acceleration_jacobian_is_central_differences(case):
    cfg, kin, traj, _ = case
    sb = _module()
    rng = np.random.default_rng(3)
    N, n = 6, len(cfg.robot.qd_max)
    sigma = np.linspace(0.0, 0.05, N)
    q = rng.normal(0.0, 0.1, (N, n))
    h = 0.01 + 0.005 * rng.random(N - 1)
    prob = sb.ScalingBound(kin, traj, sigma, q, h, cfg.robot)
    A = prob._acceleration_jacobian(q, h).toarray()
    z = np.concatenate([q.ravel(), h])
    num = np.empty_like(A)
    for i in range(z.size):
        for sign in (1.0, -1.0):
            zz = z.copy()
            zz[i] += sign * 1e-7
            a = prob.accelerations(zz[:N * n].reshape(N, n), zz[N * n:]).ravel()
            num[:, i] = a if sign > 0 else (num[:, i] - a) / 2e-7
    np.testing.assert_allclose(A, num, rtol=1e-5, atol=1e-3)


def test_first_guess_gives_the_runs_s_mean(case):
    _, _, _, r = case
    sb = _module()
    sigma, q, h = sb.first_guess(r.log, T_TOT, 201)
    assert sigma[0] == 0.0 and sigma[-1] == T_TOT
    assert T_TOT / np.sum(h) == pytest.approx(r.metrics['s_mean'], abs=2e-3)
    k = np.searchsorted(r.log['t'], np.cumsum(h)[50])
    np.testing.assert_allclose(q[51], r.log['q'][k], atol=2e-3)


def test_bound_keeps_its_constraints(case):
    cfg, kin, traj, r = case
    sb = _module()
    rob = cfg.robot
    sigma, q, h = sb.first_guess(r.log, T_TOT, 201)
    sigma, q, h = sigma[:KNOTS], q[:KNOTS], h[:KNOTS - 1]
    assert sigma[-1] == pytest.approx(WINDOW)
    prob = sb.ScalingBound(kin, traj, sigma, q, h, rob)
    t_guess, t_bound = prob.solve(iters=15)
    # the guess's steps, at least the nominal ones (s <= 1; the run's log keeps s to 1e-3 s)
    assert t_guess == pytest.approx(np.sum(np.maximum(h, np.diff(sigma))))
    assert t_guess == pytest.approx(np.sum(h), abs=2e-3)
    assert t_bound < t_guess - 1e-3                      # faster than the run
    p = np.array([kin.tcp(qk) for qk in prob.q])
    assert np.max(np.linalg.norm(p - traj.x(sigma), axis=1)) < 1e-6
    np.testing.assert_array_equal(prob.q[0], q[0])
    assert np.all(prob.h >= np.diff(sigma) - 1e-12)     # s <= 1
    assert np.all(prob.q >= np.asarray(rob.q_min) - 1e-9)
    assert np.all(prob.q <= np.asarray(rob.q_max) + 1e-9)
    v = prob.velocities(prob.q, prob.h)
    a = prob.accelerations(prob.q, prob.h)
    assert np.max(np.abs(v) / np.asarray(rob.qd_max)) <= 1.0 + ROUND
    assert np.max(np.abs(a) / np.asarray(rob.qdd_max)) <= 1.0 + ROUND
    rep = prob.report()
    assert rep['path_error'] < 1e-6
    assert rep['velocity'] <= 1.0 + ROUND and rep['acceleration'] <= 1.0 + ROUND
