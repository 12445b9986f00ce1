"""Prediction horizon: instants (16) and predictive matrices L_d, F_d of (14).

Every joint is an r-th order integrator whose input u = q^(r) is held constant between control
instants: u_1 on [0, t_1), u_2 on [t_1, t_2), ..., u_c from t_{c-1} on. All joints share the same
scalar matrices, so the full matrices of (14) are ``kron(Ls[d], I_n)`` and ``kron(Fs[d], I_n)``
with the joint-major state z of (15) reordered instant-major; the core keeps the scalar ones.
"""
from dataclasses import dataclass
from math import factorial

import numpy as np

from predictive_ik.errors import ConfigError


def parabolic_instants(p: int, horizon: float, period: float) -> np.ndarray:
    """Prediction (= control) instants tau_i of (16) [s].

    tau_i = a i^2 - 2 a i + (a + T),  a = (tau_p - T) / (p - 1)^2,  i = 1..p,
    so tau_1 = T and tau_p = horizon. p = 1 gives (T,).
    """
    if p < 1:
        raise ConfigError(f'ik.instants must be >= 1, got {p!r}')
    if p == 1:
        return np.array([period])
    a = (horizon - period) / (p - 1) ** 2
    i = np.arange(1, p + 1, dtype=float)
    return a * i ** 2 - 2.0 * a * i + (a + period)


def transition(h: float, r: int):
    """Exact step of an r-th order integrator over h [s] with constant input u.

    Returns (Phi, Gamma): w(t + h) = Phi w(t) + Gamma u, w = (q, q', ..., q^(r-1)),
    Phi[d, k] = h^(k-d) / (k-d)! for k >= d, Gamma[d] = h^(r-d) / (r-d)!.
    """
    phi = np.zeros((r, r))
    for d in range(r):
        for k in range(d, r):
            phi[d, k] = h ** (k - d) / factorial(k - d)
    gamma = np.array([h ** (r - d) / factorial(r - d) for d in range(r)])
    return phi, gamma


@dataclass(frozen=True)
class Horizon:
    """Scalar predictive matrices of (14): q^(d)(tau_i) = Ls[d] z + Fs[d] u for one joint.

    Attributes:
        order: r, the order of the integrators.
        tau: prediction instants (p,) [s].
        tbar: control instants (c,) [s]; the last move is held past tbar[-1].
        Ls: (r, p, r) free response; Ls[d, i, k] multiplies z^(k)(t0).
        Fs: (r, p, c) forced response; Fs[d, i, j] multiplies u_j.
    """

    order: int
    tau: np.ndarray
    tbar: np.ndarray
    Ls: np.ndarray
    Fs: np.ndarray

    @property
    def p(self) -> int:
        """Number of prediction instants."""
        return self.tau.size

    @property
    def c(self) -> int:
        """Number of control moves."""
        return self.tbar.size

    def full_L(self, d: int, n: int) -> np.ndarray:
        """L_d of (14) for n joints, rows instant-major (i, joint), columns joint-major (15)."""
        # column index of z in (15) is joint * r + k
        out = np.zeros((self.p * n, n * self.order))
        for i in range(self.p):
            for k in range(self.order):
                out[i * n:(i + 1) * n, k::self.order] = self.Ls[d, i, k] * np.eye(n)
        return out

    def full_F(self, d: int, n: int) -> np.ndarray:
        """F_d of (14) for n joints: kron(Fs[d], I_n), u stacked instant-major."""
        return np.kron(self.Fs[d], np.eye(n))


def make_horizon(order: int, tau, tbar=None) -> Horizon:
    """Build the predictive matrices for instants tau and control instants tbar (default tau)."""
    tau = np.asarray(tau, dtype=float)
    tbar = tau.copy() if tbar is None else np.asarray(tbar, dtype=float)
    if order not in (1, 2, 3):
        raise ConfigError(f'ik.order must be 1, 2 or 3, got {order!r}')
    for name, t in (('tau', tau), ('tbar', tbar)):
        if t.ndim != 1 or t.size == 0 or t[0] <= 0.0 or np.any(np.diff(t) <= 0.0):
            raise ConfigError(f'{name} must be positive and increasing, got {t.tolist()}')
    r, p, c = order, tau.size, tbar.size
    Ls = np.zeros((r, p, r))
    Fs = np.zeros((r, p, c))
    starts = np.concatenate(([0.0], tbar[:-1]))
    ends = np.concatenate((tbar[:-1], [np.inf]))
    for i, t in enumerate(tau):
        m = np.zeros((r, r + c))
        m[:, :r] = np.eye(r)
        for j in range(c):
            if t <= starts[j]:
                break
            h = min(ends[j], t) - starts[j]
            phi, gamma = transition(h, r)
            m = phi @ m
            m[:, r + j] += gamma
        Ls[:, i, :] = m[:, :r]
        Fs[:, i, :] = m[:, r:]
    for a in (tau, tbar, Ls, Fs):
        a.setflags(write=False)
    return Horizon(order=r, tau=tau, tbar=tbar, Ls=Ls, Fs=Fs)


class Integrator:
    """Exact one-period step of n r-th order integrators, in place: z <- Phi z + Gamma u."""

    def __init__(self, order: int, period: float):
        self.order = order
        self.period = period
        phi, gamma = transition(period, order)
        #: Phi' (r, r) and Gamma (r,): z_next = z Phi' + u Gamma'
        self.phi_t = np.ascontiguousarray(phi.T)
        self.gamma = gamma
        self._tmp = None

    def step(self, z: np.ndarray, u: np.ndarray) -> None:
        """Advance z (n, r) by one period with input u (n,), in place."""
        if self._tmp is None or self._tmp.shape != z.shape:
            self._tmp = np.empty_like(z)
        np.matmul(z, self.phi_t, out=self._tmp)
        np.multiply.outer(u, self.gamma, out=z)
        z += self._tmp
