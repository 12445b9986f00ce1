"""Compiled kernels of the null-space hierarchy (core/hierarchy.py): one level's algebra.

A level's cost on its null-space coordinates z (task_cost, level_cost), the basis of the null
space of the rows above and its update by Householder reflections (null_space_of_rows,
null_space_update, transpose_basis), the rows of the level's constraints (level_rows), the
solve on last tick's active set with its KKT check (solve_on_active_set), and the loop that
runs the levels in one call until one needs DAQP (start_levels, run_levels). The kernels
write into arrays their owner allocated; the formulas are in their docstrings and in
core/hierarchy.py's module doc.
"""
import math

from numba import njit
import numpy as np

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
