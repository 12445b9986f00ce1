"""A QP with a fixed sparsity pattern and its back ends (OSQP sparse, DAQP dense).

    minimise 1/2 x' P x + q' x   subject to   l <= A x <= u

The problem owner writes dense ``P`` (symmetric), ``q``, ``A``, ``l``, ``u`` in place; the
structural non-zeros are fixed at construction by boolean masks, so a back end only gathers
values through precomputed index maps (``np.take(..., out=)``) and never rebuilds structure.
"""
import math
import time
from typing import NamedTuple

from numba import njit
import numpy as np
import scipy.sparse as sp

from predictive_ik.config import SolverConfig
from predictive_ik.errors import ConfigError

#: OSQP's value for an infinite bound.
OSQP_INF = 1e30


class QPResult(NamedTuple):
    """Outcome of one solve: ok is True only for a solution within tolerance."""

    ok: bool
    status: str
    iterations: int
    solve_time: float


class QPData:
    """Dense storage of one QP plus the CSC index maps of its fixed pattern.

    Args:
        p_mask: (nv, nv) structural non-zeros of P (symmetrised; the upper triangle is used).
        a_mask: (nc, nv) structural non-zeros of A.
    """

    def __init__(self, p_mask: np.ndarray, a_mask: np.ndarray):
        p_mask = np.triu(p_mask | p_mask.T | np.eye(p_mask.shape[0], dtype=bool))
        self.nv = p_mask.shape[0]
        self.nc = a_mask.shape[0]
        self.P = np.zeros((self.nv, self.nv))
        self.q = np.zeros(self.nv)
        self.A = np.zeros((self.nc, self.nv))
        self.l = np.full(self.nc, -np.inf)     # noqa: E741 - OSQP's name of the lower bound
        self.u = np.full(self.nc, np.inf)
        self.p_pattern = sp.csc_matrix(p_mask.astype(float))
        self.a_pattern = sp.csc_matrix(a_mask.astype(float))
        self.p_pattern.sort_indices()
        self.a_pattern.sort_indices()
        self.p_index = _flat_index(self.p_pattern, self.nv)
        self.a_index = _flat_index(self.a_pattern, self.nv)
        self.Px = np.zeros(self.p_index.size)
        #: leading rows of A that are simple bounds on x (identity rows)
        self.n_bounds = 0
        #: leading rows of A whose values never change after set-up (their bounds may); a back
        #: end may drop those of them that no x within the simple bounds can violate
        self.n_static = 0
        self.Ax = np.zeros(self.a_index.size)

    def gather(self) -> None:
        """Copy the pattern's values out of the dense P and A into Px, Ax (CSC order)."""
        np.take(self.P, self.p_index, out=self.Px)
        np.take(self.A, self.a_index, out=self.Ax)

    def sparse(self):
        """Fresh (P upper, A) CSC matrices of the current values (set-up and tests only)."""
        self.gather()
        P = sp.csc_matrix((self.Px.copy(), self.p_pattern.indices, self.p_pattern.indptr),
                          shape=self.p_pattern.shape)
        A = sp.csc_matrix((self.Ax.copy(), self.a_pattern.indices, self.a_pattern.indptr),
                          shape=self.a_pattern.shape)
        return P, A


def _flat_index(pattern: sp.csc_matrix, nv: int) -> np.ndarray:
    cols = np.repeat(np.arange(pattern.shape[1]), np.diff(pattern.indptr))
    return pattern.indices * nv + cols


class OsqpBackend:
    """OSQP set up once on the pattern; each solve updates values only, warm-started."""

    def __init__(self, data: QPData, settings: SolverConfig):
        import osqp
        self._osqp = osqp
        self.data = data
        self.settings = settings
        self._solved = {osqp.SolverStatus.OSQP_SOLVED}
        self.solver = None
        self._l = np.empty(data.nc)
        self._u = np.empty(data.nc)

    def _setup(self) -> None:
        d = self.data
        P, A = d.sparse()
        self._bounds()
        s = self.settings
        extra = {'time_limit': s.time_limit} if s.time_limit > 0.0 else {}
        self.solver = self._osqp.OSQP()
        self.solver.setup(P=P, q=d.q.copy(), A=A, l=self._l.copy(), u=self._u.copy(),
                          verbose=False, eps_abs=s.eps_abs, eps_rel=s.eps_rel,
                          max_iter=s.max_iter, polishing=s.polishing,
                          warm_starting=s.warm_starting, **extra)

    def _bounds(self) -> None:
        np.clip(self.data.l, -OSQP_INF, OSQP_INF, out=self._l)
        np.clip(self.data.u, -OSQP_INF, OSQP_INF, out=self._u)

    def solve(self, x_out: np.ndarray, update_a: bool = True) -> QPResult:
        """Solve with the current values of data; the solution is written into x_out."""
        t0 = time.perf_counter()
        try:
            if self.solver is None:
                self._setup()
            else:
                d = self.data
                d.gather()
                self._bounds()
                if update_a:
                    self.solver.update(Px=d.Px, Ax=d.Ax, q=d.q, l=self._l, u=self._u)
                else:
                    self.solver.update(Px=d.Px, q=d.q, l=self._l, u=self._u)
        except (self._osqp.OSQPException, ValueError) as exc:   # bad data: never crash
            return QPResult(False, f'osqp error: {exc}', 0, time.perf_counter() - t0)
        res = self.solver.solve(raise_error=False)
        status = res.info.status_val
        ok = status in self._solved and res.x is not None and np.all(np.isfinite(res.x))
        if ok:
            x_out[:] = res.x
        return QPResult(ok, res.info.status, int(res.info.iter), time.perf_counter() - t0)


class DaqpBackend:
    """DAQP, a dense dual active-set solver (exact to its tolerances), warm-started by duals.

    The first ``data.n_bounds`` rows of A must be the identity (simple bounds on x): DAQP takes
    them as bounds, the remaining rows as general constraints. The simple bounds given at
    set-up are the outer box: later ones may only shrink inside it.

    Presolve (exact): a static row a x in [l, u] (the rows before ``data.n_static``) whose range
    over the outer box, [a+ lo + a- hi, a+ hi + a- lo], lies within [l, u] cannot be violated
    by any x the solver may return, so it is left out of the tick's problem (its multiplier is
    zero). DAQP's set-up (Cholesky of H, then every row through it) grows with the rows: on X1,
    p = 3, a call took 72 us with the 81 general rows and 32 us with none (measured), and most
    rows of (22)/(26) are far from their bounds on most ticks. Dynamic rows (the lock rows of
    (20)) are handed over only when bounded; l = u makes them equalities.
    """

    #: DAQP's exit flags that mean a solution (1 optimal, 2 soft optimal).
    _OK = (1, 2)

    def __init__(self, data: QPData, settings: SolverConfig):
        import daqp
        self._daqp = daqp
        self.data = data
        self.settings = settings
        nb, nc, nv = data.n_bounds, data.nc, data.nv
        if not np.array_equal(data.A[:nb], np.eye(nv)[:nb]):
            raise ConfigError('DAQP back end: the first n_bounds rows of A must be the identity')
        self._nb = nb
        ns = max(data.n_static, nb)
        self._ns = ns                                  # general rows [nb, ns) are screened
        static = data.A[nb:ns]
        lo, hi = data.l[:nb], data.u[:nb]
        with np.errstate(invalid='ignore'):            # 0 * inf for unbounded variables
            pos, neg = np.maximum(static, 0.0), np.minimum(static, 0.0)
            #: [reach_hi; reach_lo] of the static rows over the outer box
            self._reach = np.vstack([np.nan_to_num(pos @ hi + neg @ lo, nan=np.inf),
                                     np.nan_to_num(pos @ lo + neg @ hi, nan=-np.inf)])
        #: rows of data handed to DAQP: the box, the static rows kept, the bounded dynamic rows
        self._sel = np.arange(nc, dtype=np.intp)
        self._sel_new = np.zeros(nc, dtype=np.intp)
        self._n = np.array([nc], dtype=np.intp)       # rows in _sel (kernel-written)
        self._bu = np.zeros(nc)
        self._bl = np.zeros(nc)
        self._sense = np.zeros(nc, dtype=np.int32)
        self._lam = np.zeros(nc)                       # multipliers, in _sel's order
        self._lam_full = np.zeros(nc)
        self._Ag = np.array(data.A[nb:])
        self._H = np.empty((nv, nv))
        #: (n, DAQP's views of the n rows and the warm start) of the last solve
        self._views = (-1,)
        self._cold = {}
        #: added to P's diagonal: 0 for a definite P, > 0 for the singular levels of (20)
        self.regularisation = 0.0
        self._warm = False
        self._status = {}
        #: DAQP's own soft time limit (exit flag -7), like OSQP's time_limit
        self._settings = {'iter_limit': DAQP_ITER_LIMIT, 'primal_tol': DAQP_PRIMAL_TOL}
        if settings.time_limit > 0.0:
            self._settings['time_limit'] = settings.time_limit
        #: general rows in the last problem handed to DAQP (after the presolve)
        self.rows_used = nc - nb
        #: solves retried with INFEASIBLE_SLACK after DAQP declared a problem infeasible
        self.slack_retries = 0

    def solve(self, x_out: np.ndarray, update_a: bool = True) -> QPResult:
        """Solve the current values of data; the solution is written into x_out.

        update_a=False promises that A did not change (the weighted form without torque
        rows); with True only the dynamic rows are copied again. The stateless call
        is used: daqp.Model keeps the arrays given at set-up and rescales them in place, so
        in-place updates went wrong (bounds ignored, daqp 0.11); with fresh copies it was right
        but no faster (185 against 170 us, measured).
        """
        t0 = time.perf_counter()
        d, nb = self.data, self._nb
        n = reduce_problem(d.P, self.regularisation, self._H, d.A, d.u, d.l, self._reach, nb,
                           self._ns, self._sel, self._sel_new, self._n, update_a, self._Ag,
                           self._bu, self._bl, self._sense, self._lam, self._lam_full)
        if self._views[0] != n:              # one slot: the row count changes seldom
            self._views = (n, self._Ag[:n - nb], self._bu[:n], self._bl[:n], self._sense[:n],
                           {'dual_start': self._lam[:n]})
        _, Ag, bu, bl, sense, warm = self._views
        x, _, flag, info = self._daqp.solve(self._H, d.q, Ag, bu, bl, sense, **self._settings,
                                            **(warm if self._warm else self._cold))
        for slack in INFEASIBLE_SLACK if flag not in self._OK else ():
            # declared infeasible, feasible within DAQP's own tolerances (a joint held on a
            # bound row, a few 1e-9 past it): again, cold, with the rows relaxed by slack
            self.slack_retries += 1
            bu[nb:n] += slack
            bl[nb:n] -= slack
            x, _, flag, info = self._daqp.solve(self._H, d.q, Ag, bu, bl, sense,
                                                **self._settings, **self._cold)
            bu[nb:n] -= slack
            bl[nb:n] += slack
            if flag in self._OK:
                break
        self.rows_used = n - nb
        ok = flag in self._OK and accept_solution(x, info['lam'], x_out, self._lam)
        self._warm = ok
        status = self._status.get(flag)
        if status is None:
            status = self._status[flag] = f'daqp:{flag}'
        return QPResult(ok, status, info['iterations'], time.perf_counter() - t0)


#: DAQP's iteration cap and primal feasibility tolerance [SI of the rows].
DAQP_ITER_LIMIT = 2000
DAQP_PRIMAL_TOL = 1e-9
#: Relaxations of the general rows [SI] for a problem DAQP declared infeasible, tried in turn.
#: The bounds of (22)/(26) lie BOUND_MARGIN = 1e-6 inside the limits, so these keep the
#: limits. Measured (the arch of path_set_holdout2.yaml at 3.8 s, seed 1, weighted): iiwa_2
#: held on its position bound row slipped 3e-9 past it; DAQP then declared every tick
#: infeasible, cold and with proximal iterations too, although HiGHS found the problem
#: feasible, and the robot braked and stopped short of the path's end (74328 failed ticks).
#: With 1e-8 the tick solved.
INFEASIBLE_SLACK = (1e-8, 1e-7)
#: A dynamic row whose bounds are this close is an equality (the lock rows of (20)).
EQUALITY_GAP = 1e-12
#: DAQP's constraint type of an equality.
DAQP_EQUALITY = 5


@njit(cache=True, nogil=True)
def accept_solution(x, lam, x_out, lam_keep):
    """Copy DAQP's x and multipliers into x_out, lam_keep if x is finite; return whether."""
    acc = 0.0
    for i in range(x.shape[0]):
        acc += x[i]
    if not math.isfinite(acc):
        return False
    for i in range(x.shape[0]):
        x_out[i] = x[i]
    for i in range(lam.shape[0]):
        lam_keep[i] = lam[i]
    return True


@njit(cache=True, nogil=True)
def reduce_problem(P, reg, H, A, u, lo, reach, nb, ns, sel, sel_new, n_sel, update_a, Ag, bu,
                   bl, sense, lam, lam_full):
    """Write the tick's reduced problem for DAQP and keep the multipliers with their rows.

    update_a: the dynamic rows' values (rows >= ns) may have changed; static rows never do.

    H = P + reg I (P is kept symmetric by its owner). The problem is the box, the static rows
    that can bind and the bounded dynamic rows, of A x in [lo, u]. A static row i in [nb, ns)
    is kept when reach[0, i - nb] > u[i] or reach[1, i - nb] < lo[i]; a dynamic row
    (i >= ns) when one of its bounds is finite. Returns the count (also in n_sel[0]).

    (Not 20 arguments: numba 0.68's dispatcher keeps about 200 bytes per call of a function
    with exactly 20, measured.)
    """
    reach_hi, reach_lo = reach[0], reach[1]
    nv = P.shape[0]
    for i in range(nv):
        for j in range(nv):
            H[i, j] = P[i, j]
        H[i, i] += reg
    nc = u.shape[0]
    n = 0
    for i in range(nb):
        sel_new[n] = i
        n += 1
    for i in range(nb, ns):
        if reach_hi[i - nb] > u[i] or reach_lo[i - nb] < lo[i]:
            sel_new[n] = i
            n += 1
    for i in range(ns, nc):
        if u[i] < np.inf or lo[i] > -np.inf:
            sel_new[n] = i
            n += 1
    n_old = n_sel[0]
    changed = n != n_old
    if not changed:
        for k in range(n):
            if sel_new[k] != sel[k]:
                changed = True
                break
    if changed:                      # multipliers follow their rows (0 for rows coming in)
        lam_full[:] = 0.0
        for k in range(n_old):
            lam_full[sel[k]] = lam[k]
        for k in range(n):
            sel[k] = sel_new[k]
            lam[k] = lam_full[sel_new[k]]
        n_sel[0] = n
    for k in range(n):
        row = sel[k]
        bu[k] = u[row]
        bl[k] = lo[row]
        sense[k] = DAQP_EQUALITY if row >= ns and u[row] - lo[row] < EQUALITY_GAP else 0
    if changed:                      # new rows in new places: copy them all
        for k in range(nb, n):
            row = sel[k]
            for j in range(A.shape[1]):
                Ag[k - nb, j] = A[row, j]
    elif update_a:                   # the static rows' values never change: the others only
        for k in range(nb, n):
            row = sel[k]
            if row >= ns:
                for j in range(A.shape[1]):
                    Ag[k - nb, j] = A[row, j]
    return n


def make_backend(data: QPData, settings: SolverConfig):
    """Make the back end named by settings.backend."""
    if settings.backend == 'osqp':
        return OsqpBackend(data, settings)
    if settings.backend == 'daqp':
        return DaqpBackend(data, settings)
    raise ConfigError(f'solver.backend must be osqp or daqp, got {settings.backend!r}')
