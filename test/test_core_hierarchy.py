"""The lexicographic form (20) by the null-space hierarchy: optimal level by level, feasible."""
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from predictive_ik import load_config
from predictive_ik.core import make_controller, run_closed_loop
from predictive_ik.core.level_kernels import (LEVEL_SLACK, null_space_of_rows,
                                              null_space_update, project_rows, RANK_TOL,
                                              solve_on_active_set)
from predictive_ik.paths import distance_to_path, paper_path, path_x1, Trajectory
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.robot.static_ik import static_ik

# no time limit: the tests count failed levels, which DAQP's soft time limit would tie to the
# machine's load
CFG = load_config().with_ik(formulation='hierarchical').with_solver(time_limit=0.0)
LEVELS = ('task', 'scaling', 'secondary', 'smoothing')


@pytest.fixture(scope='module')
def kin():
    return default_kinematics(CFG)


@pytest.fixture(scope='module')
def q_x1(kin):
    return static_ik(kin, CFG.robot, path_x1().start)


def test_null_space_update_against_svd():
    """The trailing basis rows span {x : R x = 0} (orthonormal), for full and deficient rank.

    Also after a first level: the rows left by R1 are reflected for R2 within their span.
    """
    rng = np.random.default_rng(3)
    nv = 12
    x, res = np.zeros(nv), np.zeros(4)

    def update(R, NT, off, d):
        project_rows(R, 0, R.shape[0], NT, off, d, x, np.zeros(R.shape[0]), Wt, res)
        return null_space_update(Wt, R.shape[0], NT, off, d, RANK_TOL, v, w)

    for R in (rng.normal(size=(4, nv)), np.vstack([rng.normal(size=(2, nv))] * 2)):
        NT, Wt, v, w = np.eye(nv), np.zeros((4, nv)), np.zeros(nv), np.zeros(nv)
        rank = update(R, NT, 0, nv)
        assert rank == np.linalg.matrix_rank(R)
        basis = NT[rank:].T
        np.testing.assert_allclose(R @ basis, 0.0, atol=1e-12)
        np.testing.assert_allclose(basis.T @ basis, np.eye(nv - rank), atol=1e-12)
        R2 = rng.normal(size=(3, nv))
        rank2 = update(R2, NT, rank, nv - rank)
        assert rank2 == 3
        basis2 = NT[rank + rank2:].T
        np.testing.assert_allclose(np.vstack([R, R2]) @ basis2, 0.0, atol=1e-12)
        np.testing.assert_allclose(basis2.T @ basis2, np.eye(nv - rank - 3), atol=1e-12)
        assert np.linalg.matrix_rank(np.vstack([R, R2, basis2.T])) == nv


def test_null_space_of_rows_is_the_reflected_identity():
    """The compact WY form from N = I gives null_space_update's basis (full, deficient rank)."""
    rng = np.random.default_rng(4)
    nv = 14
    for R in (rng.normal(size=(5, nv)), np.vstack([rng.normal(size=(2, nv))] * 3)):
        r = R.shape[0]
        NT, Wt, v, w = np.eye(nv), np.zeros((r, nv)), np.zeros(nv), np.zeros(nv)
        Wt[:] = R
        rank = null_space_update(Wt, r, NT, 0, nv, RANK_TOL, v, w)
        NT2 = np.full((nv, nv), np.nan)
        work = [np.zeros((nv, nv)) for _ in range(4)]
        rank2 = null_space_of_rows(R, 0, r, NT2, RANK_TOL, *work, np.zeros(nv))
        assert rank2 == rank == np.linalg.matrix_rank(R)
        np.testing.assert_allclose(NT2[rank:], NT[rank:], atol=1e-13)


def test_active_set_solve_against_daqp():
    """Holding DAQP's own active rows gives DAQP's z and multipliers; a wrong set is refused.

    300 random strictly convex QPs (d <= 30, m <= 60, two-sided rows): the optimal active set
    (from DAQP's multipliers) is accepted and matches, the set with one active row dropped
    is refused (its KKT conditions fail), never accepted with another answer.
    """
    import daqp
    rng = np.random.default_rng(1)
    accepted = refused = 0
    for trial in range(300):
        d, m = int(rng.integers(2, 30)), int(rng.integers(1, 60))
        M = rng.normal(size=(d, d))
        H = M @ M.T + 1e-2 * np.eye(d)
        f, A = 5.0 * rng.normal(size=d), rng.normal(size=(m, d))
        lo, hi = -rng.uniform(0.0, 1.0, m), rng.uniform(0.0, 1.0, m)
        x, _, flag, info = daqp.solve(H, f, A, hi, lo, np.zeros(m, dtype=np.int32),
                                      primal_tol=1e-9)
        assert flag == 1
        lam0 = info['lam'].copy()
        wrong = trial % 2 == 1 and np.any(lam0 != 0.0)
        if wrong:
            lam0[np.flatnonzero(lam0)[0]] = 0.0
        z, lam = np.zeros(d), np.zeros(m)
        work = [np.zeros((d, d)) for _ in range(3)] + [np.zeros(d), np.zeros(d),
                                                       np.zeros(d, dtype=np.intp)]
        ok = solve_on_active_set(H.ravel(), f, A.ravel(), lo, hi, d, m, lam0, 1e-9, z, lam,
                                 *work)
        if wrong:
            assert not ok
            refused += 1
        elif ok:
            np.testing.assert_allclose(z, x, atol=1e-7 * (1.0 + np.abs(x).max()))
            np.testing.assert_allclose(lam, info['lam'], atol=1e-6 * (1.0 + np.abs(lam).max()))
            accepted += 1
    assert accepted >= 140 and refused >= 100, (accepted, refused)


def _kkt_gap(qp, x, level, earlier, active_tol=1e-6):
    """Relative KKT residual of ``level`` at x, the earlier levels' rows held (brute force).

    Level k is optimal at x over {bounds, R_j x fixed for the earlier j} iff its gradient
    g = R_k' (R_k x - b_k) is -(sum of lambda_i a_i over the active rows, with the sign of
    their side) - sum R_j' mu_j. The multipliers are fitted by bounded least squares
    (scipy.optimize.lsq_linear); the return value is |M theta + g| / |R_k|, in the units of
    the level's residual (0: optimal). Every row of the QP counts, the torque rows too.
    """
    d, nc = qp.data, qp.n_rows
    A, lo, hi = d.A[:nc], d.l[:nc], d.u[:nc]
    Ax = A @ x
    scale = np.maximum(np.linalg.norm(A, axis=1), 1e-12)
    up = (hi - Ax) / scale <= active_tol
    dn = (Ax - lo) / scale <= active_tol
    R, b = qp.R[qp.level_rows[level]], qp.b[qp.level_rows[level]]
    g = R.T @ (R @ x - b)
    locks = [qp.R[qp.level_rows[e]] for e in earlier]
    M = np.hstack([A[up].T, A[dn].T] + [r.T for r in locks])
    n_up, n_dn = int(up.sum()), int(dn.sum())
    low = np.concatenate([np.zeros(n_up), np.full(n_dn, -np.inf),
                          np.full(M.shape[1] - n_up - n_dn, -np.inf)])
    high = np.concatenate([np.full(n_up, np.inf), np.zeros(n_dn),
                           np.full(M.shape[1] - n_up - n_dn, np.inf)])
    fit = lsq_linear(M, -g, bounds=(low, high), method='bvls', tol=1e-14)
    return np.linalg.norm(M @ fit.x + g) / np.linalg.norm(R, 2)


def _secondary_excess(qp, x, share):
    """w3 + share w4 at x minus its minimum over the bounds, the levels above held (DAQP).

    The brute force solves the level in the whole of x (no null-space basis): the rows of
    the task and scaling levels are held by equalities on an orthonormal basis of their row
    space. Returned relative to 1 + the minimum (0: x is the level's optimum).
    """
    import daqp
    d, nc = qp.data, qp.n_rows
    R3, b3 = qp.R[qp.level_rows['secondary']], qp.b[qp.level_rows['secondary']]
    R4, b4 = qp.R[qp.level_rows['smoothing']], qp.b[qp.level_rows['smoothing']]
    H = R3.T @ R3 + share * R4.T @ R4
    f = -(R3.T @ b3 + share * R4.T @ b4)
    _, sv, Vt = np.linalg.svd(np.vstack([qp.R[qp.level_rows[lv]] for lv in LEVELS[:2]]),
                              full_matrices=False)
    B = Vt[sv > 1e-9 * sv[0]]
    A = np.vstack([d.A[:nc], B])
    hi = np.concatenate([np.minimum(d.u[:nc], 1e30) + 1e-7, B @ x])
    lo = np.concatenate([np.maximum(d.l[:nc], -1e30) - 1e-7, B @ x])
    sense = np.concatenate([np.zeros(nc), np.full(B.shape[0], 5)]).astype(np.int32)
    x_min, _, flag, _ = daqp.solve(H, f, A, hi, lo, sense)
    assert flag == 1, flag

    def cost(y):
        return 0.5 * np.sum((R3 @ y - b3) ** 2) + 0.5 * share * np.sum((R4 @ y - b4) ** 2)
    return (cost(x) - cost(x_min)) / (1.0 + cost(x_min))


def test_levels_are_lexicographically_optimal(kin, q_x1):
    """On ticks of X1 at 1 s, x meets the bounds and every level meets its KKT conditions.

    The conditions of level k are those of its QP over the bounds with the rows of the
    levels above held (_kkt_gap). The proximal term of the rank-deficient scaling level
    (LEVEL_PROXIMAL) leaves a gap there (measured 1.2e-4 to 2.1e-3 in its residuals' units);
    the task and the last level are exact (< 1e-6). The secondary level's cost is
    w3 + (smoothing / lambda_3) w4 (WEIGHTED_SECONDARY_LEVEL); it is flat in some directions,
    so it is checked by its value against a brute-force solve (_secondary_excess): measured
    -4.6e-7 to -1.2e-7 (the brute force meets the bounds only to 1e-7); the strict level
    w3 + 1e-5 w4 of the local method gives up to 0.14 there.
    """
    ctl = make_controller(kin, CFG.robot, CFG.ik, CFG.solver)
    ctl.start(Trajectory(path_x1(), 1.0), q_x1)
    gaps, excess = [], []
    for k in range(600):
        ctl.step()
        if k % 150 != 149:
            continue
        qp, x = ctl.qp, ctl.x
        assert ctl.cmd.status == 'ok', ctl.cmd.status
        d = qp.data
        Ax = d.A[:qp.n_rows] @ x
        # level k may pass a bound by k LEVEL_SLACK (3e-7 in all, inside BOUND_MARGIN = 1e-6)
        tol = 3 * LEVEL_SLACK + 1e-9
        assert np.all(Ax <= d.u[:qp.n_rows] + tol) and np.all(Ax >= d.l[:qp.n_rows] - tol)
        for j, level in enumerate(LEVELS):
            if level == 'secondary':
                share = CFG.ik.smoothing / CFG.ik.weights[2]
                excess.append(_secondary_excess(qp, x, share))
            else:
                gaps.append((k, level, _kkt_gap(qp, x, level, LEVELS[:j])))
    assert len(gaps) == 12 and len(excess) == 4
    exact = [g for _, level, g in gaps if level in ('task', 'smoothing')]
    proximal = [g for _, level, g in gaps if level == 'scaling']
    assert max(exact) < 1e-6, gaps
    assert max(proximal) < 1e-2, gaps
    assert max(excess) < 1e-6, excess


@pytest.mark.parametrize('t_tot, seed', [(1.0, 1), (1.0, 2), (1.0, 3), (2.0, 0)])
def test_no_failed_level_and_history_free(kin, t_tot, seed):
    """X1, fast (perturbed paths) and slow (nominal): no level fails, cold levels, same run.

    Before the null-space hierarchy, 17-78 % of the ticks had a failed level, and changing
    only the first level's warm start moved X1 1 s e_max from 1.30e-4 to 2.46e-4 m (mean of
    10 seeds). Measured now: seeds 1-3 at 1 s agree to 4 digits. The nominal path at 1 s is
    left out: its e_max comes at the end (sigma 0.84, iiwa_3 and iiwa_5 braking at their
    limits) after the closed loop has grown a 1e-12 rad difference (t 0.11 s) to 1e-3 rad
    (t 1.1 s), so it moves with rounding alone: 3.0e-4 to 4.6e-4 m between numba builds of
    the same code (docs/hierarchy.md).
    """
    path = paper_path('X1', seed) if seed else path_x1()
    q0 = static_ik(kin, CFG.robot, path.start)
    runs = []
    for cold in (False, True):
        ctl = make_controller(kin, CFG.robot, CFG.ik, CFG.solver)
        if cold:    # every level's DAQP without its dual warm start
            ctl.hierarchy.warm_start = False
            first = ctl.hierarchy.first
            solve = first.solve

            def cold_solve(x, update_a=True, _b=first, _s=solve):
                _b._warm = False
                return _s(x, update_a)
            first.solve = cold_solve
        log = run_closed_loop(ctl, Trajectory(path, t_tot), q0, t_max=8.0)
        assert ctl.done
        # (a failed first level is solved again without the first move's box: rate_releases)
        later = sum(n for level, n in ctl.hierarchy.failed.items() if level != 'task')
        assert later == 0, ctl.hierarchy.failed
        assert ctl.stats.failures == 0 and ctl.stats.brakes == 0, ctl.stats
        runs.append(distance_to_path(path, log.tcp).max())
    assert abs(runs[0] - runs[1]) <= 0.05 * runs[0], runs


def test_osqp_first_level_runs(kin, q_x1):
    """The first level may use OSQP (solver.backend); the later ones are DAQP's."""
    cfg = replace(CFG.solver, backend='osqp')
    ctl = make_controller(kin, CFG.robot, CFG.ik, cfg)
    log = run_closed_loop(ctl, Trajectory(path_x1(), 4.0), q_x1, t_max=0.3)
    assert np.all(np.isfinite(log.q))
    assert np.all(np.abs(log.qdd) <= CFG.robot.qdd_max + 1e-6)


def test_later_levels_weigh_w4_as_the_weighted_form_does(kin):
    """Predictive, r = 2: w2 + (smoothing / lambda_2) w4 and w3 + (smoothing / lambda_3) w4.

    The local method keeps the strict levels: 1e-5 |z|^2 on the scaling level, 1e-5 w4 on the
    secondary one (LEVEL_PROXIMAL).
    """
    lam = CFG.ik.weights
    ctl = make_controller(kin, CFG.robot, CFG.ik, CFG.solver)
    plan = dict(zip(LEVELS, ctl.hierarchy._plan_f))
    assert tuple(plan['scaling']) == (1e-5, CFG.ik.smoothing / lam[1]) == (1e-5, 0.01)
    assert tuple(plan['secondary']) == (0.0, CFG.ik.smoothing / lam[2]) == (0.0, 1.0)
    local_cfg = CFG.with_ik(method='local')
    local = make_controller(kin, local_cfg.robot, local_cfg.ik, local_cfg.solver)
    plan = dict(zip(LEVELS, local.hierarchy._plan_f))
    assert tuple(plan['scaling']) == (1e-5, 0.0) and tuple(plan['secondary']) == (0.0, 1e-5)
