"""Compiled (numba) kernels of the 1 ms path: the QP values of one tick and the applied move.

Why compiled: on these machines a numpy call on the tick's small arrays costs 1-2 us however
little it computes, and the vectorised tick made more than 100 of them (line profile; X1,
p = 3: 0.39 ms a tick, against the 0.25 ms asked). Each kernel below replaces 5-20 such calls
with one call of a few us; the arithmetic is that of the numpy expressions given in the
docstrings. The kernels write into arrays allocated by their owners and allocate nothing.
They are compiled on first use and cached on disk (numba ``cache=True``).
"""
from numba import njit
import numpy as np

#: numba options of every kernel: compiled once, cached, no Python objects inside.
JIT = dict(cache=True, nogil=True, fastmath=False, boundscheck=False)


@njit(**JIT)
def predict_configurations(Ls0, z, half_F0, plan, plan_prev, Q):
    """Q[0] = q0, Q[1 + i] = Ls0[i] z' + half_F0[i] (plan + plan_prev)  ((14), d = 0).

    Args:
        Ls0: (p, r) free response of q at the instants.
        z: (n, r) state z0, z[:, d] = q^(d).
        half_F0: (p, c) half the forced response of q (the mean of two plans).
        plan, plan_prev: (c, n) the last two plans of moves.
        Q: (p + 1, n) output [rad].
    """
    p, r = Ls0.shape
    c, n = plan.shape
    for j in range(n):
        Q[0, j] = z[j, 0]
    for i in range(p):
        for j in range(n):
            acc = 0.0
            for k in range(r):
                acc += Ls0[i, k] * z[j, k]
            for m in range(c):
                acc += half_F0[i, m] * (plan[m, j] + plan_prev[m, j])
            Q[i + 1, j] = acc


@njit(**JIT)
def fill_residuals(R, b, F1s, L1s, z, J, v, ec, clik_scaled, Je_z, elbow_rate, elbow_row0,
                   vel_row0, sqrt_vel, nu, qd_free, damp_elbow, qd_max, null_elbow, s_plan,
                   qd_brake, free_task, work):
    """Write the tick's values of w1 (18)-(19), the elbow level w3 and w4's velocity targets.

    With qd_free[i] = L1s[i] z' (the free velocity at tau_i) and the moves u (c n) in x:

        w1 rows i m + a: R = F1s[i, c] J[i, a, :] over u_c, -(v[i, a] (+ K e_c,a)) on s_i;
                         b = -J[i, a] qd_free[i] (+ K e_c,a if the correction is unscaled),
                         K e_c,a = ec[i, a] (one correction per instant) or ec[0, a] (one
                         for all, (19))
        w3 rows (elbow_row0 >= 0): R = F1s[i, c] Je_z[i] over u_c,
                         b = -Je_z[i] qd_free[i] + elbow_rate[i] (with null_elbow, what the
                         capped move below meets, Je_z[i] qd_e[i])
        w4 rows vel_row0 + i n + j (r >= 2): b = sqrt_vel (qd_e[i, j] + qd_t[i, j]
                         - qd_free[i, j]); qd_t[i] = J[i]^+ (s_plan[i] v[i] + K e_c) is the
                         task's least-norm velocity at the last plan's s_i (free_task; else
                         0; the correction scaled with it if clik_scaled), so that w4 does
                         not pull s below what the plan holds; and
                         qd_e[i] the least-norm velocity of the elbow's request (elbow level,
                         damp_elbow False), else 0: Je_z[i] rate / |Je_z[i]|^2, or with
                         null_elbow N Je_z[i] rate / (Je_z N Je_z), N = I - J^+ J (the task
                         held; null_move_from_factor); scaled down to lie within qd_max (near an
                         elbow singularity, |Je_z| -> 0, the request is not one the joints can
                         meet)
                         and, with null_elbow, by brake_share against the task's own velocity
                         J^+ v s_plan and qd_brake; the elbow row then asks Je_z qd_e[i]

    Args:
        R, b: the stacked residual (rows x nv) and its target; other entries are left as set.
        F1s: (p, c) forced response of qd; L1s: (p, r) free response of qd.
        z: (n, r) state z0.
        J: (p, m, n) task Jacobians at q_hat(tau_i); v: (p, m) x'(sigma_i) [m/s];
            ec: (p, m) or (1, m) K e_c [m/s].
        Je_z: (p, n) elbow-z Jacobian rows; elbow_rate: (p,) desired elbow z speed [m/s].
        nu: number of move variables c n; qd_free: (p, n) work array.
        damp_elbow: w4 damps the elbow's move too (qd_e = 0); qd_max: (n,) velocity bounds.
        null_elbow: the elbow's move with the task held, capped (NULL_SPACE_ELBOW_MOVE).
        s_plan: (p,) the last plan's s_i; qd_brake: (n,) min(Qd, Qdd tau_p) [rad/s].
        free_task: w4 leaves the task's least-norm velocity qd_t free (FREE_TASK_VELOCITY).
        work: 3 n + p + m (m + 2) values.
    """
    p, c = F1s.shape
    m, n = J.shape[1], J.shape[2]
    r = z.shape[1]
    for i in range(p):
        for j in range(n):
            acc = 0.0
            for k in range(r):
                acc += L1s[i, k] * z[j, k]
            qd_free[i, j] = acc
    for i in range(p):
        ie = i if ec.shape[0] > 1 else 0
        for a in range(m):
            row = i * m + a
            for cc in range(c):
                f = F1s[i, cc]
                for j in range(n):
                    R[row, cc * n + j] = f * J[i, a, j]
            acc = 0.0
            for j in range(n):
                acc += J[i, a, j] * qd_free[i, j]
            if clik_scaled:
                R[row, nu + i] = -(v[i, a] + ec[ie, a])
                b[row] = -acc
            else:
                R[row, nu + i] = -v[i, a]
                b[row] = ec[ie, a] - acc
    nw, task_qd, rate = work[:n], work[n:2 * n], work[2 * n:2 * n + p]
    free_qd = work[2 * n + p:3 * n + p]
    G = work[3 * n + p:3 * n + p + m * m]
    y = work[3 * n + p + m * m:3 * n + p + m * (m + 1)]
    t = work[3 * n + p + m * (m + 1):3 * n + p + m * (m + 2)]
    for i in range(p):
        rate[i] = elbow_rate[i]
    for j in range(n):
        free_qd[j] = 0.0
    if r >= 2:
        elbow_move = elbow_row0 >= 0 and not damp_elbow
        for i in range(p):
            gain = 0.0
            # one factor of J J^T a instant, for the task's velocity and the elbow's move
            factored = (free_task or (elbow_move and null_elbow)) and gram_cholesky(J[i], G)
            if free_task:
                if factored:
                    ie = i if ec.shape[0] > 1 else 0
                    for a in range(m):
                        if clik_scaled:
                            t[a] = s_plan[i] * (v[i, a] + ec[ie, a])
                        else:
                            t[a] = s_plan[i] * v[i, a] + ec[ie, a]
                    pinv_apply(J[i], G, t, free_qd)
                else:
                    for j in range(n):
                        free_qd[j] = 0.0
            for j in range(n):
                nw[j] = Je_z[i, j]
            if elbow_move:
                capped = null_elbow and factored
                if capped:
                    null_move_from_factor(J[i], G, v[i], s_plan[i], nw, task_qd, y, t)
                nrm2 = 0.0
                for j in range(n):
                    nrm2 += Je_z[i, j] * nw[j]
                if nrm2 > 1e-12:
                    gain = elbow_rate[i] / nrm2
                    worst = 0.0
                    for j in range(n):
                        worst = max(worst, abs(gain * nw[j]) / qd_max[j])
                    if worst > 1.0:
                        gain /= worst
                    if capped:
                        gain *= brake_share(task_qd, nw, gain, qd_brake)
                        rate[i] = gain * nrm2       # the request the capped move meets
            for j in range(n):
                b[vel_row0 + i * n + j] = sqrt_vel * (gain * nw[j] + free_qd[j]
                                                      - qd_free[i, j])
    if elbow_row0 >= 0:
        for i in range(p):
            row = elbow_row0 + i
            for cc in range(c):
                f = F1s[i, cc]
                for j in range(n):
                    R[row, cc * n + j] = f * Je_z[i, j]
            acc = 0.0
            for j in range(n):
                acc += Je_z[i, j] * qd_free[i, j]
            b[row] = rate[i] - acc


@njit(**JIT)
def null_move_from_factor(Ji, G, vi, si, w, task_qd, y, t):
    """Set w to N w, N = I - Ji^+ Ji, and task_qd to Ji^+ vi si (the task's least-norm move).

    Ji^+ = Ji^T (Ji Ji^T)^-1 with G the Cholesky factor of Ji Ji^T (gram_cholesky); y, t: m work.
    """
    m, n = Ji.shape
    for a in range(m):
        acc = 0.0
        for j in range(n):
            acc += Ji[a, j] * w[j]
        y[a] = acc
        t[a] = vi[a] * si
    gram_solve(G, m, y)
    gram_solve(G, m, t)
    for j in range(n):
        acc = 0.0
        acc_t = 0.0
        for a in range(m):
            acc += Ji[a, j] * y[a]
            acc_t += Ji[a, j] * t[a]
        w[j] -= acc
        task_qd[j] = acc_t


@njit(**JIT)
def gram_cholesky(Ji, G):
    """Write L, Ji Ji^T = L L^T, into the lower triangle of G (m x m, row-major).

    Returns False when Ji has rank below m (a pivot <= 1e-12).
    """
    m, n = Ji.shape
    for a in range(m):
        for c in range(a + 1):
            acc = 0.0
            for j in range(n):
                acc += Ji[a, j] * Ji[c, j]
            G[a * m + c] = acc
    for a in range(m):
        for c in range(a + 1):
            acc = G[a * m + c]
            for k in range(c):
                acc -= G[a * m + k] * G[c * m + k]
            if a == c:
                if acc <= 1e-12:
                    return False
                G[a * m + a] = np.sqrt(acc)
            else:
                G[a * m + c] = acc / G[c * m + c]
    return True


@njit(**JIT)
def pinv_apply(Ji, G, t, out):
    """Set out to Ji^T (L L^T)^-1 t, G = L the factor of Ji Ji^T (gram_cholesky); t overwritten."""
    m, n = Ji.shape
    gram_solve(G, m, t)
    for j in range(n):
        acc = 0.0
        for a in range(m):
            acc += Ji[a, j] * t[a]
        out[j] = acc


@njit(**JIT)
def gram_solve(L, m, y):
    """Set y to (L L^T)^-1 y, L the lower triangle of the m x m row-major array L."""
    for a in range(m):
        acc = y[a]
        for k in range(a):
            acc -= L[a * m + k] * y[k]
        y[a] = acc / L[a * m + a]
    for a in range(m - 1, -1, -1):
        acc = y[a]
        for k in range(a + 1, m):
            acc -= L[k * m + a] * y[k]
        y[a] = acc / L[a * m + a]


@njit(**JIT)
def brake_share(task_qd, move, gain, qd_brake):
    """Return the largest a in [0, 1] that keeps the joints within qd_brake.

    |task_qd_j + a gain move_j| <= qd_brake_j on the side the move drives joint j to (the
    other side is left to the QP's bounds); qd_brake is the speed a joint can shed within the
    horizon [rad/s].
    """
    share = 1.0
    for j in range(task_qd.shape[0]):
        e = gain * move[j]
        if e > 0.0:
            share = min(share, (qd_brake[j] - task_qd[j]) / e)
        elif e < 0.0:
            share = min(share, (qd_brake[j] + task_qd[j]) / -e)
    return max(share, 0.0)


@njit(**JIT)
def elbow_rate(xd_des, s_plan, inv_length, out):
    """out[i] = |x'(sigma_{i+1})| / L s_i: the paper's |d eta / d sigma|, scaled by s_i [1/s]."""
    for i in range(out.shape[0]):
        speed = np.sqrt(xd_des[i + 1, 0] ** 2 + xd_des[i + 1, 1] ** 2 + xd_des[i + 1, 2] ** 2)
        out[i] = speed * inv_length * s_plan[i]


@njit(**JIT)
def affine_bounds(G_lo, c_lo, G_hi, c_hi, z_flat, lo, hi):
    """Bounds of (22) and (26) for the state z: lo = G_lo z + c_lo, hi = G_hi z + c_hi."""
    rows, cols = G_lo.shape
    for i in range(rows):
        a = c_lo[i]
        bb = c_hi[i]
        for k in range(cols):
            a += G_lo[i, k] * z_flat[k]
            bb += G_hi[i, k] * z_flat[k]
        lo[i] = a
        hi[i] = bb


@njit(**JIT)
def weighted_cost(R, b, w, n_varying, P_const, P, q):
    """(21): P = P_const + Rv' W Rv over the first n_varying rows, q = -R' W b.

    P_const holds the rows after n_varying (constant), summed once by the owner.
    """
    rows, nv = R.shape
    for a in range(nv):
        for c in range(a, nv):
            P[a, c] = P_const[a, c]
    for k in range(n_varying):      # row by row over the upper triangle: contiguous, sparse
        if w[k] == 0.0:
            continue
        for a in range(nv):
            wra = w[k] * R[k, a]
            if wra == 0.0:
                continue
            for c in range(a, nv):
                P[a, c] += wra * R[k, c]
    for a in range(nv):
        for c in range(a + 1, nv):
            P[c, a] = P[a, c]
    for a in range(nv):
        q[a] = 0.0
    for k in range(rows):
        wb = w[k] * b[k]
        if wb != 0.0:
            for a in range(nv):
                q[a] -= R[k, a] * wb


@njit(**JIT)
def advance(x, u_lo, u_hi, z, phi_t, gamma, C_safe, h_safe, z_next, u, scale=1.0):
    """Apply the first move: u = clip(scale x[:n]), z_next = z Phi' + u gamma'; return C z - h.

    scale = 1 / Delta turns the QP's move into the input (PredictiveQP's move_unit). The
    return value, max(C z_next - h), is the largest excess over the limits and viability
    lines (23)-(24) (rows of C_safe on the joint-major z_next, see PredictiveIK._safety_rows)
    [SI].
    """
    n, r = z.shape
    for j in range(n):
        v = x[j] * scale
        if v > u_hi[j]:
            v = u_hi[j]
        if v < u_lo[j]:
            v = u_lo[j]
        u[j] = v
        for d in range(r):
            acc = u[j] * gamma[d]
            for k in range(r):
                acc += z[j, k] * phi_t[k, d]
            z_next[j, d] = acc
    worst = -np.inf
    rows = C_safe.shape[0]
    for i in range(rows):
        acc = -h_safe[i]
        for k in range(n * r):
            acc += C_safe[i, k] * z_next[k // r, k % r]
        if acc > worst:
            worst = acc
    return worst


@njit(**JIT)
def _ramp_top(h, c, a0, g, inv_2j, lin):
    """Largest u with c u + max(w, 0)^2 inv_2j + max(w, 0) lin <= h, w = a0 + g u (c, g > 0).

    -inf if none; lin = 0 without the one-period term (r = 2), and 0 whenever inv_2j is.
    """
    u = h / c
    if inv_2j == 0.0 or a0 + g * u <= 0.0:
        return u                      # the ramp terms are inactive there
    # w > 0: inv_2j w^2 + (c / g + lin) w - (h + c a0 / g) = 0, the positive root
    rhs = h + c * a0 / g
    if rhs < 0.0:
        return -np.inf
    bb = c / g + lin
    w = 2.0 * rhs / (bb + np.sqrt(bb * bb + 4.0 * inv_2j * rhs))
    return (w - a0) / g


@njit(**JIT)
def ramp_bounds(lo, hi, rows, coef, inv_2j, a0, gain, u1_lo, u1_hi):
    """Fold the rows at tau_1 with the ramp into the bounds of u_1.

    Row rows[k] (joint j = k % n) reads c u_1 in [lo, hi] with c = coef[k] > 0; with the
    acceleration a = a0[j] + gain u_1 at tau_1 it becomes
    c u_1 + max(a, 0)^2 / (2 qddd_j) <= hi and c u_1 - min(a, 0)^2 / (2 qddd_j) >= lo
    (inv_2j[k] = 1 / (2 qddd_j), 0 for a row without the ramp), i.e. u_1 <= top and
    u_1 >= bot (_ramp_top, mirrored).
    """
    n = u1_lo.shape[0]
    for k in range(rows.shape[0]):
        j = k % n
        c = coef[k]
        h = hi[rows[k]]
        if h < np.inf:
            top = _ramp_top(h, c, a0[j], gain, inv_2j[k], 0.0)
            if top < u1_hi[j]:
                u1_hi[j] = top
        g = -lo[rows[k]]
        if g < np.inf:
            bot = -_ramp_top(g, c, -a0[j], gain, inv_2j[k], 0.0)
            if bot > u1_lo[j]:
                u1_lo[j] = bot


@njit(**JIT)
def jerk_ramp_bounds(lo, hi, rows, coef, inv_2j, slope, z, tau1, move_unit, u1_lo, u1_hi):
    """Fold the rows at tau_1 into the bounds of u_1 at r = 3 (jerk input), with their own rate.

    Row rows[k] (joint j = k % n) reads e = qd - slope_k q at tau_1 (slope 0: the velocity
    row of (22); the line's slope: (26)) = c u_1 + free in [lo, hi]. Its rate at tau_1,
    e' = qdd - slope_k qd = w0 + g x_1 with w0 = qdd0 - slope_k (qd0 + tau_1 qdd0) and
    g = (tau_1 - slope_k tau_1^2 / 2) / Delta (the move x_1 = Delta u_1, PredictiveQP's
    move_unit), can only be taken to 0 at the jerk left over,
    j' = qddd - |slope_k| qdd_max, one period T = tau_1 at a time, so the row becomes

        c u_1 + max(e', 0)^2 / (2 j') + max(e', 0) T / 2 <= hi   (and mirrored for lo)

    (inv_2j[k] = 1 / (2 j'), 0 on the position rows), i.e. x_1 within [bot, top]. The set
    e + e'^2 / (2 j') + |e'| T / 2 <= hi is invariant under jerks held for one period: with
    |e'| >= j' T the full jerk keeps it, with |e'| < j' T the jerk that takes e' to 0 in one
    period keeps e <= hi (measured without the T / 2 term: a box emptied from its own boundary
    when e' reached 0 within a period, test_core_jerk).
    """
    n = u1_lo.shape[0]
    half = 0.5 * tau1
    for k in range(rows.shape[0]):
        j = k % n
        c = coef[k]
        sl = slope[k]
        w0 = z[j, 2] - sl * (z[j, 1] + tau1 * z[j, 2])
        g = (tau1 - sl * 0.5 * tau1 * tau1) / move_unit
        lin = half if inv_2j[k] > 0.0 else 0.0
        h = hi[rows[k]]
        if h < np.inf:
            top = _ramp_top(h, c, w0, g, inv_2j[k], lin)
            if top < u1_hi[j]:
                u1_hi[j] = top
        lo_k = -lo[rows[k]]
        if lo_k < np.inf:
            bot = -_ramp_top(lo_k, c, -w0, g, inv_2j[k], lin)
            if bot > u1_lo[j]:
                u1_lo[j] = bot


@njit(**JIT)
def predicted_correction(ec_gain, gain, tau, xd0, s, J0, qd0, out):
    """Write the CLIK term of (19) at each instant from the error predicted there (r = 3).

        out[i] = K (e_c + tau_i de_c/dt),  de_c/dt = s x'(sigma0) - J(q0) qd0

    (the angular rows, a >= 3: the desired orientation is fixed, de/dt = -omega).

    Args:
        ec_gain: (m,) K e_c [m/s]; gain: K [1/s]; tau: (p,) instants [s].
        xd0: (3,) x'(sigma0) [m/s]; s: the scaling applied this tick.
        J0: (>= m, n) task Jacobian at q0; qd0: (n,) joint velocity [rad/s].
        out: (p, m) K e(tau_i) [m/s].
    """
    m = out.shape[1]
    n = qd0.shape[0]
    for a in range(m):
        rate = 0.0
        for j in range(n):
            rate -= J0[a, j] * qd0[j]
        if a < 3:
            rate += s * xd0[a]
        for i in range(tau.shape[0]):
            out[i, a] = ec_gain[a] + gain * tau[i] * rate


@njit(**JIT)
def pinv_reach(J, v, norm, qdd_max):
    """Return a = min_j qdd_max_j / |w_j|, w = J^T (J J^T)^-1 v / norm (J's first 3 rows).

    a is the TCP acceleration along the unit vector v / norm that the pseudo-inverse move
    gives within the joints' acceleration bounds [m/s^2]; inf when J J^T is singular (or
    w = 0).
    """
    n = J.shape[1]
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for j in range(n):
        x, y, z = J[0, j], J[1, j], J[2, j]
        a00 += x * x
        a01 += x * y
        a02 += x * z
        a11 += y * y
        a12 += y * z
        a22 += z * z
    # adjugate of the symmetric J J^T
    c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
    c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    trace = a00 + a11 + a22
    acc_max = np.inf
    if det > 1e-12 * trace * trace * trace:
        d0, d1, d2 = v[0] / (norm * det), v[1] / (norm * det), v[2] / (norm * det)
        y0 = c00 * d0 + c01 * d1 + c02 * d2      # (J J^T)^-1 v / norm
        y1 = c01 * d0 + c11 * d1 + c12 * d2
        y2 = c02 * d0 + c12 * d1 + c22 * d2
        for j in range(n):
            w = abs(J[0, j] * y0 + J[1, j] * y1 + J[2, j] * y2)
            if w * acc_max > qdd_max[j]:
                acc_max = qdd_max[j] / w
    return acc_max


@njit(**JIT)
def reach_caps(J, a_n, xd, tau, s_now, qdd_max, brake, caps):
    """Set caps[i], the fastest rate at tau_i from which every later bend can be taken.

    The bend of instant i's interval allows c_i = min(1, sqrt(a_i / |a_n,i|)): a_n,i is the
    path's largest normal acceleration per unit s^2 there (at the rate s the TCP's is
    s^2 a_n,i), a_i the TCP acceleration along it that the pseudo-inverse move at
    q_hat(tau_i) gives within the joints' bounds (pinv_reach). The bend at the applied s
    takes the share s^2 |a_n,i| / a_i of those bounds, and braking along the path the rest:
    s falls at most at b_i = a_t,i max(0, 1 - s^2 |a_n,i| / a_i) / |x'_i| [1/s], a_t,i the
    reach along x'(sigma_i). Then, backwards from the last instant,

        caps[i] = max(min(c_i, caps[i + 1] + b_i (tau_i+1 - tau_i)), s - b_i tau_i):

    every bend ahead braked back to tau_i, and never a fall of s faster than braking gives.

    Args:
        J: (p, >= 3, n) task Jacobians at q_hat(tau_i); a_n: (p, 3) [m/s^2 at s = 1].
        xd: (p, 3) x'(sigma_i) [m/s at s = 1]; tau: (p,) [s]; s_now: the applied s.
        qdd_max: (n,) acceleration bounds [rad/s^2]; brake: (p,) scratch b_i [1/s];
        caps: (p,) out [-].
    """
    p = a_n.shape[0]
    for i in range(p):
        caps[i] = 1.0
        brake[i] = np.inf
        speed = np.sqrt(xd[i, 0] ** 2 + xd[i, 1] ** 2 + xd[i, 2] ** 2)
        if speed > 1e-9:
            brake[i] = pinv_reach(J[i], xd[i], speed, qdd_max) / speed
        norm = np.sqrt(a_n[i, 0] ** 2 + a_n[i, 1] ** 2 + a_n[i, 2] ** 2)
        if norm > 1e-9:
            reach = pinv_reach(J[i], a_n[i], norm, qdd_max)
            if reach < norm:
                caps[i] = np.sqrt(reach / norm)
            if brake[i] < np.inf:       # at rest (x' = 0) the fall of s is not bounded
                brake[i] *= max(0.0, 1.0 - s_now * s_now * norm / reach)
    for i in range(p - 2, -1, -1):
        caps[i] = min(caps[i], caps[i + 1] + brake[i] * (tau[i + 1] - tau[i]))
    for i in range(p):
        caps[i] = min(1.0, max(caps[i], s_now - brake[i] * tau[i]))


@njit(**JIT)
def braking_correction(e, J, qdd_max, gain):
    """Write K_eff e over e in place, the CLIK term of (19) that the joints can brake from.

    a = min_j qdd_max_j / |w_j|, w = J^T (J J^T)^-1 e/|e|: the TCP acceleration along e that
    the pseudo-inverse move gives within the joints' acceleration bounds [m/s^2]. With
    e_0 = a / K^2 the correction speed is the braking curve, C1 at e_0:

        |v_c| = K |e|                     for |e| <= e_0
        |v_c| = sqrt(2 a (|e| - e_0 / 2))  beyond,

    so that the correction never asks a speed from which the TCP cannot stop on the path.

    Args:
        e: (3,) error e_c [m] (or rad), overwritten with v_c [m/s]; J: (3, n) its Jacobian rows.
        qdd_max: (n,) acceleration bounds [rad/s^2]; gain: K [1/s].
    Returns:
        K_eff = |v_c| / |e| [1/s] (K when |e| = 0 or J J^T is singular).
    """
    norm = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    k_eff = gain
    acc_max = pinv_reach(J, e, norm, qdd_max) if norm > 0.0 else np.inf
    if acc_max < np.inf:
        e0 = acc_max / (gain * gain)
        if norm > e0:
            k_eff = np.sqrt(2.0 * acc_max * (norm - 0.5 * e0)) / norm
    for a in range(3):
        e[a] *= k_eff
    return k_eff


@njit(**JIT)
def torque_bounds(M, h, tau_max, qdd_max, margin, lo, hi):
    """Bounds of the torque rows -tau_max <= M_i u_i + h_i <= tau_max (formulation.set_torque).

    A row that no move within the input bounds |u| <= qdd_max can take over its limit,
    sum_k |M_i[j, k]| qdd_max[k] + |h_i[j]| <= tau_max[j] - margin, gets infinite bounds, so
    that the back ends leave it out (an exact presolve, as for the static rows).

    Args:
        M: (p, n, n) inertia at the start of each move [kg m^2]; h: (p, n) bias [N m].
        tau_max, qdd_max: (n,) torque [N m] and acceleration [rad/s^2] limits.
        margin: kept inside tau_max [N m].
        lo, hi: (p, n) outputs, the bounds of M_i u_i [N m].
    """
    p, n = h.shape
    for i in range(p):
        for j in range(n):
            reach = abs(h[i, j])
            for k in range(n):
                reach += abs(M[i, j, k]) * qdd_max[k]
            if reach <= tau_max[j] - margin:
                lo[i, j] = -np.inf
                hi[i, j] = np.inf
            else:
                hi[i, j] = tau_max[j] - margin - h[i, j]
                lo[i, j] = -tau_max[j] + margin - h[i, j]


@njit(**JIT)
def torque_feasible_brake(u, M, h, tau_max, q, qd, q_lo, q_hi, period):
    """Scale the stopping move u (limits.braking_input) into the torque limits, in place.

    The brake keeps its direction and is cut to the largest fraction a in [0, 1] with
    -tau_max <= a M u + h <= tau_max (rows whose bias alone is over the limit, |h_j| >=
    tau_max_j, are left out: no fraction of the move helps them). A joint that could then not
    stop before its position limit keeps the deceleration that does stop it,

        |u_j| >= qd_j^2 / (2 (d_j - T |qd_j|)),  d_j = its distance to the limit ahead,

    up to its own |u_j| (the limits come before the torque).

    Args:
        u: (n,) stopping move [rad/s^2], overwritten.
        M: (n, n) inertia and h: (n,) bias [N m] at the state (q, qd) where u starts.
        tau_max: (n,) torque limits [N m] (inf: none).
        q, qd: (n,) the state [rad, rad/s]; q_lo, q_hi: (n,) position limits [rad].
        period: T [s].
    Returns:
        the fraction a (1: the move was within the torque limits).
    """
    n = u.shape[0]
    frac = 1.0
    for j in range(n):
        if not abs(h[j]) < tau_max[j]:
            continue
        a = 0.0
        for k in range(n):
            a += M[j, k] * u[k]
        if a > 0.0 and a + h[j] > tau_max[j]:
            frac = min(frac, (tau_max[j] - h[j]) / a)
        elif a < 0.0 and a + h[j] < -tau_max[j]:
            frac = min(frac, (-tau_max[j] - h[j]) / a)
    if frac >= 1.0:
        return 1.0
    frac = max(frac, 0.0)
    for j in range(n):
        full = abs(u[j])
        ahead = q_hi[j] - q[j] if qd[j] > 0.0 else q[j] - q_lo[j]
        room = ahead - period * abs(qd[j])
        need = full if room <= 0.0 else qd[j] * qd[j] / (2.0 * room)
        u[j] *= max(frac, min(need, full) / full) if full > 0.0 else 0.0
    return frac
