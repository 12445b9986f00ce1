"""Base class of the geometric paths p(l), parameterised by arc length l in [0, L] [m].

A geometric path is the spatial part of the task of Section IV; the timing law (27) turns it into
the trajectory x(sigma) = p(L eta(sigma)) (see :mod:`predictive_ik.paths.trajectory`).
Every path gives, at arc length l:

- the point p(l) [m],
- the unit tangent p'(l) = dp/dl [-],
- the curvature vector p''(l) = d^2p/dl^2 [1/m] (normal to the tangent, norm = curvature).

Arc lengths outside [0, L] are clamped to the nearest end.

Besides arc length, each path has a *native* parameter u (the circle: l itself, the sine: the
fraction of the chord, the spline: chord length) in which it can be evaluated cheaply; the
closest-point search (:mod:`predictive_ik.paths.distance`) minimises in u, so that it never has
to invert the arc-length map.
"""
import abc
from functools import cached_property
from typing import Dict, Optional, Tuple

import numpy as np


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


# Largest query size whose work views are memoised (the hot path evaluates p <= 8 instants).
MEMO_MAX_K = 16
# Paper, Section IV: "each path parameter perturbed by a uniform random number in
# [-0.05, 0.05] m".
PERTURBATION_AMPLITUDE = 0.05  # [m]


class Scratch:
    """Work arrays reused across calls (grown on demand), so that hot paths do not allocate.

    Not thread-safe: an object owning a ``Scratch`` must be used by one thread at a time.
    """

    def __init__(self, capacity: int = 8):
        self._capacity = int(capacity)
        self._buffers: Dict[Tuple[str, int], np.ndarray] = {}
        self._memo: Dict[Tuple[str, int], tuple] = {}

    def __getstate__(self) -> dict:
        """Pickle as empty: the work arrays are rebuilt on demand.

        A path sent to another process then does not carry the buffers of its last large
        evaluation (X1's trajectory and table: 2.6 MB pickled with them, 1.4 MB without).
        """
        return {'_capacity': 8, '_buffers': {}, '_memo': {}}

    def get(self, name: str, k: int, width: int = 0, dtype=float) -> np.ndarray:
        """Return a view of shape (k,) (``width`` 0) or (k, width) of the work array ``name``."""
        key = (name, width)
        buf = self._buffers.get(key)
        if buf is None or buf.shape[0] < k:
            self._capacity = max(self._capacity, k) if buf is None else max(
                2 * self._capacity, k)
            shape = (self._capacity,) if width == 0 else (self._capacity, width)
            buf = np.zeros(shape, dtype=dtype)
            self._buffers[key] = buf
        return buf[:k]

    def memo(self, tag: str, k: int, build):
        """Return the tuple ``build(k)`` of work views, built once per (tag, k) and then reused.

        Saves the per-view look-ups on the hot path; views stay valid when buffers grow
        (they keep the old buffers alive), so each tuple is consistent in itself. Only small
        k (the hot path's few instants) are memoised, so memory stays bounded.
        """
        if k > MEMO_MAX_K:
            return build(k)
        key = (tag, k)
        views = self._memo.get(key)
        if views is None:
            views = build(k)
            self._memo[key] = views
        return views

    def tile(self, name: str, k: int, row: np.ndarray) -> np.ndarray:
        """Return a (k, len(row)) view of a constant array whose every row is ``row``.

        Lets hot paths combine per-row data with a constant vector through same-shape
        operations: numpy allocates iterator buffers for broadcast operands.
        """
        key = ('tile:' + name, row.shape[0])
        buf = self._buffers.get(key)
        if buf is None or buf.shape[0] < k:
            self._capacity = max(self._capacity, k) if buf is None else max(
                2 * self._capacity, k)
            buf = np.tile(row, (self._capacity, 1))
            self._buffers[key] = buf
        return buf[:k]


class GeometricPath(abc.ABC):
    """A C^2 curve in R^3 parameterised by its arc length l in [0, L] [m]."""

    # ------------------------------------------------------------------ to implement
    @property
    @abc.abstractmethod
    def length(self) -> float:
        """Total arc length L [m]."""

    @abc.abstractmethod
    def evaluate_into(self, ells: np.ndarray, out_p: np.ndarray,
                      out_t: Optional[np.ndarray] = None,
                      out_k: Optional[np.ndarray] = None) -> None:
        """Write p(l), p'(l), p''(l) at the arc lengths ``ells`` (k,) [m] into (k, 3) arrays.

        Arc lengths are clamped to [0, L]. ``out_t`` / ``out_k`` may be None (not computed).
        """

    def evaluate_tiled(self, ell3: np.ndarray, out_p: np.ndarray,
                       out_t: Optional[np.ndarray] = None,
                       out_k: Optional[np.ndarray] = None) -> None:
        """As :meth:`evaluate_into`, with the arc lengths repeated in the 3 columns of ``ell3``.

        The trajectory's hot path calls this form, so that closed-form paths can work with
        same-shape (k, 3) operations only (no numpy broadcast buffers). Default: evaluate at
        the first column.
        """
        self.evaluate_into(ell3[:, 0], out_p, out_t, out_k)

    @abc.abstractmethod
    def perturbed(self, rng: np.random.Generator,
                  amplitude: float = PERTURBATION_AMPLITUDE) -> 'GeometricPath':
        """Return a copy with every metric parameter shifted by U(-amplitude, amplitude) [m]."""

    @abc.abstractmethod
    def parameters(self) -> dict:
        """Return the constructor arguments (plain floats/lists).

        ``type(self)(**parameters())`` rebuilds the path.
        """

    # ------------------------------------------------------------------ native parameter
    def native_range(self) -> Tuple[float, float]:
        """Range [u0, u1] of the native parameter (default: arc length itself)."""
        return 0.0, self.length

    def native_evaluate(self, u: np.ndarray, out_p: np.ndarray,
                        out_d1: Optional[np.ndarray] = None,
                        out_d2: Optional[np.ndarray] = None) -> None:
        """p(u), dp/du, d^2p/du^2 at native parameters ``u`` (k,), into (k, 3) arrays."""
        self.evaluate_into(u, out_p, out_d1, out_d2)

    def native_of_ell(self, ells: np.ndarray) -> np.ndarray:
        """Native parameter at the arc lengths ``ells`` [m] (default: identity)."""
        return np.clip(np.asarray(ells, dtype=float), 0.0, self.length)

    def ell_of_native(self, u: np.ndarray) -> np.ndarray:
        """Arc length [m] at the native parameters ``u`` (default: identity)."""
        return np.clip(np.asarray(u, dtype=float), 0.0, self.length)

    def exact_distance(self, X: np.ndarray) -> Optional[np.ndarray]:
        """Closed-form distance [m] of the points X (N, 3) to the path, or None if not known."""
        return None

    # ------------------------------------------------------------------ conveniences
    def _eval(self, ells, which: int) -> np.ndarray:
        ells = np.atleast_1d(np.asarray(ells, dtype=float))
        if ells.ndim != 1:
            ells = ells.reshape(-1)
        k = ells.shape[0]
        p = np.empty((k, 3))
        t = np.empty((k, 3)) if which >= 1 else None
        kv = np.empty((k, 3)) if which >= 2 else None
        self.evaluate_into(ells, p, t, kv)
        return (p, t, kv)[which]

    def points(self, ells) -> np.ndarray:
        """Points p(l) (k, 3) [m] at the arc lengths ``ells`` (k,) [m]."""
        return self._eval(ells, 0)

    def tangents(self, ells) -> np.ndarray:
        """Return unit tangents dp/dl (k, 3) at the arc lengths ``ells`` (k,) [m]."""
        return self._eval(ells, 1)

    def curvature_vectors(self, ells) -> np.ndarray:
        """Curvature vectors d^2p/dl^2 (k, 3) [1/m] at the arc lengths ``ells`` (k,) [m]."""
        return self._eval(ells, 2)

    def point(self, ell: float) -> np.ndarray:
        """Point p(l) (3,) [m] at arc length ``ell`` [m]."""
        return self.points([ell])[0]

    def tangent(self, ell: float) -> np.ndarray:
        """Return the unit tangent dp/dl (3,) at arc length ``ell`` [m]."""
        return self.tangents([ell])[0]

    def curvature_vector(self, ell: float) -> np.ndarray:
        """Curvature vector d^2p/dl^2 (3,) [1/m] at arc length ``ell`` [m]."""
        return self.curvature_vectors([ell])[0]

    @cached_property
    def start(self) -> np.ndarray:
        """First point p(0) (3,) [m], read-only (a path does not change; computed once)."""
        return _frozen(self.point(0.0))

    @cached_property
    def end(self) -> np.ndarray:
        """Last point p(L) (3,) [m], read-only (computed once)."""
        return _frozen(self.point(self.length))

    def __repr__(self) -> str:
        args = ', '.join(f'{k}={v!r}' for k, v in self.parameters().items())
        return f'{type(self).__name__}({args})'
