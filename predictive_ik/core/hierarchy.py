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

import numpy as np
import scipy.sparse as sp

from predictive_ik.core.dual_qp import OPTIMAL, solve_dual
from predictive_ik.core.level_kernels import (DAQP_LEVEL, level_rows, run_levels,
                                              start_levels, task_cost)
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


class NullSpaceHierarchy:
    """Solve (20) level by level (module doc); level 1 with ``first``, the rest with DAQP.

    Args:
        qp: the PredictiveQP (no lock rows); its R, b hold the levels' residuals.
        levels: level names in priority order, e.g. ('task', 'scaling', 'secondary',
            'smoothing'); the last one must be definite.
        first: the back end of level 1 (its cost written by task_cost).
        secondary_share: eps of the secondary level, w3 + eps w4, at least LEVEL_PROXIMAL's
            (None: that one).
        scaling_share: eps of the scaling level, w2 + eps w4 (None: LEVEL_PROXIMAL's).
    """

    def __init__(self, qp, levels, first, secondary_share=None, scaling_share=None):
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
                if self.levels[k] == 'scaling' and scaling_share is not None:
                    eps = max(float(scaling_share), eps)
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
