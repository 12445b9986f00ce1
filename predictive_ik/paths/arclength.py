"""Arc-length re-parameterisation of curves given in another parameter u.

A curve c(u), u in [u0, u1], with speed |c'(u)| > 0 has the arc length
l(u) = integral_{u0}^{u} |c'(v)| dv. At construction:

1. the range of u is cut into small segments (aligned with the curve's own break points, e.g.
   spline knots) and l is tabulated at the segment ends by 8-point Gauss-Legendre quadrature
   per segment (exact to rounding for these smooth, short segments);
2. that table is inverted at equally spaced arc lengths l_j = j h (quintic Hermite guess from
   the exact derivatives du/dl = 1 / |c'| and d^2u/dl^2 = -(c'.c'') / |c'|^4, then Newton on
   l(u) = l_j with l(u) = l_i + Gauss-Legendre integral over [u_i, u]);
3. each interval [l_j, l_j+1] gets the quintic Hermite polynomial of u in l through the values
   and first two derivatives at its ends.

u(l) is then that polynomial (index floor(l / h), Horner evaluation: no search, no
allocation), followed by Newton steps only if needed: their number (0 for X1, X2, their
perturbations and smooth splines) is the fewest for which |l(u(l)) - l| at every interval
midpoint is below ``INVERSION_TOLERANCE``. So u(l) inverts l(u) to rounding, the point
p(l) = c(u(l)) lies exactly on the curve and the derivatives follow from the chain rule:

    p'(l) = c' / |c'|,        p''(l) = (c'' - (c''.t) t) / |c'|^2,   t = p'(l).

The generic :meth:`ArcLengthPath.evaluate_into` allocates a few temporaries of the size of the
query; :class:`~predictive_ik.paths.sine.SinePath` overrides it allocation-free.
"""
import abc
from typing import Optional, Sequence, Tuple

import numpy as np

from predictive_ik.errors import InputError
from predictive_ik.paths.geometric import GeometricPath, Scratch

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
# Longest table segment [m] (u table and uniform-l table): far below the curvature radii of
# X2 (about 8 mm) and of reasonable point paths, so no Newton step is needed at run time.
MAX_SEGMENT_LENGTH = 2.5e-4
# Samples per break interval of the polyline that estimates its length.
_PROBE_SAMPLES = 64
# Newton steps used when building the uniform-l table from the u table.
_BUILD_NEWTON_STEPS = 2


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
    def _build_table(self, breaks: Sequence[float], min_segments_per_interval: int) -> None:
        """Tabulate l(u) on equal segments between the breaks.

        Each break interval gets at least ``min_segments_per_interval`` segments, and enough
        for segments of at most ``MAX_SEGMENT_LENGTH`` (from a polyline length estimate).
        """
        breaks = np.asarray(breaks, dtype=float)
        probe = np.linspace(0.0, 1.0, _PROBE_SAMPLES + 1)
        pieces = []
        for a, b in zip(breaks[:-1], breaks[1:]):
            pu = a + (b - a) * probe
            pp = np.empty((pu.size, 3))
            self.native_evaluate(pu, pp)
            est = float(np.sum(np.linalg.norm(np.diff(pp, axis=0), axis=1)))
            n = max(int(min_segments_per_interval), int(np.ceil(est / MAX_SEGMENT_LENGTH)))
            pieces.append(a + (b - a) * np.linspace(0.0, 1.0, n + 1)[:-1])
        u = np.append(np.concatenate(pieces), breaks[-1])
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
        self._scratch = Scratch()
        # Uniform-l table: u, du/dl, d^2u/dl^2 at l_j = j h, then per-interval coefficients.
        n = max(self._tab_h.size, int(np.ceil(self._length / MAX_SEGMENT_LENGTH)))
        ell_j = np.linspace(0.0, self._length, n + 1)
        u_j = self._invert_u_table(ell_j, _BUILD_NEWTON_STEPS)
        p = np.empty((n + 1, 3))
        d1 = np.empty((n + 1, 3))
        d2 = np.empty((n + 1, 3))
        self.native_evaluate(u_j, p, d1, d2)
        s = np.linalg.norm(d1, axis=1)
        h = self._length / n
        m = h / s                                              # h du/dl
        q = -h * h * np.einsum('ij,ij->i', d1, d2) / s ** 4   # h^2 d^2u/dl^2
        du = np.diff(u_j)
        m0, m1, q0, q1 = m[:-1], m[1:], q[:-1], q[1:]
        coef = np.empty((6, n))
        coef[0] = u_j[:-1]
        coef[1] = m0
        coef[2] = 0.5 * q0
        coef[3] = 10.0 * du - 6.0 * m0 - 4.0 * m1 - 1.5 * q0 + 0.5 * q1
        coef[4] = -15.0 * du + 8.0 * m0 + 7.0 * m1 + 1.5 * q0 - q1
        coef[5] = 6.0 * du - 3.0 * m0 - 3.0 * m1 - 0.5 * q0 + 0.5 * q1
        self._coef = np.ascontiguousarray(coef.T)              # (n, 6), row per interval
        self._coef.setflags(write=False)
        self._n_ell = n
        self._inv_h_ell = n / self._length
        self._u_lo, self._u_hi = float(u[0]), float(u[-1])
        mid = ell_j[:-1] + 0.5 * h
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

    def _invert_u_table(self, ells: np.ndarray, newton_steps: int) -> np.ndarray:
        """u(l) from the u table: quintic Hermite guess, then Newton (construction only)."""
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
        return self._newton(u, ells, newton_steps)

    def _newton(self, u: np.ndarray, ells: np.ndarray, steps: int) -> np.ndarray:
        """Newton steps u <- u - (l(u) - l) / |c'(u)|, kept within the u range."""
        for _ in range(steps):
            np.clip(u, self._tab_u[0], self._tab_u[-1], out=u)
            u -= (self.ell_of_native(u) - ells) / self._speed(u)
        np.clip(u, self._tab_u[0], self._tab_u[-1], out=u)
        return u

    def native_of_ell_into(self, ells: np.ndarray, out_u: np.ndarray) -> None:
        """u(l) at the arc lengths ``ells`` (k,) [m] (clamped to [0, L]) into ``out_u`` (k,).

        Allocation-free when no Newton step is needed (see the module docstring).
        """
        f, idx, cf, c0, c1, c2, c3, c4, c5 = self._scratch.memo(
            'inverse', ells.shape[0], self._inverse_views)
        np.multiply(ells, self._inv_h_ell, out=f)
        np.maximum(f, 0.0, out=f)
        np.minimum(f, float(self._n_ell), out=f)
        np.floor(f, out=out_u)
        np.minimum(out_u, float(self._n_ell - 1), out=out_u)
        np.copyto(idx, out_u, casting='unsafe')
        f -= out_u                                   # local t in [0, 1]
        # out must be contiguous and mode not 'raise', or numpy buffers the output.
        np.take(self._coef, idx, axis=0, out=cf, mode='clip')
        np.multiply(c5, f, out=out_u)
        out_u += c4
        out_u *= f
        out_u += c3
        out_u *= f
        out_u += c2
        out_u *= f
        out_u += c1
        out_u *= f
        out_u += c0
        if self._newton_steps:
            out_u[...] = self._newton(out_u.copy(), np.clip(ells, 0.0, self._length),
                                      self._newton_steps)
        else:
            np.maximum(out_u, self._u_lo, out=out_u)
            np.minimum(out_u, self._u_hi, out=out_u)

    def _inverse_views(self, k: int) -> tuple:
        sc = self._scratch
        cf = sc.get('coef', k, 6)
        return (sc.get('f', k), sc.get('idx', k, dtype=np.intp), cf) + tuple(cf.T)

    def native_of_ell(self, ells) -> np.ndarray:
        """u(l) (see :meth:`native_of_ell_into`), as a new array."""
        ells = np.ascontiguousarray(np.asarray(ells, dtype=float).reshape(-1))
        out = np.empty_like(ells)
        self.native_of_ell_into(ells, out)
        return out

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
