"""Exactness check of a QP solution: re-solve the KKT system on its active set.

For minimise 1/2 x'Px + q'x s.t. l <= Ax <= u, a point x is optimal if, with the active rows
A_a (a'x = l or a'x = u), the KKT system
    [P  A_a'] [x*]   [-q ]
    [A_a  0 ] [lam] = [b_a]
gives x* = x, x* feasible, and lam >= 0 on upper-active rows, lam <= 0 on lower-active rows.
It is the "direct KKT solve" the tests compare a solver's applied move against.
"""
from typing import NamedTuple

import numpy as np
from scipy.optimize import nnls


class Certificate(NamedTuple):
    """x_kkt: the KKT solution; feasible / dual_ok: its checks; max_step: |x_kkt - x|_inf."""

    x_kkt: np.ndarray
    feasible: bool
    dual_ok: bool
    max_step: float

    @property
    def ok(self) -> bool:
        """Both checks hold."""
        return self.feasible and self.dual_ok


def kkt_certificate(P, q, A, l, u, x, active_tol=1e-7, feas_tol=1e-6,  # noqa: E741
                    dual_tol=1e-4):
    """Re-solve the QP exactly on the active set of x (dense; tests and benchmarks only)."""
    P = np.triu(P) + np.triu(P, 1).T
    ax = A @ x
    up = np.isfinite(u) & (np.abs(ax - u) <= active_tol * (1.0 + np.abs(u)))
    lo = np.isfinite(l) & (np.abs(ax - l) <= active_tol * (1.0 + np.abs(l))) & ~up
    rows = np.flatnonzero(up | lo)
    Aa = A[rows]
    ba = np.where(up[rows], u[rows], l[rows])
    nv, na = P.shape[0], rows.size
    K = np.zeros((nv + na, nv + na))
    K[:nv, :nv] = P
    K[:nv, nv:] = Aa.T
    K[nv:, :nv] = Aa
    rhs = np.concatenate([-q, ba])
    sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    xk, lam = sol[:nv], sol[nv:]
    axk = A @ xk
    finite_u = np.where(np.isfinite(u), u, 0.0)
    finite_l = np.where(np.isfinite(l), l, 0.0)
    scale = 1.0 + np.abs(finite_u) + np.abs(finite_l)
    feasible = bool(np.all(axk <= u + feas_tol * scale) and np.all(axk >= l - feas_tol * scale))
    lam_scale = dual_tol * (1.0 + np.abs(lam).max(initial=0.0))
    eq = up[rows] & (np.abs(u[rows] - l[rows]) <= active_tol)
    dual_ok = bool(np.all(lam[up[rows] & ~eq] >= -lam_scale) and
                   np.all(lam[lo[rows]] <= lam_scale))
    if not dual_ok and na:
        dual_ok = _signed_multipliers(P @ xk + q, Aa, up[rows], eq, lam_scale)
    return Certificate(xk, feasible, dual_ok, float(np.max(np.abs(xk - x))))


def _signed_multipliers(grad, Aa, upper, eq, tol) -> bool:
    """Return whether A_a' lam = -grad has a solution of the right signs (dependent rows).

    With dependent rows (e.g. s_i <= 1 and s_i - s_1 <= 0 at s = 1) the least-squares
    multipliers may split a positive one into parts of both signs; a non-negative least
    squares over the rows taken with their sign (both signs for equalities) decides.
    """
    sign = np.where(upper, 1.0, -1.0)
    cols = np.hstack([Aa.T * sign, -Aa[eq].T])
    _, resid = nnls(cols, -grad)
    return bool(resid <= tol * (1.0 + np.linalg.norm(grad)))
