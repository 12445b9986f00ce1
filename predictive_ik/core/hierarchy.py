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
the way the last level will anyway (damping). Measured (LEVEL_PROXIMAL): eps |z|^2 on the
secondary level too held the stop after X1 at 2 s for 4 s; w4 on the scaling level too made the
reference harsher (MuJoCo TCP 2.9e-3 m off X1 at 2 s); eps |x - x_last|^2 about the last
tick's solution kept a self-motion oscillating at rest.

Each later level is first solved on the rows active at its optimum one tick earlier
(solve_on_active_set, kept only when its KKT conditions hold), else by DAQP warm-started from
those multipliers; a level DAQP declares infeasible is retried (RETRY: cold, proximal, the
dual method of core/dual_qp.py, then wider bounds). Every level's H is scaled to a unit
largest diagonal, the scaling level is skipped when every s_i is at its cap, and the basis
is kept as rows and reflected in place (docs/hierarchy.md gives the tick cost of each).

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
def _dot(a, b):
    """Return a' b of two contiguous vectors (SIMD: the sum may be reassociated)."""
    acc = 0.0
    for k in range(a.shape[0]):
        acc += a[k] * b[k]
    return acc


@njit(cache=True, nogil=True, fastmath=FAST)
def null_space_update(R, NT, off, d, tol, Wt, v, w):
    """Reflect the basis rows NT[off:off + d] so that the trailing ones span R's null space.

    The rows NT[off:off + d] (orthonormal, in x-space) span the null space of the levels
    above. Householder QR of W = (R N)' (d x r, kept as Wt = R N, r x d), with each reflector
    I - 2 v v' / v'v also applied to the basis: N <- N H. Returns the rank k of R N; the rows
    NT[off + k:off + d] then span {x in span N : R x = 0}. A column whose remaining norm is
    below tol max|R N| is dependent and skipped. Wt (>= r x d), v (>= d), w (>= nv) are work.
    """
    r, nv = R.shape
    scale = 0.0
    for j in range(r):
        for i in range(d):
            acc = _dot(R[j], NT[off + i])
            Wt[j, i] = acc
            scale = max(scale, abs(acc))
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
            dot = 0.0
            for i in range(m):
                dot += v[i] * Wt[jj, rank + i]
            g = 2.0 * dot / vv
            for i in range(m):
                Wt[jj, rank + i] -= g * v[i]
        w[:nv] = 0.0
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
def level_cost(R, b, r0, r1, NT, off, d, x, P4, q4, eps, ident, H, f, RN, res, PN, g4):
    """H (d x d, flat) and f of level [r0, r1) of R over x + N z (N' = NT[off:off + d]).

    H = RN' RN + eps N' P4 N + ident I, f = RN' (R x - b) + eps N' (P4 x + q4), with
    RN = R[r0:r1] N: the level plus eps times the last level 1/2 x' P4 x + q4' x plus
    ident |z|^2 (a proximal term about the level above's solution), both divided by the
    largest diagonal entry of H. P4 is symmetric.
    """
    nr = r1 - r0
    nv = x.shape[0]
    for a in range(nr):
        res[a] = _dot(R[r0 + a], x) - b[r0 + a]
        for c in range(d):
            RN[a, c] = _dot(R[r0 + a], NT[off + c])
    if eps > 0.0:                        # PN' = N' P4 (rows), g4 = P4 x + q4
        for k in range(nv):
            g4[k] = q4[k] + _dot(P4[k], x)
        for c in range(d):
            basis = NT[off + c]
            out = PN[c]
            for k in range(nv):
                out[k] = _dot(P4[k], basis)
    for i in range(d):
        acc = 0.0
        for a in range(nr):
            acc += RN[a, i] * res[a]
        if eps > 0.0:
            acc += eps * _dot(NT[off + i], g4)
        f[i] = acc
        for j in range(i, d):
            acc = 0.0
            for a in range(nr):
                acc += RN[a, i] * RN[a, j]
            if eps > 0.0:
                acc += eps * _dot(NT[off + i], PN[j])
            if i == j:
                acc += ident
            H[i * d + j] = acc
            H[j * d + i] = acc
    # scaled to a unit largest diagonal (same minimiser): DAQP's tolerances are absolute, and
    # the secondary level's H spans 1e-9 .. 2e-4 (X1 p = 5: warm-started solutions off their
    # bounds by up to 1.9e-4 unscaled)
    top = 0.0
    for i in range(d):
        top = max(top, H[i * d + i])
    if top > 0.0:
        inv = 1.0 / top
        for i in range(d * d):
            H[i] *= inv
        for i in range(d):
            f[i] *= inv


@njit(cache=True, nogil=True)
def level_rows(NT, off, d, x, c_ptr, c_col, c_val, lo_c, hi_c, slack, screen, A, hi, lo, kept,
               lam_rows, lam0):
    """Write the level's constraint rows in z; returns their number m.

    The rows i of C (CSR: c_ptr, c_col, c_val) with screen[i] whose C_i N is not zero go to
    A (m x d, flat), with the bounds lo_c - C_i x - slack and hi_c - C_i x + slack; kept[m]
    = i, and lam0[m] = lam_rows[i] (the level's multipliers of the last tick, by row of C).
    """
    m = 0
    for i in range(screen.shape[0]):
        if not screen[i]:
            continue
        cx = 0.0
        for e in range(c_ptr[i], c_ptr[i + 1]):
            cx += c_val[e] * x[c_col[e]]
        norm2 = 0.0
        for c in range(d):
            acc = 0.0
            for e in range(c_ptr[i], c_ptr[i + 1]):
                acc += c_val[e] * NT[off + c, c_col[e]]
            A[m * d + c] = acc
            norm2 += acc * acc
        if norm2 <= ZERO_ROW * ZERO_ROW:
            continue
        hi[m] = min(hi_c[i] - cx + slack, 1e30)
        lo[m] = max(lo_c[i] - cx - slack, -1e30)
        kept[m] = i
        lam0[m] = lam_rows[i]
        m += 1
    return m


@njit(cache=True, nogil=True)
def keep_multipliers(lam, kept, m, lam_rows):
    """lam_rows[kept[j]] = lam[j] for the m rows of the level, 0 for the others."""
    lam_rows[:] = 0.0
    for j in range(m):
        lam_rows[kept[j]] = lam[j]


@njit(cache=True, nogil=True, fastmath=FAST)
def add_step(x, NT, off, d, z):
    """Add the level's step to x: x += N z, N' = NT[off:off + d]."""
    for c in range(d):
        zc = z[c]
        row = NT[off + c]
        for k in range(x.shape[0]):
            x[k] += zc * row[k]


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
def prepare_level(R, b, above, rows, solve, tol, NT, geom, x, P4, q4, eps, ident, c_ptr, c_col,
                  c_val, lo_c, hi_c, slack, screen, lam_rows, primal_tol, work):
    """One call per later level: the null space below the level above, then the level's QP.

    above, rows: (start, stop) of the level above's rows and of this level's in R (rows
    (0, 0): the last level, 1/2 x' P4 x + q4' x); geom = [off, dim, solved] of the basis rows
    in NT, updated here; solved = 1 when the rows active last tick held give the level's
    optimum (solve_on_active_set; z, lam in work), else DAQP is to solve it. With solve False
    only the null space is updated. work = (Wt, v, w, H, f, RN, res, PN, g4, A, hi, lo, kept,
    lam0, z, lam, L, G, M, g, rhs, act). Returns the level's rows m (0: nothing to solve).
    """
    Wt, v, w, H, f, RN, res, PN, g4, A, hi, lo, kept, lam0, z, lam, L, G, M, g, rhs, act = work
    off, d = geom[0], geom[1]
    rank = null_space_update(R[above[0]:above[1]], NT, off, d, tol, Wt, v, w)
    off, d = off + rank, d - rank
    geom[0], geom[1], geom[2] = off, d, 0
    if d == 0 or not solve:
        return 0
    level_cost(R, b, rows[0], rows[1], NT, off, d, x, P4, q4, eps, ident, H, f, RN, res, PN,
               g4)
    m = level_rows(NT, off, d, x, c_ptr, c_col, c_val, lo_c, hi_c, slack, screen, A, hi, lo,
                   kept, lam_rows, lam0)
    if solve_on_active_set(H, f, A, lo, hi, d, m, lam0, primal_tol, z, lam, L, G, M, g, rhs,
                           act):
        geom[2] = 1
    return m


@njit(cache=True, nogil=True)
def finish_level(x, NT, geom, z, lam, kept, m, lam_rows):
    """Add x += N z for the level just solved; keep its multipliers by row for the next tick."""
    add_step(x, NT, geom[0], geom[1], z)
    keep_multipliers(lam, kept, m, lam_rows)


@njit(cache=True, nogil=True)
def binding_rows(reach_hi, reach_lo, hi_c, lo_c, nb, screen):
    """Mark in screen the rows that may bind.

    Those are the bounded box rows (i < nb), and the others whose reach over the outer box
    crosses one of their bounds.
    """
    for i in range(screen.shape[0]):
        if i < nb:
            screen[i] = lo_c[i] > -np.inf or hi_c[i] < np.inf
        else:
            screen[i] = reach_hi[i - nb] > hi_c[i] or reach_lo[i - nb] < lo_c[i]


class NullSpaceHierarchy:
    """Solve (20) level by level (module doc); level 1 with ``first``, the rest with DAQP.

    Args:
        qp: the PredictiveQP (no lock rows); its R, b hold the levels' residuals.
        levels: level names in priority order, e.g. ('task', 'scaling', 'secondary',
            'smoothing'); the last one must be definite.
        first: the back end of level 1 (cost set by ``qp.set_cost``).
    """

    def __init__(self, qp, levels, first):
        import daqp
        self._daqp = daqp
        self.qp, self.levels, self.first = qp, tuple(levels), first
        d = qp.data
        nv, nc = qp.nv, qp.n_fixed
        self.nv, self.nc = nv, nc
        self._C = np.ascontiguousarray(d.A[:nc])          # box and (22)/(26): constant values
        csr = sp.csr_matrix(self._C)                        # kron-structured: few per row
        self._c_ptr, self._c_col, self._c_val = csr.indptr, csr.indices, csr.data
        self._rows = [(qp.level_rows[lv].start, qp.level_rows[lv].stop) for lv in self.levels]
        r_max = max(r1 - r0 for r0, r1 in self._rows)
        G, box_lo, box_hi = self._C[nv:], d.l[:nv].copy(), d.u[:nv].copy()
        with np.errstate(invalid='ignore'):
            pos, neg = np.maximum(G, 0.0), np.minimum(G, 0.0)
            self._reach_hi = np.nan_to_num(pos @ box_hi + neg @ box_lo, nan=np.inf)
            self._reach_lo = np.nan_to_num(pos @ box_lo + neg @ box_hi, nan=-np.inf)
        self._screen = np.zeros(nc, dtype=np.bool_)
        self._NT = np.zeros((nv, nv))    # rows: the basis vectors of the null spaces (x-space)
        self._Wt = np.zeros((r_max, nv))
        self._v = np.zeros(nv)
        self._w = np.zeros(nv)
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
        self._RN = np.zeros((r_max, nv))
        self._res = np.zeros(r_max)
        self._eye = np.eye(nv)
        # the last level 1/2 x' P4 x + q4' x (its rows are constant, its targets are not)
        r0, r1 = self._rows[-1]
        self._R4 = qp.R[r0:r1]
        self._b4 = qp.b[r0:r1]
        self._P4 = np.ascontiguousarray(self._R4.T @ self._R4)
        self._q4 = np.zeros(nv)
        self._PN = np.zeros((nv, nv))
        self._g4 = np.zeros(nv)
        # per later level k: (k, name, rows above, own rows, ident, eps); the last level is
        # its P4 form: no rows, eps 1
        plan = []
        proximal = LEVEL_PROXIMAL_JERK if getattr(qp, 'r', 2) == 3 else LEVEL_PROXIMAL
        for k in range(1, len(self.levels)):
            above = np.array(self._rows[k - 1], dtype=np.intp)
            if k == len(self.levels) - 1:
                rows, (ident, eps) = np.zeros(2, dtype=np.intp), (0.0, 1.0)
            else:
                rows = np.array(self._rows[k], dtype=np.intp)
                ident, eps = proximal[self.levels[k]]
            plan.append((k, self.levels[k], above, rows, ident, eps))
        self._plan = tuple(plan)
        self._geom = np.zeros(3, dtype=np.intp)
        self._z = np.zeros(nv)
        self._lam = np.zeros(nc)
        self._lam_zero = np.zeros(nc)
        self._dual_work = (np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros(nv), np.zeros(nv),
                           np.zeros(nv), np.zeros(nv), np.zeros(nv, dtype=np.intp),
                           np.zeros(nv, dtype=np.intp))
        self._work = (self._Wt, self._v, self._w, self._H, self._f, self._RN, self._res,
                      self._PN, self._g4, self._A, self._hi, self._lo, self._kept, self._lam0,
                      self._z, self._lam, np.zeros((nv, nv)), np.zeros((nv, nv)),
                      np.zeros((nv, nv)), np.zeros(nv), np.zeros(nv), np.zeros(nv, dtype=np.intp))
        #: per level: ticks on which it failed (the earlier levels' x is kept)
        self.failed = {lv: 0 for lv in self.levels}
        #: later levels start from their multipliers of the last tick (DAQP's dual_start;
        #: measured on X1 1 s: 24.8 -> 2.9 iterations a level at p = 3, 44.5 -> 4.2 at p = 5);
        #: False: cold
        self.warm_start = True
        #: later levels whose optimum was found by holding the rows active last tick
        #: (solve_on_active_set), without DAQP
        self.held = 0
        #: later levels DAQP declared infeasible that went to solve_dual
        self.dual_solves = 0
        #: later levels solved again with DAQP's proximal iterations
        self.retries = 0
        self._s_gap = np.zeros(qp.nv - qp.nu)
        #: per level: ticks on which it was at its minimum already and not solved
        self.skipped = {lv: 0 for lv in self.levels}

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
        qp.set_cost([(1.0, self.levels[0])])
        # the first back end's diagonal picks one task minimiser: the one nearest [u; s] =
        # [0; 1], so that s is not pulled down before the scaling level (eps |z|^2 there
        # keeps close to it: about s = 0, X1 at 8 s scaled to 0.969)
        d.q[qp.nu:qp.nv] -= getattr(self.first, 'regularisation', 0.0)
        res = self.first.solve(x_out)
        if not res.ok:
            self.failed[self.levels[0]] += 1
            return QPResult(False, f'{self.levels[0]}:{res.status}', res.iterations,
                            time.perf_counter() - t0)
        binding_rows(self._reach_hi, self._reach_lo, d.u, d.l, self.nv, self._screen)
        np.dot(self._b4, self._R4, out=self._q4)
        np.negative(self._q4, out=self._q4)
        if folded:
            self._screen[qp.folded_rows] = False
        # every s_i at its upper bound: no feasible z raises one, so the scaling level's
        # minimiser nearest x (its ident |z|^2) is z = 0
        np.subtract(d.u[qp.nu:qp.nv], x_out[qp.nu:qp.nv], out=self._s_gap)
        s_capped = self._s_gap.max() <= S_CAPPED
        self._NT[:] = self._eye
        geom = self._geom
        geom[0], geom[1] = 0, self.nv
        status = 'ok'
        slack = 0.0
        for k, name, above, rows, ident, eps in self._plan:
            solve = not (s_capped and name == 'scaling')
            slack += LEVEL_SLACK
            m = prepare_level(qp.R, qp.b, above, rows, solve, RANK_TOL, self._NT, geom, x_out,
                              self._P4, self._q4, eps, ident, self._c_ptr, self._c_col,
                              self._c_val, d.l, d.u, slack, self._screen,
                              self._lam_rows[k] if self.warm_start else self._lam_zero,
                              DAQP_LEVEL['primal_tol'], self._work)
            if geom[1] == 0:
                break
            if not solve:
                self.skipped[name] += 1
                continue
            if geom[2]:
                self.held += 1
                finish_level(x_out, self._NT, geom, self._z, self._lam, self._kept, m,
                             self._lam_rows[k])
                continue
            dim = int(geom[1])
            z, _, flag, info = self._daqp.solve(
                self._H[:dim * dim].reshape(dim, dim), self._f[:dim],
                self._A[:m * dim].reshape(m, dim), self._hi[:m], self._lo[:m], self._sense[:m],
                dual_start=self._lam0[:m], **DAQP_LEVEL)
            if flag not in (1, 2):
                z, flag, info, slack = self._retry(dim, m, x_out, slack)
            if flag not in (1, 2) or not math.isfinite(np.add.reduce(z)):
                self.failed[name] += 1
                status = f'{name}:daqp:{flag}'
                break
            finish_level(x_out, self._NT, geom, z, info['lam'], self._kept, m,
                         self._lam_rows[k])
        return QPResult(True, status, 0, time.perf_counter() - t0)

    def _retry(self, dim: int, m: int, x: np.ndarray, slack: float):
        """Solve again a level DAQP declared infeasible (RETRY, then solve_dual).

        DAQP cold, with its proximal iterations, then the Goldfarb-Idnani method
        (core/dual_qp.py) on the same rows, then DAQP with wider bounds. Returns
        (z, flag, info, slack): the wider bounds stay for the levels below.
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
                slack += DEGENERATE_SLACK[attempt - relax]
                m = level_rows(self._NT, self._geom[0], dim, x, self._c_ptr, self._c_col,
                               self._c_val, d.l, d.u, slack, self._screen,
                               self._A, self._hi, self._lo, self._kept, self._lam_zero,
                               self._lam0)
            z, _, flag, info = self._daqp.solve(
                self._H[:dim * dim].reshape(dim, dim), self._f[:dim],
                self._A[:m * dim].reshape(m, dim), self._hi[:m], self._lo[:m], self._sense[:m],
                **DAQP_LEVEL, **RETRY[attempt])
            if flag in (1, 2):
                break
        return z, flag, info, slack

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
