"""P-PI controller alone on decoupled double integrators (M = I, h = 0), exact discretisation."""
import numpy as np
import pytest
from scipy import signal

from predictive_ik.errors import ConfigError, InputError
from predictive_ik.sim.controller import min_inertia_ratio, ppi_gains, PPIController

DT = 1e-3
F_OUT, F_IN = 4.0, 11.0
T_OUT, T_IN = 1.0 / (2 * np.pi * F_OUT), 1.0 / (2 * np.pi * F_IN)   # 39.8 ms, 14.5 ms


def run(ctrl, q_ref, qd_ref, steps, blocked=0, true_inertia=1.0):
    """Double integrators qdd = tau (unit inertia), integrated exactly over each period.

    For the first ``blocked`` periods the joints are held at rest (as against an obstacle).
    """
    n = ctrl.n
    q, qd = np.zeros(n), np.zeros(n)
    eye, zero = np.eye(n), np.zeros(n)
    qs, qds, taus = [], [], []
    for k in range(steps):
        tau = ctrl.compute(q, qd, q_ref, qd_ref, zero, eye, zero).copy()
        if k >= blocked:
            acc = tau / true_inertia
            q = q + qd * DT + 0.5 * acc * DT ** 2
            qd = qd + acc * DT
        qs.append(q)
        qds.append(qd)
        taus.append(tau)
    return np.array(qs), np.array(qds), np.array(taus)


def naive_peak(tau_max, target, steps, blocked=0):
    """Peak position of the same law with a plain integrator (no anti-windup)."""
    g = ppi_gains(F_OUT, F_IN)
    x, v, integral, peak = 0.0, 0.0, 0.0, 0.0
    for k in range(steps):
        ev = g.kp * (target - x) - v
        integral += ev * DT
        u = float(np.clip(g.kv * ev + g.ki * integral, -tau_max, tau_max))
        if k >= blocked:
            x, v = x + v * DT + 0.5 * u * DT ** 2, v + u * DT
        peak = max(peak, x)
    return peak


def t63(t, y, final):
    return t[np.argmax(y >= 0.632 * final)]


def test_gains_from_bandwidths():
    g = ppi_gains(F_OUT, F_IN)
    assert g.kp == pytest.approx(2 * np.pi * 4.0)
    assert g.kv == pytest.approx(2 * np.pi * 11.0)
    assert g.ki == pytest.approx(g.kv ** 2 / 4.0)
    # velocity loop s^2 + Kv s + Ki: double pole at -Kv/2 (critically damped)
    np.testing.assert_allclose(np.roots([1.0, g.kv, g.ki]), [-g.kv / 2] * 2, rtol=1e-6)
    # open-loop |L_v(j w)| = |Kv j w + Ki| / w^2 crosses 1 within 5 % of w_i
    w = np.linspace(1.0, 200.0, 200001)
    lv = np.abs(g.kv * 1j * w + g.ki) / w ** 2
    assert w[np.argmax(lv < 1.0)] == pytest.approx(2 * np.pi * F_IN, rel=0.05)
    # cascade polynomial s^3 + Kv s^2 + (Ki + Kv Kp) s + Ki Kp is Hurwitz
    assert np.all(np.roots([1.0, g.kv, g.ki + g.kv * g.kp, g.ki * g.kp]).real < 0.0)


def test_position_step_matches_outer_bandwidth_and_continuous_model():
    ctrl = PPIController(1, DT, F_OUT, F_IN, [1e6])
    steps = 600
    q, _, _ = run(ctrl, np.array([1.0]), np.zeros(1), steps)
    t = DT * np.arange(1, steps + 1)
    rise = t63(t, q[:, 0], 1.0)
    assert abs(rise - T_OUT) < 0.3 * T_OUT      # measured about 41 ms
    assert q[:, 0].max() < 1.02                 # no overshoot to speak of
    assert abs(q[-1, 0] - 1.0) < 1e-3
    g = ctrl.gains
    _, y = signal.step(([g.kv * g.kp, g.ki * g.kp],
                        [1.0, g.kv, g.ki + g.kv * g.kp, g.ki * g.kp]), T=np.r_[0.0, t])
    assert np.abs(q[:, 0] - y[1:]).max() < 0.02  # sampled loop = continuous design


def test_velocity_step_matches_inner_bandwidth():
    ctrl = PPIController(1, DT, 0.0, F_IN, [1e6])     # position loop open
    assert ctrl.gains.kp == 0.0
    steps = 300
    _, qd, _ = run(ctrl, np.zeros(1), np.array([1.0]), steps)
    t = DT * np.arange(1, steps + 1)
    rise = t63(t, qd[:, 0], 1.0)
    assert abs(rise - T_IN) < 0.3 * T_IN        # measured about 12.5 ms
    assert qd[:, 0].max() < 1.2                 # PI zero: about 13.5 % overshoot
    assert abs(qd[-1, 0] - 1.0) < 1e-3


def test_anti_windup_after_long_saturation():
    """Joint held for 1 s against a 0.05 rad step: the torque sits at its limit all along."""
    tau_max, target, steps, blocked = 20.0, 0.05, 3000, 1000
    ctrl = PPIController(1, DT, F_OUT, F_IN, [tau_max])
    q, _, tau = run(ctrl, np.array([target]), np.zeros(1), steps, blocked=blocked)
    assert np.abs(tau).max() <= tau_max
    assert np.all(tau[:blocked, 0] == tau_max)            # saturated for the whole second
    assert abs(ctrl.integral[0]) < 1e-2                    # (naive: 1.26 rad)
    free, _, _ = run(PPIController(1, DT, F_OUT, F_IN, [tau_max]), np.array([target]),
                     np.zeros(1), steps - blocked)
    # after release it moves as if it had never been held
    np.testing.assert_allclose(q[blocked:, 0], free[:, 0], atol=1e-9)
    assert q[:, 0].max() - target < 0.02 * target
    assert abs(q[-1, 0] - target) < 1e-4
    # a plain integrator winds up: the overshoot is tens of times the step
    assert naive_peak(tau_max, target, steps, blocked) - target > 20.0 * target


def test_saturated_step_stays_within_limits_and_settles():
    tau_max, steps = 20.0, 4000                # [N m] on unit inertia: demands up to 1737
    ctrl = PPIController(1, DT, F_OUT, F_IN, [tau_max])
    q, _, tau = run(ctrl, np.array([1.0]), np.zeros(1), steps)
    assert np.abs(tau).max() <= tau_max         # never beyond the limit
    assert np.sum(np.abs(tau[:, 0]) == tau_max) > 300
    overshoot = q[:, 0].max() - 1.0
    # the overshoot left (about 0.6 rad) is the braking distance of a linear cascade under an
    # acceleration limit, not windup: a plain integrator overshoots by about 2.9 rad
    assert overshoot < 0.8
    assert naive_peak(tau_max, 1.0, steps) - 1.0 > 3.0 * overshoot
    assert abs(q[-1, 0] - 1.0) < 1e-3


def test_compute_reuses_buffers_and_matches_formula():
    rng = np.random.default_rng(3)
    n = 4
    ctrl = PPIController(n, DT, F_OUT, F_IN, np.full(n, 1e9))
    a = rng.standard_normal((n, n))
    inertia = a @ a.T + n * np.eye(n)
    q, qd, qr, qdr, qddr, h = rng.standard_normal((6, n))
    out = np.empty(n)
    tau = ctrl.compute(q, qd, qr, qdr, qddr, inertia, h, out=out)
    assert tau is out
    g = ctrl.gains
    ev = qdr + g.kp * (qr - q) - qd
    np.testing.assert_allclose(ctrl.integral, ev * DT)
    expected = inertia @ (g.kv * ev + g.ki * ev * DT + qddr) + h
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    assert ctrl.compute(q, qd, qr, qdr, qddr, inertia, h) is ctrl.compute(
        q, qd, qr, qdr, qddr, inertia, h)
    ctrl.reset()
    assert np.all(ctrl.integral == 0.0)


def test_bad_arguments_are_named():
    with pytest.raises(ConfigError, match='tau_max'):
        PPIController(2, DT, F_OUT, F_IN, [1.0])
    with pytest.raises(ConfigError, match=r'tau_max\[1\]'):
        PPIController(2, DT, F_OUT, F_IN, [1.0, -1.0])
    with pytest.raises(ConfigError, match='dt'):
        PPIController(2, 0.0, F_OUT, F_IN, [1.0, 1.0])
    with pytest.raises(ConfigError, match='inner_bandwidth_hz'):
        ppi_gains(4.0, 0.0)
    ctrl = PPIController(2, DT, F_OUT, F_IN, [1.0, 1.0])
    with pytest.raises(InputError, match='qd_ref'):
        ctrl.check_inputs(np.zeros(2), np.zeros(2), np.zeros(2), [0.0, np.nan], np.zeros(2))
    with pytest.raises(InputError, match='q_ref'):
        ctrl.check_inputs(np.zeros(2), np.zeros(2), np.zeros(3), np.zeros(2), np.zeros(2))


@pytest.mark.parametrize('factor, stable', [(0.8, False), (1.25, True)])
def test_inertia_underestimation_margin(factor, stable):
    """Controller inertia 1, true inertia 1/k: stable iff k > Ki Kp / (Kv (Ki + Kv Kp))."""
    k_crit = min_inertia_ratio(ppi_gains(F_OUT, F_IN))
    assert k_crit == pytest.approx(0.148, abs=1e-3)
    k = factor * k_crit
    ctrl = PPIController(1, DT, F_OUT, F_IN, [1e9])
    q, _, _ = run(ctrl, np.array([0.01]), np.zeros(1), 6000, true_inertia=1.0 / k)
    late, early = np.abs(q[-1000:, 0] - 0.01).max(), np.abs(q[1000:2000, 0] - 0.01).max()
    assert (late < 0.5 * early) == stable
