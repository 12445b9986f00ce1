"""The offline elbow bound of docs/experiments/elbow_bound.py keeps its constraints.

On the first 0.3 s of X1 at 1 s (shipped weighted form, seed 1), the bound's knots hold the run's
TCP points, stay within the joints' position bounds, within Qd_max Delta per knot and Qdd_max
Delta^2 per second difference (from rest, q_0 fixed), and raise the elbow above the run's;
with --follow-request's rows the elbow rises no faster than the paper's request. The difference
operators are checked against numpy.diff.
"""
import numpy as np
import pytest
from script_loader import load_script

from predictive_ik import load_config
from predictive_ik.evaluation.experiment import run, RunSpec
from predictive_ik.paths.timing import TimingLaw
from predictive_ik.robot.kinematics import default_kinematics

#: knots of the test window (5 ms apart: 0.3 s)
KNOTS = 60
#: HiGHS' primal feasibility tolerance on the programs' rows [rad] (measured excess 7.9e-8 rad
#: of a second difference, 0.003 rad/s^2)
ROUND = 1e-7


def _module():
    return load_script('docs/experiments/elbow_bound.py')


@pytest.fixture(scope='module')
def window():
    cfg = load_config()
    r = run(RunSpec('X1', 1.0, 'shipped', 1, formulation='weighted'))
    ks = np.flatnonzero(r.log['sigma'] < 1.0)[::5][:KNOTS]
    return cfg, default_kinematics(cfg), r.log['q'][ks], r.log['tcp'][ks], r.log['sigma'][ks]


def _solve(window, rise=None):
    cfg, kin, q_run, x, _ = window
    rob = cfg.robot
    prob = _module().ElbowBound(kin, q_run, x, rob.q_min, rob.q_max, rob.qd_max, rob.qdd_max,
                                0.005, rise)
    z_run, z_bound, err = prob.solve(iters=25)
    return kin, rob, x, q_run, prob.q, z_run, z_bound, err


@pytest.fixture(scope='module')
def bound(window):
    return _solve(window)


def test_difference_rows_are_numpy_diff():
    eb = _module()
    rng = np.random.default_rng(0)
    q = rng.normal(size=(7, 3))
    d1 = eb._difference_rows(7, 3, 1) @ q.ravel()
    assert np.allclose(d1, np.diff(q, axis=0).ravel(), atol=1e-15)
    d2 = eb._difference_rows(7, 3, 2) @ q.ravel()
    padded = np.vstack([q[:1], q])                 # q_(-1) = q_0: from rest
    assert np.allclose(d2, np.diff(padded, 2, axis=0).ravel(), atol=1e-15)


def test_bound_holds_the_tcp_and_the_limits(bound):
    kin, rob, x, q_run, q, _, _, err = bound
    assert np.array_equal(q[0], q_run[0])
    tcp = np.array([kin.tcp(qk) for qk in q])
    assert np.max(np.linalg.norm(tcp - x, axis=1)) == pytest.approx(err)
    assert err < 1e-6
    assert np.all((q >= rob.q_min - ROUND) & (q <= rob.q_max + ROUND))
    v = np.diff(q, axis=0)
    assert np.all(np.abs(v) <= np.asarray(rob.qd_max) * 0.005 + ROUND)
    a = np.diff(np.vstack([q[:1], q]), 2, axis=0)
    assert np.all(np.abs(a) <= np.asarray(rob.qdd_max) * 0.005 ** 2 + ROUND)


def test_bound_raises_the_elbow(bound):
    kin, _, _, q_run, q, z_run, z_bound, _ = bound
    assert z_run == pytest.approx(np.mean([kin.elbow(qk)[2] for qk in q_run]))
    assert z_bound == pytest.approx(np.mean([kin.elbow(qk)[2] for qk in q]))
    # measured: 1.1904 -> 1.2065 m (the run's knots are feasible, the bound starts there)
    assert z_bound > z_run + 0.01


def test_bound_that_follows_the_request_rises_no_faster(window, bound):
    """--follow-request: z_elb rises by at most eta(sigma_(k+1)) - eta(sigma_k) a knot.

    The run rises faster here and there, so its start breaks the elastic rows; the bound ends
    within them, hence below the height z_0 + eta(sigma_k) an exact follower reaches.
    """
    sigma = window[4]
    eta = TimingLaw(1.0).eta(sigma)
    kin, _, _, q_run, q, z_run, z_bound, err = _solve(window, np.diff(eta))
    assert err < 1e-6
    z = np.array([kin.elbow(qk)[2] for qk in q])
    z0 = np.array([kin.elbow(qk)[2] for qk in q_run])
    assert np.max(np.diff(z0) - np.diff(eta)) > 1e-4          # the run overshoots
    assert np.all(np.diff(z) <= np.diff(eta) + 1e-6)
    assert np.all(z <= z[0] + eta + 1e-5)
    # measured: the run 1.1904 m, this bound 1.1885 m, the unbounded one 1.2065 m
    assert z_bound < bound[6] - 0.01
