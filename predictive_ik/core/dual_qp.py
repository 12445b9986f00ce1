"""A small dense QP by the dual active-set method of Goldfarb and Idnani, without allocation.

    minimise 1/2 z' H z + f' z   subject to   lo <= A z <= hi      (H definite)

Goldfarb and Idnani, "A numerically stable dual method for solving strictly convex quadratic
programs", Math. Programming 27 (1983). The method starts at the unconstrained minimum
z = -H^-1 f and adds the most violated row, one at a time, keeping the active rows' multipliers
u >= 0; a row whose multiplier would turn negative is dropped on the way. The state is
J = L^-T Q (H = L L') and an upper triangular R with J' N_act = [R; 0] (N_act: the active
rows' normals, each row taken with the sign of its side), updated by Givens rotations.

It is the last resort of the hierarchy's later levels (core/hierarchy.py): measured on the
rounded square at 1.2 s (hierarchical, p = 3), DAQP declared 48 levels infeasible whose z = 0
was strictly feasible (by 1e-5, no row tight), cold, with its proximal iterations and with
the bounds widened; this method solved 7 of the 8 examined, within 1e-14 of their bounds.
As the first choice it was slower than DAQP warm-started: cold, 28 / 54 iterations (median,
X1 p = 3 / 5) of O(m d + d^2) each.
"""
import math

from numba import njit

#: Exit codes of :func:`solve_dual`.
OPTIMAL, INFEASIBLE, ITERATION_LIMIT, NOT_DEFINITE = 0, 1, 2, 3
#: A step direction shorter than this (relative to the row's norm) is zero [-].
DIRECTION_TOL = 1e-12


@njit(cache=True, nogil=True)
def _rotate(J, R, i, j, a, b, d, col0, ncol):
    """Givens rotation that maps (a, b) to (h, 0), on columns i, j of J and rows i, j of R.

    R's columns col0 .. col0 + ncol - 1 are rotated; returns h.
    """
    h = math.hypot(a, b)
    if h == 0.0:
        return 0.0
    c, s = a / h, b / h
    for k in range(d):
        t1, t2 = J[k, i], J[k, j]
        J[k, i] = c * t1 + s * t2
        J[k, j] = -s * t1 + c * t2
    for k in range(col0, col0 + ncol):
        t1, t2 = R[i, k], R[j, k]
        R[i, k] = c * t1 + s * t2
        R[j, k] = -s * t1 + c * t2
    return h


@njit(cache=True, nogil=True)
def solve_dual(H, f, A, lo, hi, d, m, tol, max_iter, z, J, R, dv, zd, r, u, act, side):
    """Solve the QP of the module doc; z (>= d) gets the solution. Returns (status, iters, q).

    H is d x d (flat, row-major), A m x d (flat). tol: a row counts as met when it is violated
    by at most tol. Work: J, R (>= d x d), dv, zd, r, u (>= d), act, side (>= d, integer).
    u[:q] are the multipliers of the q active rows act[:q] on their side (+1: A z >= lo, -1:
    A z <= hi) when the status is OPTIMAL.
    """
    # Cholesky H = L L' in J's place, then J = L^-T (upper triangular)
    for i in range(d):
        for j in range(d):
            J[i, j] = 0.0
    for j in range(d):
        acc = H[j * d + j]
        for k in range(j):
            acc -= J[j, k] * J[j, k]
        if acc <= 0.0:
            return NOT_DEFINITE, 0, 0
        ljj = math.sqrt(acc)
        J[j, j] = ljj
        for i in range(j + 1, d):
            acc = H[i * d + j]
            for k in range(j):
                acc -= J[i, k] * J[j, k]
            J[i, j] = acc / ljj
    # invert L in place (lower triangular), then transpose into the upper triangle: J = L^-T
    for j in range(d):
        J[j, j] = 1.0 / J[j, j]
        for i in range(j + 1, d):
            acc = 0.0
            for k in range(j, i):
                acc -= J[i, k] * J[k, j]
            J[i, j] = acc / J[i, i]
    for i in range(d):
        for j in range(i + 1, d):
            J[i, j] = J[j, i]
            J[j, i] = 0.0
    # z = -J J' f
    for k in range(d):
        acc = 0.0
        for i in range(d):
            acc += J[i, k] * f[i]
        dv[k] = acc
    for i in range(d):
        acc = 0.0
        for k in range(d):
            acc += J[i, k] * dv[k]
        z[i] = -acc
    q = 0
    it = 0
    while True:
        # the most violated row (scaled by its norm) that is not active
        worst, p, sp = tol, -1, 1
        for i in range(m):
            ax = 0.0
            nrm = 0.0
            for k in range(d):
                ax += A[i * d + k] * z[k]
                nrm += A[i * d + k] * A[i * d + k]
            scale = math.sqrt(nrm) if nrm > 1.0 else 1.0
            v_lo, v_hi = (lo[i] - ax) / scale, (ax - hi[i]) / scale
            if max(v_lo, v_hi) <= worst:
                continue
            active = False
            for a in range(q):
                if act[a] == i:
                    active = True
            if not active:
                if v_lo > v_hi:
                    worst, p, sp = v_lo, i, 1
                else:
                    worst, p, sp = v_hi, i, -1
        if p < 0:
            return OPTIMAL, it, q
        u_plus = 0.0
        while True:
            it += 1
            if it > max_iter:
                return ITERATION_LIMIT, it, q
            # dv = J' n_p, zd = J[:, q:] dv[q:] (primal direction), r = R^-1 dv[:q] (dual)
            nn = 0.0
            for k in range(d):
                acc = 0.0
                for i in range(d):
                    acc += J[i, k] * A[p * d + i]
                dv[k] = sp * acc
                nn += A[p * d + k] * A[p * d + k]
            for i in range(d):
                acc = 0.0
                for k in range(q, d):
                    acc += J[i, k] * dv[k]
                zd[i] = acc
            for a in range(q - 1, -1, -1):
                acc = dv[a]
                for b in range(a + 1, q):
                    acc -= R[a, b] * r[b]
                r[a] = acc / R[a, a]
            # partial (dual) step: the first active multiplier to reach 0
            t1, drop = math.inf, -1
            for a in range(q):
                if r[a] > 0.0 and u[a] / r[a] < t1:
                    t1, drop = u[a] / r[a], a
            # full (primal) step: to the violated row's bound
            zdn = 0.0
            for i in range(d):
                zdn += zd[i] * A[p * d + i]
            zdn *= sp
            t2 = math.inf
            if zdn > DIRECTION_TOL * DIRECTION_TOL * nn:
                ax = 0.0
                for i in range(d):
                    ax += A[p * d + i] * z[i]
                viol = lo[p] - ax if sp > 0 else ax - hi[p]
                t2 = viol / zdn
            t = min(t1, t2)
            if t == math.inf:
                return INFEASIBLE, it, q
            if t2 < math.inf:
                for i in range(d):
                    z[i] += t * zd[i]
            for a in range(q):
                u[a] -= t * r[a]
            u_plus += t
            if t2 <= t1:                 # add p: rotate dv[q+1:] to zero, R's column q = dv
                for k in range(d - 1, q, -1):
                    h = _rotate(J, R, k - 1, k, dv[k - 1], dv[k], d, 0, 0)
                    dv[k - 1], dv[k] = h, 0.0
                for a in range(q + 1):
                    R[a, q] = dv[a]
                for a in range(q + 1, d):
                    R[a, q] = 0.0
                act[q], side[q], u[q] = p, sp, u_plus
                q += 1
                break
            # drop the active row `drop`, then restore R's triangle and go on with p
            for b in range(drop, q - 1):
                act[b], side[b], u[b] = act[b + 1], side[b + 1], u[b + 1]
                for a in range(d):
                    R[a, b] = R[a, b + 1]
            q -= 1
            for a in range(d):
                R[a, q] = 0.0
            for b in range(drop, q):
                h = _rotate(J, R, b, b + 1, R[b, b], R[b + 1, b], d, b + 1, q - b - 1)
                R[b, b], R[b + 1, b] = h, 0.0
