"""Cascade P-PI joint torque loop with inertia-matrix decoupling (paper, Section IV).

Per joint, with ``e = q_ref - q``::

    qd_cmd = qd_ref + Kp e                                  (outer P, position)
    e_v    = qd_cmd - qd
    a      = Kv e_v + Ki integral(e_v dt)                   (inner PI, velocity)
    tau    = sat(M(q) (a + qdd_ref) + h(q, qd), tau_max)    (decoupling + bias)

``M`` is the joint-space inertia matrix and ``h = C(q, qd) qd + g(q)`` the bias force (MuJoCo
``qfrc_bias``). With an exact model every joint becomes the double integrator ``qdd = a +
qdd_ref`` and the gains follow from the two bandwidths (see :func:`ppi_gains`).

Gain derivation (``w_o = 2 pi f_outer``, ``w_i = 2 pi f_inner`` [rad/s])::

    Kp = w_o,    Kv = w_i,    Ki = w_i^2 / 4

* Velocity loop ``L_v(s) = (Kv s + Ki) / s^2``: closed-loop poles of ``s^2 + Kv s + Ki =
  (s + w_i/2)^2`` (critically damped); ``|L_v(j w)| = 1`` at ``w = 1.03 w_i``, so the open-loop
  crossover is the inner bandwidth. Step of qd_cmd: 63 % after 12.5 ms for 11 Hz
  (``1/w_i`` = 14.5 ms), 13.5 % overshoot caused by the PI zero at ``-w_i/4``.
* Position loop, characteristic polynomial ``s^3 + Kv s^2 + (Ki + Kv Kp) s + Ki Kp``; for 4/11 Hz
  its roots are ``-13.9`` and ``-27.6 +- 37.4j`` [1/s]; a position step reaches 63 % after
  40.9 ms (``1/w_o`` = 39.8 ms) without overshoot.

Anti-windup by conditional integration (clamping): joint ``i`` does not integrate on a period
if its torque was clamped on the previous period and ``e_v[i]`` has the sign of that clamping
(integrating would push it further out). The test is per joint: it takes the sign of
``e_v[i]`` as the sign of its effect on ``tau[i]`` (``M_ii > 0``) and ignores the coupling
through the off-diagonal terms of ``M``.

A zero outer bandwidth opens the position loop (``Kp = 0``): pure velocity control, used to
identify the inner loop.

``qd_limit`` (None by default) clamps ``qd_cmd`` to ``+-qd_limit`` [rad/s], as a drive's speed
limit does: without it a position error e asks for ``Kp e`` more speed (a robot 0.2 rad behind
its reference after a stall of the simulation was measured at 6 times its speed limit).
"""
from typing import NamedTuple, Optional

import numpy as np

from predictive_ik.errors import ConfigError, InputError

# Ki = Kv^2 / INTEGRAL_RATIO puts the velocity-loop poles at a double root -Kv/2 (derivation
# in the module docstring).
INTEGRAL_RATIO = 4.0


class PPIGains(NamedTuple):
    """Gains of the cascade.

    Attributes:
        kp: position gain [1/s].
        kv: velocity proportional gain [1/s].
        ki: velocity integral gain [1/s^2].
    """

    kp: float
    kv: float
    ki: float


def ppi_gains(outer_bandwidth_hz: float, inner_bandwidth_hz: float) -> PPIGains:
    """Gains from bandwidths: ``Kp = 2 pi f_o``, ``Kv = 2 pi f_i``, ``Ki = Kv^2 / 4``.

    Args:
        outer_bandwidth_hz: position-loop bandwidth f_o [Hz], >= 0 (0 opens the loop).
        inner_bandwidth_hz: velocity-loop bandwidth f_i [Hz], > 0.

    Returns:
        The gains [1/s, 1/s, 1/s^2].
    """
    if not (np.isfinite(outer_bandwidth_hz) and outer_bandwidth_hz >= 0.0):
        raise ConfigError(f'outer_bandwidth_hz must be >= 0, got {outer_bandwidth_hz!r}')
    if not (np.isfinite(inner_bandwidth_hz) and inner_bandwidth_hz > 0.0):
        raise ConfigError(f'inner_bandwidth_hz must be > 0, got {inner_bandwidth_hz!r}')
    kv = 2.0 * np.pi * float(inner_bandwidth_hz)
    return PPIGains(kp=2.0 * np.pi * float(outer_bandwidth_hz), kv=kv,
                    ki=kv * kv / INTEGRAL_RATIO)


def min_inertia_ratio(gains: PPIGains) -> float:
    """Smallest ``k = M_ctrl / M_true`` (per decoupled joint) for which the cascade is stable.

    A controller inertia ``k`` times the true one scales the whole loop gain by ``k``:
    ``s^3 + k Kv s^2 + k (Ki + Kv Kp) s + k Ki Kp``. Routh-Hurwitz (``a2 a1 > a0``) gives
    ``k > Ki Kp / (Kv (Ki + Kv Kp))``: 0.148 for 4/11 Hz. An unknown payload lowers ``k`` most
    on the wrist joints (small link inertia, long lever), which bounds the payload the loop
    tolerates; over-estimated inertia (``k > 1``) is harmless in continuous time.

    Args:
        gains: the cascade's gains.

    Returns:
        The critical ratio [-] (0 if the position loop is open).
    """
    kp, kv, ki = gains
    return ki * kp / (kv * (ki + kv * kp))


class PPIController:
    """P-PI torque controller of ``n`` joints with inertia decoupling and anti-windup.

    Allocation-free :meth:`compute`: all intermediate vectors are preallocated.

    Args:
        n: number of joints.
        dt: control period [s] (integration step of the PI).
        outer_bandwidth_hz: position-loop bandwidth [Hz] (0: velocity control only).
        inner_bandwidth_hz: velocity-loop bandwidth [Hz].
        tau_max: symmetric torque limits [N m], ``n`` positive values.
    """

    def __init__(self, n: int, dt: float, outer_bandwidth_hz: float,
                 inner_bandwidth_hz: float, tau_max):
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ConfigError(f'n must be an integer >= 1, got {n!r}')
        if not (np.isfinite(dt) and dt > 0.0):
            raise ConfigError(f'dt must be > 0, got {dt!r}')
        tau_max = np.array(tau_max, dtype=float).reshape(-1)
        if tau_max.size != n:
            raise ConfigError(f'tau_max must have {n} entries, got {tau_max.size}')
        bad = np.flatnonzero(~(tau_max > 0.0) | ~np.isfinite(tau_max))
        if bad.size:
            raise ConfigError(f'tau_max[{bad[0]}] must be > 0, got {tau_max[bad[0]]}')
        self.n = int(n)
        self.dt = float(dt)
        self.gains = ppi_gains(outer_bandwidth_hz, inner_bandwidth_hz)
        tau_max.setflags(write=False)
        self.tau_max = tau_max
        self._neg_tau_max = -tau_max
        self._integral = np.zeros(n)      # integral of e_v [rad]
        self._ev = np.empty(n)            # velocity error [rad/s]
        self._acc = np.empty(n)           # a + qdd_ref [rad/s^2]
        self._tmp = np.empty(n)           # scratch
        self._tau_raw = np.zeros(n)       # unsaturated torque [N m]
        self._tau = np.zeros(n)           # applied torque [N m]
        self._sat_dir = np.zeros(n)       # tau_raw - tau: sign = clamped side, 0 = not clamped
        self._freeze = np.zeros(n, dtype=bool)
        #: clamp of qd_cmd [rad/s], (n,) or None (module doc)
        self.qd_limit = None

    @property
    def integral(self) -> np.ndarray:
        """Integral of the velocity error [rad] (read-only view)."""
        v = self._integral.view()
        v.setflags(write=False)
        return v

    @property
    def saturated(self) -> np.ndarray:
        """Joints whose torque was clamped on the last :meth:`compute` (a new bool array)."""
        return self._sat_dir != 0.0

    @property
    def frozen(self) -> np.ndarray:
        """Joints whose integrator was held on the last :meth:`compute` (a new bool array)."""
        return self._freeze.copy()

    @property
    def tau(self) -> np.ndarray:
        """Torque of the last :meth:`compute` [N m] (read-only view)."""
        v = self._tau.view()
        v.setflags(write=False)
        return v

    def reset(self) -> None:
        """Zero the integrator and the last torque."""
        self._integral.fill(0.0)
        self._tau.fill(0.0)
        self._tau_raw.fill(0.0)
        self._sat_dir.fill(0.0)
        self._freeze.fill(False)

    def compute(self, q, qd, q_ref, qd_ref, qdd_ref, inertia, bias,
                out: Optional[np.ndarray] = None) -> np.ndarray:
        """One control period: the saturated torque, and the integrator update.

        Args:
            q: measured position [rad], (n,).
            qd: measured velocity [rad/s], (n,).
            q_ref: reference position [rad], (n,).
            qd_ref: reference velocity [rad/s], (n,).
            qdd_ref: reference acceleration [rad/s^2], (n,).
            inertia: the controller's inertia matrix M(q) [kg m^2], (n, n), C-contiguous.
            bias: the controller's bias force h(q, qd) [N m], (n,).
            out: optional (n,) array that receives the torque.

        Returns:
            ``tau`` [N m] (``out`` if given, else an internal buffer overwritten next call).
        """
        kp, kv, ki = self.gains
        ev, acc, tmp, tau = self._ev, self._acc, self._tmp, self._tau
        # e_v = qd_ref + Kp (q_ref - q) - qd
        np.subtract(q_ref, q, out=ev)
        ev *= kp
        ev += qd_ref
        if self.qd_limit is not None:
            np.clip(ev, -self.qd_limit, self.qd_limit, out=ev)
        ev -= qd
        # clamping: no integration where the last torque was clamped (sat_dir != 0) and e_v
        # pushes further in the same direction
        np.multiply(self._sat_dir, ev, out=tmp)
        np.greater(tmp, 0.0, out=self._freeze)
        np.multiply(ev, self.dt, out=tmp)
        np.copyto(tmp, 0.0, where=self._freeze)
        self._integral += tmp
        # a + qdd_ref = Kv e_v + Ki int(e_v) + qdd_ref;  tau = M (a + qdd_ref) + h
        np.multiply(self._integral, ki, out=acc)
        acc += qdd_ref
        np.multiply(ev, kv, out=tmp)
        acc += tmp
        np.dot(inertia, acc, out=self._tau_raw)
        self._tau_raw += bias
        np.minimum(self._tau_raw, self.tau_max, out=tau)
        np.maximum(tau, self._neg_tau_max, out=tau)
        np.subtract(self._tau_raw, tau, out=self._sat_dir)
        if out is None:
            return tau
        np.copyto(out, tau)
        return out

    def check_inputs(self, q, qd, q_ref, qd_ref, qdd_ref) -> None:
        """Validate shapes and finiteness (not called on the hot path).

        Raises:
            InputError: naming the first bad argument.
        """
        for name, v in (('q', q), ('qd', qd), ('q_ref', q_ref), ('qd_ref', qd_ref),
                        ('qdd_ref', qdd_ref)):
            a = np.asarray(v, dtype=float)
            if a.shape != (self.n,):
                raise InputError(f'{name} must have shape ({self.n},), got {a.shape}')
            if not np.all(np.isfinite(a)):
                raise InputError(f'{name} must be finite, got {a!r}')
