"""A QP with a fixed sparsity pattern and its back ends (OSQP sparse, DAQP dense).

    minimise 1/2 x' P x + q' x   subject to   l <= A x <= u

The problem owner writes dense ``P`` (symmetric), ``q``, ``A``, ``l``, ``u`` in place; the
structural non-zeros are fixed at construction by boolean masks, so a back end only gathers
values through precomputed index maps (``np.take(..., out=)``) and never rebuilds structure.
"""
import time
from typing import NamedTuple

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
    them as bounds, the remaining rows as general constraints.
    The dense arrays are filled in place from the shared QPData.
    """

    #: DAQP's exit flags that mean a solution (1 optimal, 2 soft optimal).
    _OK = (1, 2)
    #: Finite stand-in for an infinite bound.
    _INF = 1e20

    def __init__(self, data: QPData, settings: SolverConfig):
        import daqp
        self._daqp = daqp
        self.data = data
        self.settings = settings
        nb = data.n_bounds
        if not np.array_equal(data.A[:nb], np.eye(data.nv)[:nb]):
            raise ConfigError('DAQP back end: the first n_bounds rows of A must be the identity')
        self._nb = nb
        self._bu = np.empty(data.nc)
        self._bl = np.empty(data.nc)
        self._sense = np.zeros(data.nc, dtype=np.int32)
        self._H = np.empty((data.nv, data.nv))
        self._Ag = np.ascontiguousarray(data.A[nb:])
        self._iu = np.triu_indices(data.nv, 1)
        self._eq = np.zeros(data.nc, dtype=bool)
        self._gap = np.zeros(data.nc)
        #: added to P's diagonal: 0 for a definite P, > 0 for the singular levels of (20)
        self.regularisation = 0.0
        self._lam_prev = None

    def _fill(self, equalities: bool) -> None:
        d = self.data
        self._H[:] = d.P                              # P is kept symmetric by its owner
        np.minimum(d.u, self._INF, out=self._bu)
        np.maximum(d.l, -self._INF, out=self._bl)
        self._sense.fill(0)
        if equalities:                                # lock rows of (20): l = u
            np.subtract(self._bu, self._bl, out=self._gap)
            np.less(self._gap, 1e-12, out=self._eq)
            self._sense[self._eq] = 5

    def solve(self, x_out: np.ndarray, update_a: bool = True) -> QPResult:
        """Solve the current values of data; the solution is written into x_out.

        update_a=False promises that A did not change and holds no equality rows (the weighted
        form). The stateless call is used: daqp.Model keeps the arrays given at set-up and
        rescales them in place, so in-place updates went wrong (bounds ignored, daqp 0.11);
        with fresh copies it was right but no faster (185 against 170 us, measured).
        """
        t0 = time.perf_counter()
        self._fill(update_a)
        if update_a:
            self._Ag[:] = self.data.A[self._nb:]
        if self.regularisation > 0.0:
            self._H.flat[::self.data.nv + 1] += self.regularisation
        warm = {} if self._lam_prev is None else {'dual_start': self._lam_prev}
        x, _, flag, info = self._daqp.solve(self._H, self.data.q, self._Ag, self._bu, self._bl,
                                            self._sense, iter_limit=2000, primal_tol=1e-9,
                                            **warm)
        ok = flag in self._OK and np.all(np.isfinite(x))
        if ok:
            x_out[:] = x
            self._lam_prev = info['lam'] if isinstance(info, dict) and 'lam' in info else None
        iters = int(info.get('iterations', 0)) if isinstance(info, dict) else 0
        return QPResult(bool(ok), f'daqp:{flag}', iters, time.perf_counter() - t0)


def make_backend(data: QPData, settings: SolverConfig):
    """Make the back end named by settings.backend."""
    if settings.backend == 'osqp':
        return OsqpBackend(data, settings)
    if settings.backend == 'daqp':
        return DaqpBackend(data, settings)
    raise ConfigError(f'solver.backend must be osqp or daqp, got {settings.backend!r}')
