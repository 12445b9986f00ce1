"""The straight segment as a GeometricPath (approach segments, two-point paths)."""
import math

import numpy as np

from predictive_ik.errors import InputError
from predictive_ik.paths.geometric import GeometricPath, PERTURBATION_AMPLITUDE


class LinePath(GeometricPath):
    """The straight segment p(l) = a + l (b - a) / |b - a|, l in [0, |b - a|] [m]."""

    def __init__(self, start, end):
        self._a = np.array(start, dtype=float).reshape(3)
        self._b = np.array(end, dtype=float).reshape(3)
        d = self._b - self._a
        self._L = float(np.linalg.norm(d))
        if not (math.isfinite(self._L) and self._L > 0.0):
            raise InputError(f'LinePath needs two distinct finite points, got {start!r}, {end!r}')
        self._t = d / self._L

    @property
    def length(self) -> float:
        return self._L

    def evaluate_into(self, ells, out_p, out_t=None, out_k=None) -> None:
        ell = np.clip(ells, 0.0, self._L)
        np.multiply(ell[:, None], self._t, out=out_p)
        out_p += self._a
        if out_t is not None:
            out_t[:] = self._t
        if out_k is not None:
            out_k[:] = 0.0

    def perturbed(self, rng: np.random.Generator,
                  amplitude: float = PERTURBATION_AMPLITUDE) -> 'LinePath':
        return LinePath(self._a + rng.uniform(-amplitude, amplitude, 3),
                        self._b + rng.uniform(-amplitude, amplitude, 3))

    def parameters(self) -> dict:
        return {'start': self._a.tolist(), 'end': self._b.tolist()}

    def exact_distance(self, X) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        ell = np.clip((X - self._a) @ self._t, 0.0, self._L)
        return np.linalg.norm(X - self._a - ell[:, None] * self._t, axis=1)
