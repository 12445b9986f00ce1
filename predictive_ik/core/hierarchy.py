"""The lexicographic form (20) solved level by level in the null space of the levels above.

Level 1 (the task w1) is solved on x = [u; s] with the ordinary back end. Every later level k
is solved in x = x_{k-1} + N_k z, where the columns of N_k span the null space of the residual
rows of all the levels above: all minimisers of a least-squares level share its residual
R_j x (the level is strictly convex in R_j x), so x_{k-1} + N_k z with any z keeps every
earlier residual at its optimum. Level k is then

    min_z  ||R_k (x_{k-1} + N_k z) - b_k||^2 + eps ||z||^2
    s.t.   l - k slack <= C (x_{k-1} + N_k z) <= u + k slack

with C the box and the rows of (22)/(26). z = 0 is feasible (x_{k-1} met level k-1's bounds,
relaxed by one slack less), so a later level is feasible by construction: no equality lock is
handed to the solver. Rows of C N_k that vanish (a variable fixed by the levels above) and
rows that no x in the outer box can violate are left out. A rank-deficient level is made
definite by a small term: on the scaling level eps |z|^2 (proximal about the task level's
solution), on the secondary level eps times the last level w4, which is definite and pulls
the way the last level will anyway (damping); the predictive method gives the secondary level
w4's share in (21) instead, eps = smoothing / lambda_3 (``secondary_share``, core/controller.py
WEIGHTED_SECONDARY_LEVEL). Measured (LEVEL_PROXIMAL): eps |z|^2 on the
secondary level too held the stop after X1 at 2 s for 4 s; w4 on the scaling level too made the
reference harsher (MuJoCo TCP 2.9e-3 m off X1 at 2 s); eps |x - x_last|^2 about the last
tick's solution kept a self-motion oscillating at rest.

Each later level is first solved on the rows active at its optimum one tick earlier
(solve_on_active_set, kept only when its KKT conditions hold), else by DAQP warm-started from
those multipliers; a level DAQP declares infeasible is retried (RETRY: cold, proximal, the
dual method of core/dual_qp.py, then wider bounds). Every level's H is scaled to a unit
largest diagonal, the scaling level is skipped when every s_i is at its cap, the basis is
kept as rows and reflected in place, and the levels run in one compiled call until one needs
DAQP (docs/hierarchy.md gives the tick cost of each).

This is the null-space method of prioritised least squares (Siciliano and Slotine 1991;
Kanoun, Lamiraux and Wieber 2011, [7] of the paper), with the inequalities kept as
constraints of every level. The earlier form with lock rows A_j x = A_j x_j* failed on
17-78 % of the ticks: DAQP declared the locked problems infeasible although x_j* violated the
locks by only 1e-11 to 1e-10 (docs/hierarchy.md).
"""
import math
import time

from numba import njit
import numpy as np
import scipy.sparse as sp

from predictive_ik.core.dual_qp import OPTIMAL, solve_dual
from predictive_ik.core.qp import QPResult

#: Terms that make a rank-deficient later level definite: (ident, w4) adds
#: ident |z|^2 + w4 (the last level's cost) to it [-] (module doc). Measured, X1 at 2 s on the
#: identified robot: w4 on both levels left the MuJoCo TCP 2.9e-3 m off the path (a harsher
#: reference); |z|^2 on both held the stop after the path for 4 s. |z|^2 = 1e-5 on the scaling
#: level pulls s down a little (X1 8 s: 0.969 for 0.36 s; local X1 4 s s_mean 0.946); 1e-7
#: there removed that (0.9997, 0.999) but the MuJoCo TCP was 2.6e-3 m off X1 at 2 s (4.9e-4
#: with 1e-5). As an identity term alone 1e-9 left 10-40 % of the levels to DAQP's
#: "infeasible", 1e-7 a few (now retried, RETRY).
LEVEL_PROXIMAL = {'scaling': (1e-5, 0.0), 'secondary': (0.0, 1e-5)}
#: The same with jerk as the input (r = 3): the scaling level also trades s against w4, as
#: the weighted form does. Measured (docs/hierarchy.md): with LEVEL_PROXIMAL at r = 3 X1 at
#: 2 s left the path by 2.6e-4 m (r = 2: 4.0e-5 m), the accelerations from bound to bound,
#: since the jerk was minimised only in the last level; with w4 3e-4 on the scaling level
#: 4.9e-7 m at 2 s and 8.0e-7 m at 1 s, figure-eight 1 s 2.7e-6 m (1e-4: 1.4e-3 m at 1 s).
LEVEL_PROXIMAL_JERK = {'scaling': (1e-5, 3e-4), 'secondary': (0.0, 1e-5)}
#: Relaxation of the bounds per level [SI of the rows]: level k may exceed a bound by k slack,
#: so that the solution of level k - 1 lies strictly inside level k's bounds (at most 3e-7 in
#: all, within the QP's BOUND_MARGIN of 1e-6 inside the limits). Measured on X1 1 s (p = 3,
#: 2950 ticks): 1e-8, 100 times DAQP's primal tolerance, left degenerate levels that DAQP
#: declared infeasible on 70 (warm) / 123 (cold) levels, 0 / 3 of them failing every retry;
#: 1e-7: 21 / 12 retried, none failing.
LEVEL_SLACK = 1e-7
#: A row of C N whose norm is below this is constant on the level's null space [SI].
ZERO_ROW = 1e-9
#: Relative size below which a Householder column counts as dependent (rank) [-].
RANK_TOL = 1e-10
#: DAQP settings of the later levels (warm-started from the level's last multipliers, or cold
#: when NullSpaceHierarchy.warm_start is False).
DAQP_LEVEL = {'iter_limit': 2000, 'primal_tol': 1e-9}
#: The same primal tolerance, for the KKT check of solve_on_active_set (compiled code).
DAQP_LEVEL_TOL = DAQP_LEVEL['primal_tol']
#: Retries of a later level DAQP declared infeasible (or cycling) although z = 0 is feasible:
#: a degenerate set of active rows (measured: 20 rows tight within 1e-7 in 25 dimensions, the
#: smoothing level at p = 5), reached from the warm start on 47 of 12000 levels of X1 1 s
#: (p = 3). After the warm-started solve: cold, then DAQP's proximal iterations, then the
#: bounds relaxed by each of DEGENERATE_SLACK in turn (the QP's bounds lie BOUND_MARGIN = 1e-6
#: inside the limits; the applied move is clipped to its box, controller.step).
RETRY = ({}, {}, {'eps_prox': 1e-6}, {}, {})
#: solve_dual's iteration cap: this many times the level's dimension plus its rows [-].
DUAL_ITER_FACTOR = 5
#: Measured (Table I X1 / X2, hierarchical, seeds 0-3, p = 3 and 5): with 1e-6 alone 36
#: failed levels in 72 runs (e.g. X1 0.5 s p = 5 seed 2: 9); with 1e-5 after it, 0 on the
#: reruns of the runs that had failed.
DEGENERATE_SLACK = (1e-6, 1e-5)
#: The scaling level is not solved when every s_i of the task level's solution is within this
#: of its upper bound [-]: its solution is then z = 0 (module doc). DAQP's primal tolerance.
S_CAPPED = 1e-9
#: LLVM fast-math flags of the dense products: reassociated sums (SIMD) and fused multiply-adds;
#: no assumption about inf or nan (the bounds may be infinite).
FAST = {'reassoc', 'contract'}


@njit(cache=True, nogil=True, fastmath=FAST)
def _dot(a, b, n):
    """Return a[:n]' b[:n] (SIMD: the sum may be reassociated)."""
    acc = 0.0
    for k in range(n):
        acc += a[k] * b[k]
    return acc


@njit(cache=True, nogil=True, fastmath=FAST)
def task_cost(R, b, r0, r1, s0, reg, P, q, Rt):
    """Write the task level's cost for the first back end: P = R1' R1, q = -R1' b1 - reg [0; 1].

    R1 = R[r0:r1] (qp.set_cost of the task level alone: its rows weigh 1, the others 0),
    with -reg on q[s0:] (the s entries): the back end's diagonal reg then picks the task
    minimiser nearest [u; s] = [0; 1]. Sums of contiguous columns of Rt = R1' (>= nv x rows,
    work).
    """
    nv = P.shape[0]
    nr = r1 - r0
    for a in range(nr):
        row = R[r0 + a]
        for i in range(nv):
            Rt[i, a] = row[i]
    for i in range(nv):
        ri = Rt[i]
        acc = 0.0
        for a in range(nr):
            acc -= ri[a] * b[r0 + a]
        q[i] = acc - reg if i >= s0 else acc
        pi = P[i]
        for j in range(i, nv):
            rj = Rt[j]
            acc = 0.0
            for a in range(nr):
                acc += ri[a] * rj[a]
            pi[j] = acc
    for i in range(nv):                 # the lower triangle
        for j in range(i):
            P[i, j] = P[j, i]


@njit(cache=True, nogil=True, fastmath=FAST)
def project_rows(R, r0, r1, NT, off, d, x, b, RN, res):
    """RN[a, :d] = R[r0 + a] N and res[a] = R[r0 + a] x - b[r0 + a] for the rows [r0, r1).

    N' = NT[off:off + d]: the basis vectors are rows of NT (contiguous over x).
    """
    nv = x.shape[0]
    for a in range(r1 - r0):
        row = R[r0 + a]
        res[a] = _dot(row, x, nv) - b[r0 + a]
        out = RN[a]
        for c in range(d):
            out[c] = _dot(row, NT[off + c], nv)


@njit(cache=True, nogil=True, fastmath=FAST)
def null_space_update(Wt, r, NT, off, d, tol, v, w):
    """Reflect the basis rows NT[off:off + d] so that the trailing ones span R's null space.

    Wt = R N (r x d, overwritten; project_rows) are the rows R in the basis, whose rows
    NT[off:off + d] are orthonormal (x-space). Householder QR of W = (R N)', each reflector
    I - 2 v v' / v'v also applied to the basis: N <- N H. Returns the rank k of R N; the rows
    NT[off + k:off + d] then span {x in span N : R x = 0}. A column whose remaining norm is
    below tol max|R N| is dependent and skipped. v (>= d), w (>= nv) are work.
    """
    nv = NT.shape[1]
    scale = 0.0
    for j in range(r):
        for i in range(d):
            scale = max(scale, abs(Wt[j, i]))
    rank = 0
    for j in range(r):
        if rank >= d:
            break
        norm2 = 0.0
        for i in range(rank, d):
            norm2 += Wt[j, i] ** 2
        norm = math.sqrt(norm2)
        if norm <= tol * scale or norm == 0.0:
            continue
        alpha = -norm if Wt[j, rank] > 0.0 else norm
        m = d - rank
        for i in range(m):
            v[i] = Wt[j, rank + i]
        v[0] -= alpha
        vv = 0.0
        for i in range(m):
            vv += v[i] * v[i]
        for jj in range(j + 1, r):
            row = Wt[jj]
            dot = 0.0
            for i in range(m):
                dot += v[i] * row[rank + i]
            g = 2.0 * dot / vv
            for i in range(m):
                row[rank + i] -= g * v[i]
        for k in range(nv):
            w[k] = 0.0
        for i in range(m):
            vi = v[i]
            row = NT[off + rank + i]
            for k in range(nv):
                w[k] += vi * row[k]
        for i in range(m):
            g = 2.0 * v[i] / vv
            row = NT[off + rank + i]
            for k in range(nv):
                row[k] -= g * w[k]
        rank += 1
    return rank


@njit(cache=True, nogil=True, fastmath=FAST)
def null_space_of_rows(R, r0, r1, NT, tol, W, Vt, T, Yt, w):
    """Write the rows NT[k:] as an orthonormal basis of {x : R[r0:r1] x = 0}; returns k.

    null_space_update from N = I (k = rank of the rows), in the compact WY form of its
    reflectors (Schreiber and Van Loan 1989): Householder QR of W = R[r0:r1]' (kept as rows,
    W) with the reflector vectors as the rows of Vt (zero before their position), then
    Q = H_1 .. H_k = I - V T V' with T upper triangular, T_ii = 2 / v_i'v_i,
    T[:i, i] = -T_ii T[:i, :i] V[:, :i]' v_i, and row c >= k of NT = column c of Q =
    e_c - sum_j Vt[j, c] (V T)[:, j] (Yt = (V T)'). The same basis as applying the
    reflectors one by one, in long contiguous sums. W, Vt, Yt (>= rows x nv), T (>= rows x
    rows), w (>= rows) are work.
    """
    r = r1 - r0
    nv = NT.shape[1]
    scale = 0.0
    for a in range(r):
        src, dst = R[r0 + a], W[a]
        for i in range(nv):
            dst[i] = src[i]
            scale = max(scale, abs(src[i]))
    rank = 0
    for j in range(r):
        if rank >= nv:
            break
        row = W[j]
        norm2 = 0.0
        for i in range(rank, nv):
            norm2 += row[i] ** 2
        norm = math.sqrt(norm2)
        if norm <= tol * scale or norm == 0.0:
            continue
        alpha = -norm if row[rank] > 0.0 else norm
        v = Vt[rank]
        for i in range(rank):
            v[i] = 0.0
        for i in range(rank, nv):
            v[i] = row[i]
        v[rank] -= alpha
        vv = 0.0
        for i in range(rank, nv):
            vv += v[i] * v[i]
        beta = 2.0 / vv
        for jj in range(j + 1, r):
            other = W[jj]
            dot = 0.0
            for i in range(rank, nv):
                dot += v[i] * other[i]
            g = beta * dot
            for i in range(rank, nv):
                other[i] -= g * v[i]
        T[rank, rank] = beta
        rank += 1
    for i in range(rank):               # T[:i, i] = -beta_i T[:i, :i] (V[:, :i]' v_i)
        vi = Vt[i]
        for k in range(i):
            w[k] = _dot(Vt[k], vi, nv)
        for k in range(i):
            acc = 0.0
            for q in range(k, i):
                acc += T[k, q] * w[q]
            T[k, i] = -T[i, i] * acc
    for j in range(rank):               # Yt = T' Vt
        y = Yt[j]
        for i in range(nv):
            y[i] = 0.0
        for k in range(j + 1):
            t = T[k, j]
            vk = Vt[k]
            for i in range(nv):
                y[i] += t * vk[i]
    for c in range(rank, nv):           # NT[c] = e_c - sum_j Vt[j, c] Yt[j]
        out = NT[c]
        for i in range(nv):
            out[i] = 0.0
        out[c] = 1.0
        for j in range(rank):
            t = Vt[j, c]
            y = Yt[j]
            for i in range(nv):
                out[i] -= t * y[i]
    return rank


@njit(cache=True, nogil=True, fastmath=FAST)
def level_cost(R, b, r0, r1, NT, N, off, d, x, eps, ident, w4, v_ptr, v_col, v_val, diag4,
               delta4, H, f, RN, res, Yt, y, g4):
    """H (d x d, flat) and f of level [r0, r1) of R over x + N z (N' = NT[off:off + d]).

    H = Y' Y + ident I, f = Y' y with the rows Y = [R[r0:r1] N; sqrt(eps) R4 N] and their
    residuals y = [R[r0:r1] x - b; sqrt(eps) (R4 x - b4)]: the level plus eps times the last
    level plus ident |z|^2 (a proximal term about the level above's solution), all divided by
    the largest diagonal entry of H. R4 = [V; diag(diag4)] are the last level's rows from row
    w4 of R (V in CSR: v_ptr, v_col, v_val; constant); N = NT[off:off + d]' (x-major, >= nv
    x d, transpose_basis) gives V N as sums of contiguous rows. With delta4 >= 0 every diag4^2 is
    delta4: the diagonal rows give eps delta4 I (N is orthonormal) and eps N' g4,
    g4 = diag4 (diag4 x - b4). RN = R[r0:r1] N is kept (the next level's null space); Yt
    (Y', >= d x rows), y, g4 (>= nv) are work.
    """
    nv = x.shape[0]
    nr = r1 - r0
    project_rows(R, r0, r1, NT, off, d, x, b, RN, res)
    for a in range(nr):
        y[a] = res[a]
        for c in range(d):
            Yt[c, a] = RN[a, c]
    ny = nr
    diag = ident
    uniform = eps > 0.0 and delta4 >= 0.0
    if eps > 0.0:
        se = math.sqrt(eps)
        n_v = v_ptr.shape[0] - 1
        for a in range(n_v):
            acc = -b[w4 + a]
            for e in range(v_ptr[a], v_ptr[a + 1]):
                acc += v_val[e] * x[v_col[e]]
            y[ny + a] = se * acc
        vn = g4                          # a row of V N, then its column in Yt
        for a in range(n_v):
            for c in range(d):
                vn[c] = 0.0
            for e in range(v_ptr[a], v_ptr[a + 1]):
                val = se * v_val[e]
                nk = N[v_col[e]]
                for c in range(d):
                    vn[c] += val * nk[c]
            for c in range(d):
                Yt[c, ny + a] = vn[c]
        ny += n_v
        d_row0 = w4 + n_v
        n_d = diag4.shape[0]
        if uniform:
            diag += eps * delta4
            for k in range(n_d):
                g4[k] = eps * diag4[k] * (diag4[k] * x[k] - b[d_row0 + k])
            for k in range(n_d, nv):
                g4[k] = 0.0
        else:
            for k in range(n_d):
                y[ny + k] = se * (diag4[k] * x[k] - b[d_row0 + k])
                sd = se * diag4[k]
                for c in range(d):
                    Yt[c, ny + k] = sd * NT[off + c, k]
            ny += n_d
    for i in range(d):
        yi = Yt[i]
        acc = _dot(yi, y, ny)
        if uniform:
            acc += _dot(NT[off + i], g4, nv)
        f[i] = acc
        base = i * d
        for j in range(i, d):
            H[base + j] = _dot(yi, Yt[j], ny)
        H[base + i] += diag
    # scaled to a unit largest diagonal (same minimiser): DAQP's tolerances are absolute, and
    # the secondary level's H spans 1e-9 .. 2e-4 (X1 p = 5: warm-started solutions off their
    # bounds by up to 1.9e-4 unscaled)
    top = 0.0
    for i in range(d):
        top = max(top, H[i * d + i])
    inv = 1.0 / top if top > 0.0 else 1.0
    for i in range(d):
        base = i * d
        H[base + i] *= inv
        for j in range(i + 1, d):
            hij = H[base + j] * inv
            H[base + j] = hij
            H[j * d + i] = hij
        f[i] *= inv


@njit(cache=True, nogil=True)
def transpose_basis(NT, off, d, N):
    """N[:, :d] = NT[off:off + d]': the basis x-major (the rows of C N sum rows of N)."""
    for c in range(d):
        row = NT[off + c]
        for k in range(NT.shape[1]):
            N[k, c] = row[k]


@njit(cache=True, nogil=True, fastmath=FAST)
def level_rows(N, d, x, c_ptr, c_col, c_val, lo_c, hi_c, slack, screen, A, hi, lo, kept,
               lam_rows, lam0):
    """Write the level's constraint rows in z; returns their number m.

    The rows i of C (CSR: c_ptr, c_col, c_val) with screen[i] whose C_i N is not zero go to
    A (m x d, flat), with the bounds lo_c - C_i x - slack and hi_c - C_i x + slack; kept[m]
    = i, and lam0[m] = lam_rows[i] (the level's multipliers of the last tick, by row of C).
    N = the basis x-major (transpose_basis).
    """
    m = 0
    for i in range(screen.shape[0]):
        if not screen[i]:
            continue
        base = m * d
        for c in range(d):
            A[base + c] = 0.0
        cx = 0.0
        for e in range(c_ptr[i], c_ptr[i + 1]):
            col = c_col[e]
            val = c_val[e]
            cx += val * x[col]
            nk = N[col]
            for c in range(d):
                A[base + c] += val * nk[c]
        norm2 = 0.0
        for c in range(d):
            norm2 += A[base + c] * A[base + c]
        if norm2 <= ZERO_ROW * ZERO_ROW:
            continue
        hi[m] = min(hi_c[i] - cx + slack, 1e30)
        lo[m] = max(lo_c[i] - cx - slack, -1e30)
        kept[m] = i
        lam0[m] = lam_rows[i]
        m += 1
    return m


@njit(cache=True, nogil=True, fastmath=FAST)
def add_step(x, NT, off, d, z):
    """Add the level's step to x: x += N z, N' = NT[off:off + d]."""
    nv = x.shape[0]
    for c in range(d):
        zc = z[c]
        row = NT[off + c]
        for k in range(nv):
            x[k] += zc * row[k]


@njit(cache=True, nogil=True)
def finish_level(x, NT, off, d, z, lam, kept, m, lam_rows):
    """Add x += N z for the level just solved; keep its multipliers by row of C for next tick."""
    add_step(x, NT, off, d, z)
    lam_rows[:] = 0.0
    for j in range(m):
        lam_rows[kept[j]] = lam[j]


@njit(cache=True, nogil=True, fastmath=FAST)
def solve_on_active_set(H, f, A, lo, hi, d, m, lam0, tol, z, lam, L, GT, M, g, rhs, act):
    """Solve the level's QP with the rows active last tick held, if that is its optimum.

    The rows j with lam0[j] != 0 are held at their bound (hi where lam0 > 0, lo where < 0);
    with H = L L', G = L^-1 A_W' (kept as GT = G'), g = L^-1 f: (G' G) lam_W = -(b_W + G' g) and
    z = -L^-T (g + G lam_W). True (z, lam written; lam > 0 at an upper bound, < 0 at a lower
    one, 0 elsewhere: DAQP's convention) when the KKT conditions hold: every row within tol
    of its bounds and every held row's multiplier of its side's sign. False when they do not
    or the held rows are dependent: the caller solves the level with DAQP. Work: L, GT, M
    (>= d x d), g, rhs (>= d), act (>= d, integer).
    """
    k = 0
    for j in range(m):
        if lam0[j] != 0.0:
            if k == d:
                return False
            act[k] = j
            k += 1
    for j in range(d):                  # Cholesky H = L L' (H is definite)
        acc = H[j * d + j]
        for c in range(j):
            acc -= L[j, c] * L[j, c]
        if acc <= 0.0:
            return False
        L[j, j] = math.sqrt(acc)
        for i in range(j + 1, d):
            acc = H[i * d + j]
            for c in range(j):
                acc -= L[i, c] * L[j, c]
            L[i, j] = acc / L[j, j]
    for i in range(d):                  # g = L^-1 f, G = L^-1 A_W' (forward substitution)
        acc = f[i]
        for c in range(i):
            acc -= L[i, c] * g[c]
        g[i] = acc / L[i, i]
        for a in range(k):
            row = GT[a]
            acc = A[act[a] * d + i]
            for c in range(i):
                acc -= L[i, c] * row[c]
            row[i] = acc / L[i, i]
    for a in range(k):                  # rhs = -(b_W + G' g), M = chol(G' G)
        row = act[a]
        acc = hi[row] if lam0[row] > 0.0 else lo[row]
        for i in range(d):
            acc += GT[a, i] * g[i]
        rhs[a] = -acc
    for a in range(k):
        for b in range(a + 1):
            acc = 0.0
            for i in range(d):
                acc += GT[a, i] * GT[b, i]
            for c in range(b):
                acc -= M[a, c] * M[b, c]
            if a == b:
                if acc <= 1e-12:        # dependent held rows
                    return False
                M[a, a] = math.sqrt(acc)
            else:
                M[a, b] = acc / M[b, b]
    for a in range(k):                  # lam_W: M M' lam_W = rhs
        acc = rhs[a]
        for c in range(a):
            acc -= M[a, c] * rhs[c]
        rhs[a] = acc / M[a, a]
    for a in range(k - 1, -1, -1):
        acc = rhs[a]
        for c in range(a + 1, k):
            acc -= M[c, a] * rhs[c]
        rhs[a] = acc / M[a, a]
    for a in range(k):
        if rhs[a] * lam0[act[a]] < 0.0:   # the held row pulls the wrong way: not optimal
            return False
    for a in range(k):                  # z = -L^-T (g + G lam_W)
        la = rhs[a]
        row = GT[a]
        for i in range(d):
            g[i] += row[i] * la
    for i in range(d - 1, -1, -1):      # L' w = g + G lam_W, z = -w
        acc = g[i]
        for c in range(i + 1, d):
            acc += L[c, i] * z[c]
        z[i] = -acc / L[i, i]
    for j in range(m):
        acc = 0.0
        for i in range(d):
            acc += A[j * d + i] * z[i]
        if acc > hi[j] + tol or acc < lo[j] - tol:
            return False
        lam[j] = 0.0
    for a in range(k):
        lam[act[a]] = rhs[a]
    return True


@njit(cache=True, nogil=True)
def run_levels(k, finish, z_in, lam_in, R, b, x, lo_c, hi_c, NT, geom, slack, counts, plan,
               plan_f, capped_level, c_ptr, c_col, c_val, screen, lam_rows, lam_zero, warm, w4,
               v_ptr, v_col, v_val, diag4, delta4, work):
    """Solve the later levels from level k on, as far as no DAQP call is needed.

    finish: level k was just solved by DAQP (z_in, lam_in): its step is added first. Per level
    k: the null space below the level above (its rows R N kept by level_cost, geom[4] = 1,
    or projected here; geom[4] = 2: made by start_levels), the level's QP (level_cost,
    level_rows), then the rows active last tick held (solve_on_active_set); a level with
    capped_level[k] is skipped when geom[5] (every s_i at its cap, S_CAPPED). plan[k] =
    (rows above, own rows) as start, stop (own (0, 0): the last level, eps R4 only);
    plan_f[k] = (ident, eps). geom = [off, dim of the basis rows of NT, -, m, RN kept,
    capped]; slack[0] grows by LEVEL_SLACK a level; counts[k] = (held, skipped). Returns
    the level DAQP is to solve (its QP in work, its m in geom[3]), or the number of levels
    when done (also when the null space is empty). work = (Wt, v, w, H, f, res, Yt, y, N, A,
    hi, lo, kept, lam0, z, lam, L, G, M, g, rhs, act).
    """
    Wt, v, w, H, f, res, Yt, y, N, A, hi, lo, kept, lam0, z, lam, L, G, M, g, rhs, act = work
    n_levels = plan.shape[0]
    if finish:
        finish_level(x, NT, geom[0], geom[1], z_in, lam_in, kept, geom[3], lam_rows[k])
        k += 1
    while k < n_levels:
        a0, a1, r0, r1 = plan[k, 0], plan[k, 1], plan[k, 2], plan[k, 3]
        off, d = geom[0], geom[1]
        if geom[4] != 2:                # 2: the null space is there (start_levels)
            if geom[4] == 0:
                project_rows(R, a0, a1, NT, off, d, x, b, Wt, res)
            rank = null_space_update(Wt, a1 - a0, NT, off, d, RANK_TOL, v, w)
            off, d = off + rank, d - rank
            geom[0], geom[1] = off, d
        geom[4] = 0
        if d == 0:
            return n_levels
        slack[0] += LEVEL_SLACK
        if capped_level[k] and geom[5]:
            counts[k, 1] += 1
            k += 1
            continue
        transpose_basis(NT, off, d, N)
        level_cost(R, b, r0, r1, NT, N, off, d, x, plan_f[k, 1], plan_f[k, 0], w4, v_ptr,
                   v_col, v_val, diag4, delta4, H, f, Wt, res, Yt, y, w)
        geom[4] = 1
        m = level_rows(N, d, x, c_ptr, c_col, c_val, lo_c, hi_c, slack[0], screen, A, hi, lo,
                       kept, lam_rows[k] if warm else lam_zero, lam0)
        geom[3] = m
        if not solve_on_active_set(H, f, A, lo, hi, d, m, lam0, DAQP_LEVEL_TOL, z, lam, L, G,
                                   M, g, rhs, act):
            return k
        counts[k, 0] += 1
        finish_level(x, NT, off, d, z, lam, kept, m, lam_rows[k])
        k += 1
    return n_levels


@njit(cache=True, nogil=True)
def start_levels(folded, folded_rows, reach_hi, reach_lo, nb, s_lo, R, b, x, lo_c, hi_c, NT,
                 geom, slack, counts, plan, plan_f, capped_level, c_ptr, c_col, c_val, screen,
                 lam_rows, lam_zero, warm, w4, v_ptr, v_col, v_val, diag4, delta4, work):
    """After the task level: the rows that may bind, the task's null space, then run_levels.

    screen: the bounded box rows (i < nb) and the other rows whose reach over the outer box
    crosses one of their bounds, without folded_rows when folded (set_first_move bounded
    u_1: they are implied by the box). geom[5]: every s_i (x[s_lo:nb]) within S_CAPPED of
    its upper bound, so that the scaling level's minimiser nearest x is z = 0. The null space
    of the task level's rows from N = I: null_space_of_rows (geom[4] = 2).
    """
    for i in range(screen.shape[0]):
        if i < nb:
            screen[i] = lo_c[i] > -np.inf or hi_c[i] < np.inf
        else:
            screen[i] = reach_hi[i - nb] > hi_c[i] or reach_lo[i - nb] < lo_c[i]
    if folded:
        for i in folded_rows:
            screen[i] = False
    gap = -np.inf
    for i in range(s_lo, nb):
        gap = max(gap, hi_c[i] - x[i])
    nv = NT.shape[0]
    rank = null_space_of_rows(R, plan[1, 0], plan[1, 1], NT, RANK_TOL, work[0], work[17],
                              work[18], work[16], work[1])
    geom[0], geom[1], geom[3], geom[4], geom[5] = rank, nv - rank, 0, 2, gap <= S_CAPPED
    slack[0] = 0.0
    return run_levels(1, False, x, x, R, b, x, lo_c, hi_c, NT, geom, slack, counts, plan, plan_f,
                      capped_level, c_ptr, c_col, c_val, screen, lam_rows, lam_zero, warm, w4,
                      v_ptr, v_col, v_val, diag4, delta4, work)


class NullSpaceHierarchy:
    """Solve (20) level by level (module doc); level 1 with ``first``, the rest with DAQP.

    Args:
        qp: the PredictiveQP (no lock rows); its R, b hold the levels' residuals.
        levels: level names in priority order, e.g. ('task', 'scaling', 'secondary',
            'smoothing'); the last one must be definite.
        first: the back end of level 1 (its cost written by task_cost).
        secondary_share: eps of the secondary level, w3 + eps w4, at least LEVEL_PROXIMAL's
            (None: that one).
    """

    def __init__(self, qp, levels, first, secondary_share=None):
        import daqp
        self._daqp = daqp
        self.qp, self.levels, self.first = qp, tuple(levels), first
        d = qp.data
        nv, nc = qp.nv, qp.n_rows
        self.nv, self.nc = nv, nc
        self._C = np.ascontiguousarray(d.A[:nc])          # box and (22)/(26): constant values
        csr = sp.csr_matrix(self._C)                        # kron-structured: few per row
        self._c_ptr, self._c_col, self._c_val = csr.indptr, csr.indices, csr.data
        # the torque rows (qp.set_torque) change every tick: n entries a row (its move's
        # columns, in order), the same order as qp.torque_values; refreshed in solve
        tq = qp.torque_rows
        self._tq_vals = self._tq_src = None
        if tq.stop > tq.start:
            a, b = int(self._c_ptr[tq.start]), int(self._c_ptr[tq.stop])
            self._tq_vals = self._c_val[a:b].reshape(tq.stop - tq.start, -1)
            self._tq_src = qp.torque_values
        self._rows = [(qp.level_rows[lv].start, qp.level_rows[lv].stop) for lv in self.levels]
        G, box_lo, box_hi = self._C[nv:], d.l[:nv].copy(), d.u[:nv].copy()
        with np.errstate(invalid='ignore'):
            pos, neg = np.maximum(G, 0.0), np.minimum(G, 0.0)
            self._reach_hi = np.nan_to_num(pos @ box_hi + neg @ box_lo, nan=np.inf)
            self._reach_lo = np.nan_to_num(pos @ box_lo + neg @ box_hi, nan=-np.inf)
        self._reach_hi[tq.start - nv:] = np.inf             # the torque rows: never screened
        self._reach_lo[tq.start - nv:] = -np.inf
        self._screen = np.zeros(nc, dtype=np.bool_)
        self._folded_rows = np.asarray(qp.folded_rows, dtype=np.intp)
        self._NT = np.zeros((nv, nv))    # rows: the basis vectors of the null spaces (x-space)
        # the last level's rows R4 (constant; their targets b4 are not): V in CSR and the
        # trailing diagonal rows (||[u; s - 1]||^2 of w4) as their diagonal
        w0, w1 = self._rows[-1]
        R4 = qp.R[w0:w1]
        tail = R4[-nv:] if R4.shape[0] >= nv else np.zeros((0, nv))
        if tail.shape[0] == nv and np.array_equal(tail, np.diag(np.diag(tail))):
            V, self._diag4 = R4[:-nv], np.ascontiguousarray(np.diag(tail))
        else:
            V, self._diag4 = R4, np.zeros(0)
        csr4 = sp.csr_matrix(V)
        self._v_ptr, self._v_col, self._v_val = csr4.indptr, csr4.indices, csr4.data
        sq = self._diag4 ** 2
        self._delta4 = float(sq[0]) if sq.size and np.all(sq == sq[0]) else -1.0
        self._w4 = w0
        r_max = max(r1 - r0 for r0, r1 in self._rows[:-1])
        self._Wt = np.zeros((r_max, nv))
        self._Rt = np.zeros((nv, self._rows[0][1] - self._rows[0][0]))
        self._H = np.zeros(nv * nv)
        self._f = np.zeros(nv)
        self._A = np.zeros(nc * nv)
        self._hi = np.zeros(nc)
        self._lo = np.zeros(nc)
        self._sense = np.zeros(nc, dtype=np.int32)
        self._kept = np.zeros(nc, dtype=np.intp)
        self._lam0 = np.zeros(nc)
        #: per later level: its multipliers of the last tick by row of C (DAQP's dual start)
        self._lam_rows = np.zeros((len(self.levels), nc))
        # per later level k: rows above, own rows ((0, 0): the last level, eps R4 only),
        # (ident, eps), and whether it is the scaling level (skipped when every s_i is capped)
        L = len(self.levels)
        self._plan = np.zeros((L, 4), dtype=np.intp)
        self._plan_f = np.zeros((L, 2))
        self._capped_level = np.zeros(L, dtype=np.bool_)
        proximal = LEVEL_PROXIMAL_JERK if getattr(qp, 'r', 2) == 3 else LEVEL_PROXIMAL
        for k in range(1, L):
            self._plan[k, :2] = self._rows[k - 1]
            if k == L - 1:
                self._plan_f[k] = (0.0, 1.0)
            else:
                self._plan[k, 2:] = self._rows[k]
                ident, eps = proximal[self.levels[k]]
                if self.levels[k] == 'secondary' and secondary_share is not None:
                    eps = max(float(secondary_share), eps)   # still definite at 0
                self._plan_f[k] = (ident, eps)
            self._capped_level[k] = self.levels[k] == 'scaling'
        #: [off, dim of the basis rows of NT, -, m, RN kept, capped] (run_levels)
        self._geom = np.zeros(6, dtype=np.intp)
        self._slack = np.zeros(1)
        #: per level: (held, skipped) counts (run_levels)
        self._counts = np.zeros((L, 2), dtype=np.intp)
        self._z = np.zeros(nv)
        self._lam = np.zeros(nc)
        self._lam_zero = np.zeros(nc)
        self._dual_work = (np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros(nv), np.zeros(nv),
                           np.zeros(nv), np.zeros(nv), np.zeros(nv, dtype=np.intp),
                           np.zeros(nv, dtype=np.intp))
        n_y = r_max + V.shape[0] + nv          # rows of Y in level_cost
        self._work = (self._Wt, np.zeros(nv), np.zeros(nv), self._H, self._f, np.zeros(r_max),
                      np.zeros((nv, n_y)), np.zeros(n_y), np.zeros((nv, nv)), self._A,
                      self._hi, self._lo, self._kept, self._lam0, self._z, self._lam,
                      np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros(nv),
                      np.zeros(nv), np.zeros(nv, dtype=np.intp))
        self._views = [(-1, -1)] * L     # per level: (dim, m, DAQP's views)
        #: per level: ticks on which it failed (the earlier levels' x is kept)
        self.failed = {lv: 0 for lv in self.levels}
        self._warm_start = True
        #: later levels solved again with DAQP's proximal iterations
        self.retries = 0
        #: later levels DAQP declared infeasible that went to solve_dual
        self.dual_solves = 0
        self._make_tail()
        # compiled (or loaded from numba's disk cache) now, not on the first tick that needs
        # it: measured 11 ms on tick 1220 of X1 1 s (p = 5), the first retry of the run
        solve_dual(self._H, self._f, self._A, self._lo, self._hi, 1, 0, 1e-9, 1, self._z,
                   *self._dual_work)

    @property
    def held(self) -> int:
        """Later levels whose optimum was found by holding the rows active last tick."""
        return int(self._counts[:, 0].sum())

    @property
    def skipped(self) -> dict:
        """Per level: ticks on which it was at its minimum already and not solved."""
        return {lv: int(n) for lv, n in zip(self.levels, self._counts[:, 1])}

    def _qp_views(self, k: int, dim: int, m: int):
        """(H, f, A, hi, lo, sense, lam0) of level k as DAQP's views, kept while dim, m hold."""
        views = self._views[k]
        if views[0] != dim or views[1] != m:
            views = self._views[k] = (dim, m, self._H[:dim * dim].reshape(dim, dim),
                                      self._f[:dim], self._A[:m * dim].reshape(m, dim),
                                      self._hi[:m], self._lo[:m], self._sense[:m],
                                      self._lam0[:m])
        return views[2:]

    def solve(self, x_out: np.ndarray, folded: bool = False) -> QPResult:
        """Solve the levels in order; x_out gets the last level's solution.

        folded: qp.set_first_move bounded u_1 this tick, so the rows qp.folded_rows are
        implied by the box and left out of the later levels (they are parallel to it, a
        degenerate set for DAQP).

        Returns ok False only when level 1 fails. A later level that fails every retry
        (measured: none on Table I or the path set, seeds 0-3) leaves x at the levels above,
        which meet every bound; its name is in the status and it is counted in ``failed``.
        """
        t0 = time.perf_counter()
        qp, d = self.qp, self.qp.data
        if self._tq_vals is not None:
            np.copyto(self._tq_vals, self._tq_src)
        # the first back end's diagonal picks one task minimiser: the one nearest [u; s] =
        # [0; 1], so that s is not pulled down before the scaling level (eps |z|^2 there
        # keeps close to it: about s = 0, X1 at 8 s scaled to 0.969)
        task_cost(qp.R, qp.b, self._rows[0][0], self._rows[0][1], qp.nu,
                  getattr(self.first, 'regularisation', 0.0), d.P, d.q, self._Rt)
        res = self.first.solve(x_out)
        if not res.ok:
            self.failed[self.levels[0]] += 1
            return QPResult(False, f'{self.levels[0]}:{res.status}', res.iterations,
                            time.perf_counter() - t0)
        geom = self._geom
        tail = self._tail
        k = start_levels(folded, self._folded_rows, self._reach_hi, self._reach_lo, self.nv,
                         qp.nu, qp.R, qp.b, x_out, d.l, d.u, *tail)
        status = 'ok'
        n_levels = len(self.levels)
        while k < n_levels:
            dim, m = int(geom[1]), int(geom[3])
            H, f, A, hi, lo, sense, lam0 = self._qp_views(k, dim, m)
            z, _, flag, info = self._daqp.solve(H, f, A, hi, lo, sense, dual_start=lam0,
                                                **DAQP_LEVEL)
            if flag not in (1, 2):
                z, flag, info = self._retry(k, dim, m, x_out)
            if flag not in (1, 2) or not math.isfinite(np.add.reduce(z)):
                name = self.levels[k]
                self.failed[name] += 1
                status = f'{name}:daqp:{flag}'
                break
            k = run_levels(k, True, z, info['lam'], qp.R, qp.b, x_out, d.l, d.u, *tail)
        return QPResult(True, status, 0, time.perf_counter() - t0)

    @property
    def warm_start(self) -> bool:
        """Later levels start from their multipliers of the last tick (DAQP's dual_start).

        Measured on X1 1 s: 24.8 -> 2.9 iterations a level at p = 3, 44.5 -> 4.2 at p = 5.
        False: cold.
        """
        return self._warm_start

    @warm_start.setter
    def warm_start(self, value: bool) -> None:
        self._warm_start = bool(value)
        self._make_tail()

    def _make_tail(self) -> tuple:
        """Keep the arguments of run_levels after its first nine (warm_start among them)."""
        self._tail = (self._NT, self._geom, self._slack, self._counts, self._plan,
                      self._plan_f, self._capped_level, self._c_ptr, self._c_col, self._c_val,
                      self._screen, self._lam_rows, self._lam_zero, self._warm_start,
                      self._w4, self._v_ptr, self._v_col, self._v_val, self._diag4,
                      self._delta4, self._work)
        return self._tail

    def _retry(self, k: int, dim: int, m: int, x: np.ndarray):
        """Solve again level k, which DAQP declared infeasible (RETRY, then solve_dual).

        DAQP cold, with its proximal iterations, then the Goldfarb-Idnani method
        (core/dual_qp.py) on the same rows, then DAQP with wider bounds. Returns
        (z, flag, info): the wider bounds stay for the levels below (the slack), the
        level's rows (m) are kept in geom for its multipliers.
        """
        d = self.qp.data
        z, flag, info = None, 0, None
        relax = len(RETRY) - len(DEGENERATE_SLACK)
        for attempt in range(1, len(RETRY)):
            self.retries += 1
            if attempt == relax:
                z, flag, info = self._solve_dual(dim, m)
                if flag == 1:
                    break
            if attempt >= relax:
                self._slack[0] += DEGENERATE_SLACK[attempt - relax]
                m = level_rows(self._work[8], dim, x, self._c_ptr, self._c_col, self._c_val,
                               d.l, d.u, self._slack[0], self._screen, self._A, self._hi,
                               self._lo, self._kept, self._lam_zero, self._lam0)
                self._geom[3] = m
            H, f, A, hi, lo, sense, _ = self._qp_views(k, dim, m)
            z, _, flag, info = self._daqp.solve(H, f, A, hi, lo, sense, **DAQP_LEVEL,
                                                **RETRY[attempt])
            if flag in (1, 2):
                break
        return z, flag, info

    def _solve_dual(self, dim: int, m: int):
        """Solve the level by solve_dual; (z, 1, {'lam': DAQP's multipliers}) when optimal."""
        self.dual_solves += 1
        z, lam = self._z, self._lam
        J, R, dv, zd, r, u, act, side = self._dual_work
        status, _, q = solve_dual(self._H, self._f, self._A, self._lo, self._hi, dim, m,
                                  DAQP_LEVEL['primal_tol'], DUAL_ITER_FACTOR * (dim + m), z, J,
                                  R, dv, zd, r, u, act, side)
        if status != OPTIMAL:
            return None, -1, None
        lam[:m] = 0.0
        for a in range(q):
            lam[act[a]] = -u[a] * side[a]     # DAQP: lam > 0 at an upper bound, < 0 at a lower
        return z[:dim], 1, {'lam': lam[:m]}
