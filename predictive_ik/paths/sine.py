"""Sinusoidal path (the paper's X2) about a straight chord, re-parameterised by arc length."""
import math

import numpy as np

from predictive_ik.errors import InputError
from predictive_ik.paths.arclength import ArcLengthPath
from predictive_ik.paths.geometric import PERTURBATION_AMPLITUDE
from predictive_ik.paths.validation import check_positive, check_real, check_unit, check_vector

# Table segments over u in [0, 1]: 8192 segments keep each segment far shorter than the
# smallest curvature radius of X2 and its perturbations (about 8 mm), see arclength.py.
SINE_TABLE_SEGMENTS = 8192
# Smallest |sin| of the angle between the lateral direction and the chord.
_MIN_LATERAL_SIN = 1e-6
# Default lateral direction: world z (X2 oscillates in z).
DEFAULT_LATERAL = (0.0, 0.0, 1.0)


class SinePath(ArcLengthPath):
    """Sinusoid riding on the chord from ``start`` S to ``end`` E.

    With u in [0, 1] the fraction of the chord, D = E - S and w the unit lateral direction,

        c(u) = S + u D + A sin(phi + 2 pi n u) w,

    with amplitude A [m], n cycles over the chord and phase phi [rad] at the start. The path
    starts at S and ends at E when sin(phi) = 0 and 2 n is an integer (X2); otherwise it starts
    and ends A sin(.) w away from them (``start`` / ``end`` always return the true ends).

    X2 (paper: z = 1.2 + 0.2 sin(4 pi - 8 pi x), y = 0.1, from x = 0.5 to x = 0): S =
    (0.5, 0.1, 1.2), E = (0, 0.1, 1.2), A = 0.2, w = +z, n = 2, phi = 0. Indeed x = 0.5 - 0.5 u
    gives 4 pi - 8 pi x = 4 pi u. The paper's spatial frequency 8 pi rad/m and phase 4 pi map to
    n = 8 pi |x_e - x_s| / (2 pi) and phi = 4 pi - 8 pi x_s.

    Parameters in metres, perturbed by :meth:`perturbed`: the coordinates of S and E (these carry
    the paper's z offset 1.2 = S_z = E_z and plane y = 0.1 = S_y = E_y) and A. The cycles and the
    phase are angles/counts, not lengths, and stay as they are, as does w.

    Args:
        start: chord start S (3,) [m].
        end: chord end E (3,) [m], != S.
        amplitude: A [m] (any finite value; 0 gives the straight chord).
        cycles: n > 0, number of sine periods over the chord [-].
        phase: phi [rad].
        lateral: direction w of the oscillation (3,), not parallel to the chord (normalised).
    """

    def __init__(self, start, end, amplitude, cycles, phase: float = 0.0,
                 lateral=DEFAULT_LATERAL):
        self._S = check_vector(start, 'start')
        self._E = check_vector(end, 'end')
        self._A = check_real(amplitude, 'amplitude')
        self._n = check_positive(cycles, 'cycles')
        self._phi = check_real(phase, 'phase')
        self._w = check_unit(lateral, 'lateral')
        self._D = self._E - self._S
        chord = float(np.linalg.norm(self._D))
        if chord <= 0.0:
            raise InputError(f'end must differ from start, got start={self._S.tolist()} '
                             f'end={self._E.tolist()}')
        sin_angle = np.linalg.norm(np.cross(self._D / chord, self._w))
        if sin_angle < _MIN_LATERAL_SIN:
            raise InputError(f'lateral must not be parallel to end - start, got {lateral!r}')
        self._omega = 2.0 * math.pi * self._n            # [rad] per unit u
        self._Aw = self._A * self._w
        self._Aw1 = self._A * self._omega * self._w
        self._Aw2 = -self._A * self._omega ** 2 * self._w
        self._basis = np.vstack((self._S, self._D, self._w))   # rows S, D, w
        self._DD = float(self._D @ self._D)
        self._Dw = float(self._D @ self._w)
        for a in (self._D, self._Aw, self._Aw1, self._Aw2, self._basis):
            a.setflags(write=False)
        self._build_table([0.0, 1.0], SINE_TABLE_SEGMENTS)

    def native_evaluate(self, u, out_p, out_d1=None, out_d2=None) -> None:
        """c(u) = S + u D + A sin(phi + w u) w and its u-derivatives (closed form)."""
        arg = self._omega * u + self._phi
        s = np.sin(arg)
        np.multiply(u[:, None], self._D, out=out_p)
        out_p += s[:, None] * self._Aw
        out_p += self._S
        if out_d1 is not None:
            np.multiply(np.cos(arg)[:, None], self._Aw1, out=out_d1)
            out_d1 += self._D
        if out_d2 is not None:
            np.multiply(s[:, None], self._Aw2, out=out_d2)

    def evaluate_into(self, ells, out_p, out_t=None, out_k=None) -> None:
        """Closed-form chain rule, allocation-free (work arrays are reused).

        With a = phi + 2 pi n u, q = A 2 pi n cos(a), r = -A (2 pi n)^2 sin(a) and the speed
        s = |c'| = sqrt(|D|^2 + 2 (D.w) q + q^2), every output is a combination of S, D, w:

            p   = S + u D + A sin(a) w
            p'  = (D + q w) / s
            p'' = (r / s^2) (w - g (D + q w) / s^2),    g = D.w + q,

        evaluated as one (k, 3) x (3, 3) product each.
        """
        u, arg, sn, C, C0, C1, C2, q, inv_s, a, b = self._scratch.memo(
            'eval', ells.shape[0], self._eval_views)
        self.native_of_ell_into(ells, u)
        np.multiply(u, self._omega, out=arg)
        arg += self._phi
        np.sin(arg, out=sn)
        C0.fill(1.0)
        C1[...] = u
        np.multiply(sn, self._A, out=C2)
        np.matmul(C, self._basis, out=out_p)
        if out_t is None and out_k is None:
            return
        np.cos(arg, out=q)
        q *= self._A * self._omega
        np.add(q, 2.0 * self._Dw, out=inv_s)
        inv_s *= q
        inv_s += self._DD
        np.sqrt(inv_s, out=inv_s)
        np.divide(1.0, inv_s, out=inv_s)
        C0.fill(0.0)
        if out_t is not None:
            C1[...] = inv_s
            np.multiply(q, inv_s, out=C2)
            np.matmul(C, self._basis, out=out_t)
        if out_k is not None:
            np.multiply(inv_s, inv_s, out=b)                  # 1 / s^2
            np.multiply(sn, -self._A * self._omega ** 2, out=a)
            a *= b                                            # r / s^2
            np.add(q, self._Dw, out=arg)                      # g
            b *= arg                                          # g / s^2
            np.multiply(a, b, out=C1)
            np.negative(C1, out=C1)                           # -a b (D)
            np.multiply(b, q, out=C2)
            np.subtract(1.0, C2, out=C2)
            C2 *= a                                           # a (1 - b q) (w)
            np.matmul(C, self._basis, out=out_k)

    def _eval_views(self, k: int) -> tuple:
        sc = self._scratch
        C = sc.get('C', k, 3)
        return (sc.get('u', k), sc.get('arg', k), sc.get('sin', k), C, C[:, 0], C[:, 1],
                C[:, 2], sc.get('q', k), sc.get('inv_s', k), sc.get('a', k), sc.get('b', k))

    def parameters(self) -> dict:
        return {'start': self._S.tolist(), 'end': self._E.tolist(), 'amplitude': self._A,
                'cycles': self._n, 'phase': self._phi, 'lateral': self._w.tolist()}

    def perturbed(self, rng: np.random.Generator,
                  amplitude: float = PERTURBATION_AMPLITUDE) -> 'SinePath':
        """S (3), E (3) and A each shifted by U(-a, a) [m], drawn in that order."""
        amplitude = check_positive(amplitude, 'amplitude')
        delta = rng.uniform(-amplitude, amplitude, size=7)
        return SinePath(self._S + delta[0:3], self._E + delta[3:6], self._A + delta[6],
                        self._n, self._phi, self._w)

    @property
    def chord_start(self) -> np.ndarray:
        """S (3,) [m]."""
        return self._S

    @property
    def chord_end(self) -> np.ndarray:
        """E (3,) [m]."""
        return self._E

    @property
    def amplitude(self) -> float:
        """A [m]."""
        return self._A

    @property
    def cycles(self) -> float:
        """Number of cycles n [-]."""
        return self._n

    @property
    def phase(self) -> float:
        """Phase phi [rad]."""
        return self._phi

    @property
    def lateral(self) -> np.ndarray:
        """Unit lateral direction w (3,)."""
        return self._w
