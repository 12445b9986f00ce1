"""The condensed QP (18)-(26): rows against brute-force prediction, update path = fresh build."""
from dataclasses import replace

import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.core.certificate import kkt_certificate
from predictive_ik.core.formulation import BOUND_MARGIN, NULL_SPACE_ELBOW_MOVE, PredictiveQP
from predictive_ik.core.horizon import make_horizon, parabolic_instants, transition
from predictive_ik.core.kernels import (brake_share, gram_cholesky, null_move_from_factor,
                                        pinv_apply)
from predictive_ik.core.limits import JointLimits
from predictive_ik.core.qp import DaqpBackend, OsqpBackend

T = 1e-3
CFG = load_config()
LIMITS = JointLimits.from_config(CFG.robot)
N = CFG.robot.n
WEIGHTS = {'task': 1e6, 'scaling': 1e3, 'secondary': 10.0, 'smoothing': 1.0}


def make_qp(order=2, p=3, secondary='elbow_height'):
    h = make_horizon(order, parabolic_instants(p, 0.1, T))
    return PredictiveQP(h, LIMITS, 3, secondary)


def tick_data(rng, qp, scale=1.0):
    """Make a random but plausible tick: state inside the limits, Jacobians, velocities."""
    z = np.zeros((N, qp.r))
    z[:, 0] = rng.uniform(-0.5, 0.5, N) * LIMITS.upper[0]
    if qp.r >= 2:
        z[:, 1] = rng.uniform(-0.3, 0.3, N) * LIMITS.upper[1]
    if qp.r >= 3:
        z[:, 2] = rng.uniform(-0.3, 0.3, N) * LIMITS.upper[2]
    J = rng.normal(size=(qp.p, 3, N)) * 0.5
    v = rng.normal(size=(qp.p, 3)) * scale
    ec = rng.normal(size=3) * 0.01
    Je = rng.normal(size=(qp.p, N)) * 0.3
    rate = np.abs(rng.normal(size=qp.p))
    return z, J, v, ec, Je, rate


def brute_force_states(order, z, u, tau):
    """States (p, n, r) at tau by stepping 1/16 ms with the exact per-step transition."""
    dt = T / 16.0
    phi, gamma = transition(dt, order)
    starts = np.concatenate(([0.0], tau[:-1]))
    w = z.copy()
    out, t, k = [], 0.0, 0
    for target in tau:
        while t < target - 1e-15:
            j = np.searchsorted(starts, t + 1e-15, side='right') - 1
            w = w @ phi.T + np.outer(u[j], gamma)
            k += 1
            t = k * dt
        out.append(w.copy())
    return np.array(out)


@pytest.mark.parametrize('order', [1, 2, 3])
def test_rows_match_brute_force_prediction(order):
    rng = np.random.default_rng(order)
    qp = make_qp(order=order)
    z, J, v, ec, Je, rate = tick_data(rng, qp)
    qp.update(z, J, v, ec, Je, rate)
    x = rng.normal(size=qp.nv)
    u = x[:qp.nu].reshape(qp.c, N)
    s = x[qp.nu:]
    states = brute_force_states(order, z, u, qp.h.tau)       # (p, n, r)
    ax = qp.data.A @ x
    for d in range(order):                                   # (22): F_d u vs q^(d) - L_d z0
        rows = slice(qp._row_d[d], qp._row_d[d] + qp.p * N)
        free = qp.h.Ls[d] @ z.T
        np.testing.assert_allclose(ax[rows].reshape(qp.p, N), states[:, :, d] - free,
                                   atol=1e-10)
        margin = BOUND_MARGIN
        if order == 3 and d == 1:      # braking headroom with jerk as input
            margin += LIMITS.upper[2] ** 2 / (2.0 * LIMITS.upper[3])
        np.testing.assert_allclose(qp.data.u[rows].reshape(qp.p, N),
                                   LIMITS.upper[d] - margin - free, atol=1e-12)
    qd = states[:, :, 1] if order >= 2 else u                # velocity at tau_i^-
    resid = np.einsum('iab,ib->ia', J, qd) - s[:, None] * v - ec     # K e_c unscaled
    if order == 2:                     # (19) as printed: K e_c inside X', scaled by s
        scaled = PredictiveQP(qp.h, LIMITS, 3, 'elbow_height', clik_scaled=True)
        scaled.update(z, J, v, ec, Je, rate)
        np.testing.assert_allclose(
            (scaled.A1 @ x - scaled.b1).reshape(qp.p, 3),
            np.einsum('iab,ib->ia', J, qd) - s[:, None] * (v + ec), atol=1e-10)
    np.testing.assert_allclose((qp.A1 @ x - qp.b1).reshape(qp.p, 3), resid, atol=1e-10)
    np.testing.assert_allclose(qp.A3 @ x - qp.b3, np.einsum('ib,ib->i', Je, qd) - rate,
                               atol=1e-10)
    if order >= 2:                                           # (26): qd <= alpha q + beta
        alpha, beta, gamma, delta = LIMITS.viability()
        rows = slice(qp._row_via[0][0], qp._row_via[0][0] + qp.p * N)
        lhs_minus_rhs = ax[rows] - qp.data.u[rows]
        direct = (states[:, :, 1] - alpha * states[:, :, 0] - beta + BOUND_MARGIN).reshape(-1)
        np.testing.assert_allclose(lhs_minus_rhs, direct, atol=1e-10)


@pytest.mark.parametrize('order', [1, 2, 3])
def test_joint_range_rows_pull_to_mid_range_at_the_paths_rate(order):
    """w3 of joint_range: qd(tau_i) - rate_i (q_mid - L_0 z0(tau_i)), against brute force."""
    rng = np.random.default_rng(10 + order)
    qp = make_qp(order=order, secondary='joint_range')
    z, J, v, ec, Je, rate = tick_data(rng, qp)
    qp.update(z, J, v, ec, Je, rate)
    x = rng.normal(size=qp.nv)
    u = x[:qp.nu].reshape(qp.c, N)
    states = brute_force_states(order, z, u, qp.h.tau)
    qd = states[:, :, 1] if order >= 2 else u
    mid = 0.5 * (LIMITS.upper[0] + LIMITS.lower[0])
    free_q = qp.h.Ls[0] @ z.T
    np.testing.assert_allclose((qp.A3 @ x - qp.b3).reshape(qp.p, N),
                               qd - rate[:, None] * (mid - free_q), atol=1e-10)


@pytest.mark.parametrize('frees_task', [False, True])
@pytest.mark.parametrize('order', [2, 3])
def test_minimum_norm_rows_are_w4s_velocity_rows(order, frees_task):
    """w3 of minimum_norm (r >= 2): the joint velocity beyond w4's target, at unit weight."""
    rng = np.random.default_rng(20 + order)
    h = make_horizon(order, parabolic_instants(3, 0.1, T))
    qp = PredictiveQP(h, LIMITS, 3, 'minimum_norm', frees_task=frees_task)
    z, J, v, ec, Je, rate = tick_data(rng, qp)
    qp.update(z, J, v, ec, Je, rate)
    x = rng.normal(size=qp.nv)
    u = x[:qp.nu].reshape(qp.c, N)
    qd = brute_force_states(order, z, u, qp.h.tau)[:, :, 1]
    vel = slice(qp._vel_rows.start, qp._vel_rows.stop)
    w4 = (qp.A4[vel] @ x - qp.b4[vel]) / qp._sqrt_vel
    np.testing.assert_allclose(qp.A3 @ x - qp.b3, w4, atol=1e-10)
    target = np.zeros((qp.p, N))
    if qp.frees_task:                  # J^+ (s_plan v + K e_c), s_plan = 1
        for i in range(qp.p):
            target[i] = np.linalg.pinv(J[i]) @ (v[i] + ec)
    np.testing.assert_allclose((qp.A3 @ x - qp.b3).reshape(qp.p, N), qd - target, atol=1e-9)


def test_affine_bounds_equal_direct_evaluation():
    rng = np.random.default_rng(3)
    for order in (1, 2, 3):
        qp = make_qp(order=order)
        z = tick_data(rng, qp)[0]
        qp.update(*tick_data(rng, qp)[:1], *tick_data(rng, qp)[1:])
        qp.update(z, *tick_data(rng, qp)[1:])
        l_aff, u_aff = qp.data.l.copy(), qp.data.u.copy()
        qp._bounds_direct(z)
        np.testing.assert_allclose(qp.data.l, l_aff, atol=1e-12)
        np.testing.assert_allclose(qp.data.u, u_aff, atol=1e-12)


def test_update_path_equals_fresh_build():
    rng = np.random.default_rng(7)
    warm = make_qp()
    data = [tick_data(rng, warm) for _ in range(3)]
    for d in data:
        warm.update(*d)
        warm.set_weighted_cost(WEIGHTS)
    fresh = make_qp()
    fresh.update(*data[-1])
    fresh.set_weighted_cost(WEIGHTS)
    for name in ('P', 'q', 'A', 'l', 'u'):
        np.testing.assert_array_equal(getattr(warm.data, name), getattr(fresh.data, name))
    np.testing.assert_array_equal(warm.R, fresh.R)


def test_move_rate_box_bounds_the_first_move_only():
    """set_first_move: u_1 in [u_prev -+ delta] within (22); release gives the bounds back."""
    qp = make_qp()
    n, lo, hi = qp.n, qp.data.l.copy(), qp.data.u.copy()
    u_prev = np.linspace(-11.0, 11.0, n)
    delta = np.full(n, 4.0)
    qp.set_first_move(np.zeros((n, 2)), u_prev, delta)
    np.testing.assert_allclose(qp.data.l[:n], np.maximum(u_prev - 4.0, lo[:n]))
    np.testing.assert_allclose(qp.data.u[:n], np.minimum(u_prev + 4.0, hi[:n]))
    np.testing.assert_array_equal(qp.data.l[n:], lo[n:])
    np.testing.assert_array_equal(qp.data.u[n:], hi[n:])
    assert qp.data.u[n - 1] == hi[n - 1] and qp.data.l[0] == lo[0]     # clipped at +-12
    qp.release_first_move()
    np.testing.assert_array_equal(qp.data.l, lo)
    np.testing.assert_array_equal(qp.data.u, hi)


@pytest.mark.parametrize('backend', [OsqpBackend, DaqpBackend])
def test_warm_solver_equals_fresh_set_up(backend):
    rng = np.random.default_rng(11)
    qp = make_qp()
    settings = replace(CFG.solver, time_limit=0.0, max_iter=100000, eps_abs=1e-8, eps_rel=1e-8)
    solver = backend(qp.data, settings)
    x = np.zeros(qp.nv)
    for _ in range(4):                                       # values change, pattern fixed
        qp.update(*tick_data(rng, qp, scale=0.3))
        qp.set_weighted_cost(WEIGHTS)
        assert solver.solve(x, update_a=False).ok
    x_fresh = np.zeros(qp.nv)
    assert backend(qp.data, settings).solve(x_fresh).ok
    if backend is DaqpBackend:
        np.testing.assert_allclose(x, x_fresh, atol=1e-9)
    else:   # OSQP: the weighted QP is ill-conditioned in u (see README), compare the optimum
        d = qp.data

        def cost(y):
            return 0.5 * y @ d.P @ y + d.q @ y
        assert abs(cost(x) - cost(x_fresh)) <= 1e-6 * abs(cost(x_fresh))


def test_kkt_certificate_confirms_daqp_and_rejects_a_perturbed_point():
    rng = np.random.default_rng(5)
    qp = make_qp()
    qp.update(*tick_data(rng, qp, scale=0.3))
    qp.set_weighted_cost(WEIGHTS)
    x = np.zeros(qp.nv)
    assert DaqpBackend(qp.data, CFG.solver).solve(x).ok
    d = qp.data
    cert = kkt_certificate(d.P, d.q, d.A, d.l, d.u, x)
    assert cert.ok and cert.max_step < 1e-6
    x_bad = x.copy()
    x_bad[0] += 0.5
    bad = kkt_certificate(d.P, d.q, d.A, d.l, d.u, x_bad)
    assert not (bad.ok and bad.max_step < 1e-3)


def test_kkt_certificate_with_dependent_active_rows():
    """x1 <= 1, x2 <= 1 and x2 - x1 <= 0 all active at the optimum (1, 1) of |x - (3, 1.5)|^2.

    The least-squares multipliers are (3, 2, -1) (a negative one on an upper row); the
    right-signed (4, 1, 0) exists, so the point is certified; (1, 0.5) is not optimal.
    """
    P = 2.0 * np.eye(2)
    q = -2.0 * np.array([3.0, 1.5])
    A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 1.0]])
    lo, hi = np.full(3, -np.inf), np.array([1.0, 1.0, 0.0])
    assert kkt_certificate(P, q, A, lo, hi, np.array([1.0, 1.0])).ok
    assert not kkt_certificate(P, q, A, lo, hi, np.array([1.0, 0.5])).ok


def test_daqp_presolve_drops_only_rows_that_cannot_bind():
    """Screened and unscreened DAQP give the same x, near the limits (rows kept) and away."""
    rng = np.random.default_rng(13)
    for near_limit in (False, True):
        qp = make_qp()
        z, J, v, ec, Je, rate = tick_data(rng, qp, scale=0.3)
        if near_limit:          # joints 0 and 4 close to q_max, moving towards it
            z[[0, 4], 0] = LIMITS.upper[0][[0, 4]] - 0.05
            z[[0, 4], 1] = 0.2 * LIMITS.upper[1][[0, 4]]
        qp.update(z, J, v, ec, Je, rate)
        qp.set_weighted_cost(WEIGHTS)
        screened = DaqpBackend(qp.data, CFG.solver)
        x = np.zeros(qp.nv)
        assert screened.solve(x, update_a=False).ok
        n_static = qp.data.n_static
        qp.data.n_static = 0                 # every row handed to DAQP
        full = DaqpBackend(qp.data, CFG.solver)
        qp.data.n_static = n_static
        x_full = np.zeros(qp.nv)
        assert full.solve(x_full, update_a=False).ok
        np.testing.assert_allclose(x, x_full, atol=1e-9)
        assert full.rows_used == qp.data.nc - qp.nv
        assert screened.rows_used < full.rows_used
        if near_limit:
            assert screened.rows_used > 0
        d = qp.data
        ax = d.A @ x
        assert np.all(ax >= d.l - 1e-9) and np.all(ax <= d.u + 1e-9)


def test_daqp_time_limit_is_reported_as_a_failed_solve():
    """solver.time_limit reaches DAQP (exit flag -7): the solve is not ok, x is left alone."""
    rng = np.random.default_rng(17)
    qp = make_qp(p=5)
    qp.update(*tick_data(rng, qp, scale=3.0))
    qp.set_weighted_cost(WEIGHTS)
    x = np.full(qp.nv, 7.0)
    res = DaqpBackend(qp.data, replace(CFG.solver, time_limit=1e-9)).solve(x, update_a=False)
    assert not res.ok and res.status == 'daqp:-7'          # cold start: about 80 iterations
    np.testing.assert_array_equal(x, 7.0)
    res = DaqpBackend(qp.data, replace(CFG.solver, time_limit=0.0)).solve(x)
    assert res.ok and res.iterations > 30


def test_first_move_ramp_bound_against_brute_force():
    """With the ramp, u_1 <= top solves c u + max(a0 + g u, 0)^2 / (2 j) = h (22), (26).

    Brute force: the largest u on a fine grid that meets the inequality on each row at
    tau_1, for r = 2 (a = u_1) and r = 3 (a = qdd0 + T u_1).
    """
    rng = np.random.default_rng(5)
    for order in (2, 3):
        h = make_horizon(order, parabolic_instants(3, 0.1, T))
        qp = PredictiveQP(h, LIMITS, 3, 'elbow_height', move_rate=True)
        z, J, v, ec, Je, rate = tick_data(rng, qp)
        qp.update(z, J, v, ec, Je, rate)
        n = qp.n
        u_prev = rng.uniform(-8.0, 8.0, n)
        qp.set_first_move(z, u_prev, np.full(n, 4.0) if order == 2 else None)
        top, bot = qp.data.u[:n].copy(), qp.data.l[:n].copy()
        qp.release_first_move()
        qp.update(z, J, v, ec, Je, rate)
        inv = 0.5 / LIMITS.upper[3]
        a0 = z[:, 2] if order == 3 else np.zeros(n)
        g = 1.0 if order == 2 else T
        grid = np.linspace(-LIMITS.upper[order][0], LIMITS.upper[order][0], 200001)
        for j in range(n):
            ok = np.ones_like(grid, dtype=bool)
            box = (u_prev[j] - 4.0, u_prev[j] + 4.0) if order == 2 else (-np.inf, np.inf)
            ok &= (grid >= box[0]) & (grid <= box[1])
            for k, row in enumerate(qp.folded_rows[j::n]):
                c = qp.data.A[row, j]
                ramp = inv[j] if k > 0 else 0.0          # the position row has no ramp
                acc = a0[j] + g * grid
                ok &= c * grid + np.maximum(acc, 0.0) ** 2 * ramp <= qp.data.u[row]
                ok &= c * grid - np.minimum(acc, 0.0) ** 2 * ramp >= qp.data.l[row]
            assert ok.any()
            step = grid[1] - grid[0]
            assert abs(grid[ok].max() - top[j]) <= 2 * step, (order, j)
            assert abs(grid[ok].min() - bot[j]) <= 2 * step, (order, j)


@pytest.mark.parametrize('damps_elbow, frees_task', [(True, False), (False, False),
                                                     (False, True), (True, True)])
def test_w4_velocity_rows_damp_the_velocity_beyond_the_elbow_request(damps_elbow, frees_task):
    """w4's velocity rows are sqrt(share) (qd(tau_i) - qd_e,i - qd_t,i), against brute force.

    qd_t,i = J_i^+ (s_i v_i + K e_c), the task's least-norm velocity at the last plan's s_i
    (FREE_TASK_VELOCITY), or 0.

    qd_e,i = a_i N Je_i^T rate_i / (Je_i N Je_i^T), N = I - J_i^+ J_i: the least-norm move
    that meets the elbow request with the task held (NULL_SPACE_ELBOW_MOVE), scaled into the
    velocity bounds (instant 1: Je near singular) and by the largest a_i <= 1 that keeps the
    task's least-norm velocity J_i^+ v_i s_i plus the move within min(Qd, Qdd tau_p) where the
    move drives a joint further out; 0 when w4 damps the elbow too. The elbow level then asks
    the rate that move meets, Je_i qd_e,i (the request itself when w4 damps the elbow).
    """
    assert NULL_SPACE_ELBOW_MOVE
    rng = np.random.default_rng(11)
    h = make_horizon(2, parabolic_instants(3, 0.1, T))
    qp = PredictiveQP(h, LIMITS, 3, 'elbow_height', damps_elbow=damps_elbow,
                      frees_task=frees_task)
    z, J, v, ec, Je, rate = tick_data(rng, qp)
    Je[0] *= 1e-3
    s_plan = np.array([1.0, 0.8, 0.5])
    qp.update(z, J, v, ec, Je, rate, s_plan)
    x = rng.normal(size=qp.nv)
    u = x[:qp.nu].reshape(qp.c, N)
    qd = brute_force_states(2, z, u, qp.h.tau)[:, :, 1]
    pinv = np.linalg.pinv(J)                                        # (p, n, 3)
    null = np.eye(N)[None] - pinv @ J
    move = np.einsum('ijk,ik->ij', null, Je)
    qd_e = move * (rate / np.einsum('ij,ij->i', Je, move))[:, None]
    np.testing.assert_allclose(np.einsum('iaj,ij->ia', J, qd_e), 0.0, atol=1e-9)  # task held
    np.testing.assert_allclose(np.einsum('ij,ij->i', Je, qd_e), rate, rtol=1e-9)  # request met
    over = np.max(np.abs(qd_e) / LIMITS.upper[1], axis=1)
    assert over[0] > 1.0 and np.all(over[1:] < 1.0)     # the velocity cap acts at instant 1
    qd_e /= np.maximum(over, 1.0)[:, None]
    task = np.einsum('ijk,ik->ij', pinv, v * s_plan[:, None])
    brake = np.minimum(LIMITS.upper[1], LIMITS.upper[2] * qp.h.tau[-1])
    with np.errstate(divide='ignore'):                  # the bound each joint sets on a_i
        bound = np.where(qd_e > 0, (brake - task) / qd_e, (brake + task) / -qd_e)
    share = np.clip(np.min(bound, axis=1), 0.0, 1.0)
    grid = np.linspace(0.0, 1.0, 10001)
    for i in range(qp.p):                                # a_i is the largest feasible a
        total = task[i] + grid[:, None] * qd_e[i]
        bad = (np.abs(total) > brake) & (np.sign(total) == np.sign(qd_e[i]))
        ok = ~bad.any(axis=1)
        assert abs(share[i] - (grid[ok].max() if ok[0] else 0.0)) <= 1e-4
    assert share.min() < 1.0                            # the brake cap acts somewhere
    qd_e *= share[:, None] * (not damps_elbow)
    qd_t = np.einsum('ijk,ik->ij', pinv, v * s_plan[:, None] + ec[None]) * frees_task
    np.testing.assert_allclose(np.einsum('iaj,ij->ia', J, qd_t),
                               (v * s_plan[:, None] + ec[None]) * frees_task, atol=1e-9)
    rows = slice(qp._vel_row0, qp._vel_row0 + qp.p * N)
    np.testing.assert_allclose((qp.R[rows] @ x - qp.b[rows]).reshape(qp.p, N),
                               qp._sqrt_vel * (qd - qd_e - qd_t), atol=1e-10)
    # the elbow level asks what the capped move meets (the paper's request without w4's move)
    asked = rate if damps_elbow else np.einsum('ij,ij->i', Je, qd_e)
    elbow = qp.level_rows['secondary']
    np.testing.assert_allclose(qp.R[elbow] @ x - qp.b[elbow],
                               np.einsum('ij,ij->i', Je, qd) - asked, atol=1e-10)


def task_null_move(Ji, vi, si, w, task_qd, work):
    """Project w as fill_residuals does: factor J J^T, then N w (False below rank m)."""
    m = Ji.shape[0]
    if not gram_cholesky(Ji, work[:m * m]):
        return False
    null_move_from_factor(Ji, work[:m * m], vi, si, w, task_qd, work[m * m:m * m + m],
                          work[m * m + m:])
    return True


def task_velocity(Ji, t, G, out):
    """Set out to J^+ t as fill_residuals does for w4 (0 and False below rank m)."""
    if not gram_cholesky(Ji, G):
        out[:] = 0.0
        return False
    pinv_apply(Ji, G, t, out)
    return True


@pytest.mark.parametrize('m', [3, 6])
def test_task_null_move_against_the_pseudo_inverse(m):
    """N w = w - J^+ J w and J^+ v s for random J (m x 9); a rank-deficient J leaves both."""
    rng = np.random.default_rng(m)
    work = np.zeros(m * (m + 2))
    task = np.zeros(N)
    for _ in range(50):
        Ji, w, vi = rng.normal(size=(m, N)), rng.normal(size=N), rng.normal(size=m)
        got = w.copy()
        assert task_null_move(Ji, vi, 0.7, got, task, work)
        np.testing.assert_allclose(got, (np.eye(N) - np.linalg.pinv(Ji) @ Ji) @ w, atol=1e-10)
        np.testing.assert_allclose(Ji @ got, 0.0, atol=1e-10)
        np.testing.assert_allclose(task, np.linalg.pinv(Ji) @ (0.7 * vi), atol=1e-10)
    Ji = rng.normal(size=(m, N))
    Ji[-1] = Ji[0]                                       # rank m - 1: no Cholesky pivot
    got, task[:] = w.copy(), 0.0
    assert not task_null_move(Ji, vi, 1.0, got, task, work)
    np.testing.assert_array_equal(got, w)
    assert not task.any()


@pytest.mark.parametrize('m', [3, 6])
def test_task_velocity_against_the_pseudo_inverse(m):
    """J^+ t for random J (m x 9); a rank-deficient J gives 0 and False."""
    rng = np.random.default_rng(10 + m)
    G, out = np.zeros(m * m), np.zeros(N)
    for _ in range(50):
        Ji, t = rng.normal(size=(m, N)), rng.normal(size=m)
        want = np.linalg.pinv(Ji) @ t
        assert task_velocity(Ji, t.copy(), G, out)
        np.testing.assert_allclose(out, want, atol=1e-10)
    Ji[-1] = Ji[0]
    assert not task_velocity(Ji, t.copy(), G, out)
    assert not out.any()


def test_brake_share_is_the_largest_feasible_fraction():
    rng = np.random.default_rng(4)
    brake = np.full(N, 1.2)
    grid = np.linspace(0.0, 1.0, 20001)
    for _ in range(200):
        task, move = rng.uniform(-1.5, 1.5, N), rng.normal(size=N)
        got = brake_share(task, move, 0.8, brake)
        total = task[None] + grid[:, None] * 0.8 * move[None]
        bad = (np.abs(total) > brake) & (np.sign(total) == np.sign(move))
        ok = ~bad.any(axis=1)
        want = grid[ok].max() if ok.any() and ok[0] else 0.0
        assert abs(got - want) <= 1e-4
