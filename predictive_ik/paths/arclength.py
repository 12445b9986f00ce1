"""Arc-length re-parameterisation of curves given in another parameter u.

A curve c(u), u in [u0, u1], with speed |c'(u)| > 0 has the arc length
l(u) = integral_{u0}^{u} |c'(v)| dv. At construction the range of u is cut into small segments
(aligned with the curve's own break points, e.g. spline knots) and l is tabulated at the segment
ends by 8-point Gauss-Legendre quadrature per segment (exact to rounding for these smooth,
short segments). The inverse u(l) is then evaluated as

1. a quintic Hermite interpolant of the table in l, using the exact derivatives
   du/dl = 1 / |c'| and d^2u/dl^2 = -(c'.c'') / |c'|^4 at the nodes, then
2. if needed, Newton steps on l(u) - l = 0, where l(u) = l_i + Gauss-Legendre integral over
   [u_i, u]. The number of steps (0 for X1/X2 and smooth splines) is chosen at construction:
   the fewest for which the inversion error |l(u(l)) - l| at every segment midpoint is below
   ``INVERSION_TOLERANCE``,

so that u(l) inverts l(u) to rounding. The point p(l) = c(u(l)) lies exactly on the curve and
the derivatives come from the chain rule:

    p'(l) = c' / |c'|,        p''(l) = (c'' - (c''.t) t) / |c'|^2,   t = p'(l).

Evaluation allocates a few small temporaries of the size of the query (searchsorted indices,
k x 8 quadrature nodes); it does not grow with the table.
"""
import abc
from typing import Optional, Sequence, Tuple

import numpy as np

from predictive_ik.errors import InputError
from predictive_ik.paths.geometric import GeometricPath

# Gauss-Legendre order per table segment; with segments far shorter than the curvature radius
# the quadrature error is at rounding level.
GAUSS_ORDER = 8
_GL_X, _GL_W = np.polynomial.legendre.leggauss(GAUSS_ORDER)
_GL_T = 0.5 * (_GL_X + 1.0)   # nodes mapped to [0, 1]
_GL_HW = 0.5 * _GL_W           # weights for [0, 1]
# Accepted inversion error |l(u(l)) - l| at the segment midpoints [m]; the quintic Hermite
# guess alone reaches ~1e-15 m on X1, X2 and their perturbations.
INVERSION_TOLERANCE = 1e-12
# At most this many Newton steps are added to reach it.
MAX_NEWTON_STEPS = 3


class ArcLengthPath(GeometricPath):
    """A path defined by a curve c(u) and re-parameterised by arc length through a table.

    Subclasses implement :meth:`native_evaluate` and call :meth:`_build_table` at the end of
    their constructor.
    """

    @abc.abstractmethod
    def native_evaluate(self, u: np.ndarray, out_p: np.ndarray,
                        out_d1: Optional[np.ndarray] = None,
                        out_d2: Optional[np.ndarray] = None) -> None:
        """c(u), c'(u), c''(u) at native parameters ``u`` (k,), into (k, 3) arrays."""

    # ------------------------------------------------------------------ table
    def _build_table(self, breaks: Sequence[float], segments_per_interval: int) -> None:
        """Tabulate l(u) on ``segments_per_interval`` equal segments between the breaks."""
        breaks = np.asarray(breaks, dtype=float)
        n = int(segments_per_interval)
        frac = np.linspace(0.0, 1.0, n + 1)[:-1]
        u = (breaks[:-1, None] + np.diff(breaks)[:, None] * frac[None, :]).reshape(-1)
        u = np.append(u, breaks[-1])
        h = np.diff(u)
        nodes = (u[:-1, None] + h[:, None] * _GL_T[None, :]).reshape(-1)
        speed = self._speed(nodes).reshape(-1, GAUSS_ORDER)
        seg_len = h * (speed @ _GL_HW)
        ell = np.concatenate(([0.0], np.cumsum(seg_len)))
        p = np.empty((u.size, 3))
        d1 = np.empty((u.size, 3))
        d2 = np.empty((u.size, 3))
        self.native_evaluate(u, p, d1, d2)
        s = np.linalg.norm(d1, axis=1)
        if np.any(s <= 0.0) or not np.all(np.isfinite(ell)):
            raise InputError(f'{type(self).__name__}: the curve speed |dc/du| must be > 0 '
                             f'everywhere, got min {s.min():.3g}')
        self._tab_u = u
        self._tab_ell = ell
        self._tab_du = 1.0 / s                                   # du/dl
        self._tab_ddu = -np.einsum('ij,ij->i', d1, d2) / s ** 4  # d^2u/dl^2
        self._tab_h = np.diff(ell)
        self._length = float(ell[-1])
        for a in (self._tab_u, self._tab_ell, self._tab_du, self._tab_ddu, self._tab_h):
            a.setflags(write=False)
        mid = 0.5 * (ell[:-1] + ell[1:])
        self._newton_steps = 0
        while True:
            err = np.max(np.abs(self.ell_of_native(self.native_of_ell(mid)) - mid))
            if err <= INVERSION_TOLERANCE or self._newton_steps >= MAX_NEWTON_STEPS:
                break
            self._newton_steps += 1
        self._inversion_error = float(err)

    def _speed(self, u: np.ndarray) -> np.ndarray:
        p = np.empty((u.size, 3))
        d1 = np.empty((u.size, 3))
        self.native_evaluate(u, p, d1)
        return np.linalg.norm(d1, axis=1)

    @property
    def length(self) -> float:
        """Total arc length L [m] (from the table)."""
        return self._length

    @property
    def inversion_error(self) -> float:
        """Largest |l(u(l)) - l| [m] found at the segment midpoints at construction."""
        return self._inversion_error

    @property
    def newton_steps(self) -> int:
        """Newton steps applied after the Hermite guess (chosen at construction)."""
        return self._newton_steps

    @property
    def table_size(self) -> int:
        """Number of table segments."""
        return self._tab_h.size

    def native_range(self) -> Tuple[float, float]:
        return float(self._tab_u[0]), float(self._tab_u[-1])

    # ------------------------------------------------------------------ l <-> u
    def ell_of_native(self, u) -> np.ndarray:
        """l(u) [m] = l_i + Gauss-Legendre integral of |c'| over [u_i, u]."""
        u = np.clip(np.asarray(u, dtype=float).reshape(-1), self._tab_u[0], self._tab_u[-1])
        i = np.clip(np.searchsorted(self._tab_u, u, side='right') - 1, 0, self.table_size - 1)
        return self._ell_from_segment(u, i)

    def _ell_from_segment(self, u: np.ndarray, i: np.ndarray) -> np.ndarray:
        u_i = self._tab_u[i]
        du = u - u_i
        nodes = u_i[:, None] + du[:, None] * _GL_T[None, :]
        speed = self._speed(nodes.reshape(-1)).reshape(-1, GAUSS_ORDER)
        return self._tab_ell[i] + du * (speed @ _GL_HW)

    def native_of_ell(self, ells) -> np.ndarray:
        """u(l): quintic Hermite guess from the table, then Newton on l(u) = l."""
        ells = np.clip(np.asarray(ells, dtype=float).reshape(-1), 0.0, self._length)
        i = np.clip(np.searchsorted(self._tab_ell, ells, side='right') - 1,
                    0, self.table_size - 1)
        h = self._tab_h[i]
        t = (ells - self._tab_ell[i]) / h
        t2 = t * t
        t3 = t2 * t
        t4 = t3 * t
        t5 = t4 * t
        j = i + 1
        u = ((1.0 - 10.0 * t3 + 15.0 * t4 - 6.0 * t5) * self._tab_u[i]
             + h * (t - 6.0 * t3 + 8.0 * t4 - 3.0 * t5) * self._tab_du[i]
             + h * h * 0.5 * (t2 - 3.0 * t3 + 3.0 * t4 - t5) * self._tab_ddu[i]
             + (10.0 * t3 - 15.0 * t4 + 6.0 * t5) * self._tab_u[j]
             + h * (-4.0 * t3 + 7.0 * t4 - 3.0 * t5) * self._tab_du[j]
             + h * h * 0.5 * (t3 - 2.0 * t4 + t5) * self._tab_ddu[j])
        lo = self._tab_u[i]
        hi = self._tab_u[j]
        for _ in range(self._newton_steps):
            np.clip(u, lo, hi, out=u)
            u -= (self._ell_from_segment(u, i) - ells) / self._speed(u)
        np.clip(u, lo, hi, out=u)
        return u

    # ------------------------------------------------------------------ evaluation
    def evaluate_into(self, ells, out_p, out_t=None, out_k=None) -> None:
        """p, p', p'' by the chain rule at u(l) (see the module docstring)."""
        u = self.native_of_ell(ells)
        k = u.shape[0]
        d1 = out_t if out_t is not None else np.empty((k, 3))
        if out_k is None:
            self.native_evaluate(u, out_p, d1)
        else:
            self.native_evaluate(u, out_p, d1, out_k)
        speed = np.sqrt(np.einsum('ij,ij->i', d1, d1))
        d1 /= speed[:, None]
        if out_k is not None:
            proj = np.einsum('ij,ij->i', out_k, d1)
            out_k -= proj[:, None] * d1
            out_k /= (speed * speed)[:, None]
