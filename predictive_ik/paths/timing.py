"""The nominal timing law (27): fraction of the path covered at nominal time sigma."""
from typing import Optional

import numpy as np

from predictive_ik.paths.geometric import Scratch
from predictive_ik.paths.validation import check_positive


class TimingLaw:
    """Quintic timing law (27) of duration T = T_tot [s].

    With tau = sigma / T clamped to [0, 1]:

        eta(sigma)        = 6 tau^5 - 15 tau^4 + 10 tau^3                [-]
        d eta / d sigma   = 30 tau^2 (1 - tau)^2 / T                     [1/s]
        d2 eta / d sigma2 = 60 tau (1 - tau) (1 - 2 tau) / T^2           [1/s^2]

    so eta = 0 before 0 and 1 after T, with zero derivatives outside [0, T] (and at its ends).
    The peak rate is 15 / (8 T) at sigma = T / 2.

    Args:
        t_tot: nominal duration T_tot > 0 [s].
    """

    def __init__(self, t_tot: float):
        self._T = check_positive(t_tot, 't_tot')
        self._inv_T = 1.0 / self._T
        self._scratch = Scratch()

    @property
    def t_tot(self) -> float:
        """T_tot [s]."""
        return self._T

    @property
    def max_deta(self) -> float:
        """Maximum d eta / d sigma = 15 / (8 T) [1/s]."""
        return 15.0 / (8.0 * self._T)

    def _tau(self, sigma) -> np.ndarray:
        return np.clip(np.asarray(sigma, dtype=float) * self._inv_T, 0.0, 1.0)

    @staticmethod
    def _out(value: np.ndarray, sigma):
        return float(value) if np.ndim(sigma) == 0 else value

    def eta(self, sigma):
        """Return eta [-] at sigma [s].

        A float for a scalar sigma, else an array of sigma's shape.
        """
        tau = self._tau(sigma)
        return self._out(tau ** 3 * (10.0 + tau * (-15.0 + 6.0 * tau)), sigma)

    def deta(self, sigma):
        """Return d eta / d sigma [1/s]."""
        tau = self._tau(sigma)
        return self._out(30.0 * self._inv_T * (tau * (1.0 - tau)) ** 2, sigma)

    def ddeta(self, sigma):
        """d^2 eta / d sigma^2 [1/s^2]."""
        tau = self._tau(sigma)
        return self._out(60.0 * self._inv_T ** 2 * tau * (1.0 - tau) * (1.0 - 2.0 * tau), sigma)

    def evaluate_into(self, sigmas: np.ndarray, out_eta: np.ndarray,
                      out_deta: Optional[np.ndarray] = None,
                      out_ddeta: Optional[np.ndarray] = None) -> None:
        """eta, d eta/d sigma, d^2 eta/d sigma^2 at ``sigmas`` [s], into arrays of its shape.

        ``sigmas`` is (k,) or (k, w) (the trajectory passes (k, 3), each column the same).
        Allocation-free (work arrays are reused); ``out_deta`` / ``out_ddeta`` may be None.
        """
        k = sigmas.shape[0]
        w = sigmas.shape[1] if sigmas.ndim == 2 else 0
        tau, a, b = self._scratch.memo(('w%d' % w), k, self._views_1 if w == 0 else
                                       self._views_3 if w == 3 else self._views_w(w))
        np.multiply(sigmas, self._inv_T, out=tau)
        np.maximum(tau, 0.0, out=tau)
        np.minimum(tau, 1.0, out=tau)
        # eta = tau^3 (10 + tau (6 tau - 15))
        np.multiply(tau, 6.0, out=a)
        a -= 15.0
        a *= tau
        a += 10.0
        np.multiply(tau, tau, out=out_eta)
        out_eta *= tau
        out_eta *= a
        if out_deta is not None or out_ddeta is not None:
            np.subtract(1.0, tau, out=b)          # 1 - tau
            np.multiply(tau, b, out=a)            # tau (1 - tau)
            if out_ddeta is not None:
                np.multiply(tau, -2.0, out=out_ddeta)
                out_ddeta += 1.0
                out_ddeta *= a
                out_ddeta *= 60.0 * self._inv_T ** 2
            if out_deta is not None:
                np.multiply(a, a, out=out_deta)
                out_deta *= 30.0 * self._inv_T

    def _views_w(self, w: int):
        sc = self._scratch
        return lambda k: (sc.get('tau', k, w), sc.get('a', k, w), sc.get('b', k, w))

    def _views_1(self, k: int) -> tuple:
        return self._views_w(0)(k)

    def _views_3(self, k: int) -> tuple:
        return self._views_w(3)(k)

    def __repr__(self) -> str:
        return f'TimingLaw(t_tot={self._T!r})'
