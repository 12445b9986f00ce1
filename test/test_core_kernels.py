"""The compiled kernels of the 1 ms path against plain numpy.

The residual rows and the bounds are checked against brute-force prediction in test_core_qp.py.
"""
import dataclasses

import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.core import kernels
from predictive_ik.core.horizon import Integrator, make_horizon, parabolic_instants
from predictive_ik.core.limits import JointLimits

CFG = load_config()
LIMITS = JointLimits.from_config(CFG.robot)
N = CFG.robot.n


def test_predict_configurations_equals_numpy():
    rng = np.random.default_rng(1)
    h = make_horizon(2, parabolic_instants(3, 0.1, 1e-3))
    z, plan, prev = rng.normal(size=(N, 2)), rng.normal(size=(3, N)), rng.normal(size=(3, N))
    Q = np.zeros((4, N))
    half_F0 = np.ascontiguousarray(0.5 * h.Fs[0])
    kernels.predict_configurations(np.ascontiguousarray(h.Ls[0]), z, half_F0, plan, prev, Q)
    np.testing.assert_allclose(Q[0], z[:, 0])
    np.testing.assert_allclose(Q[1:], h.Ls[0] @ z.T + half_F0 @ (plan + prev), atol=1e-14)


def test_weighted_cost_equals_numpy():
    rng = np.random.default_rng(2)
    R, b, w = rng.normal(size=(40, 12)), rng.normal(size=40), rng.uniform(0.0, 10.0, 40)
    n_varying = 15
    const = R[n_varying:]
    P_const = const.T @ (const * w[n_varying:, None])
    P, q = np.zeros((12, 12)), np.zeros(12)
    kernels.weighted_cost(R, b, w, n_varying, P_const, P, q)
    np.testing.assert_allclose(P, R.T @ (R * w[:, None]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(q, -R.T @ (w * b), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(P, P.T)


def test_elbow_rate_is_the_scaled_path_speed_over_length():
    rng = np.random.default_rng(3)
    xd, s = rng.normal(size=(4, 3)), rng.uniform(0.0, 1.0, 3)
    out = np.zeros(3)
    kernels.elbow_rate(xd, s, 0.25, out)
    np.testing.assert_allclose(out, np.linalg.norm(xd[1:], axis=1) * 0.25 * s, rtol=1e-14)


def _braking_speed(e, J, qdd_max, gain):
    """Brute force: the pseudo-inverse capability along e, then K |e| or the braking curve."""
    w = np.linalg.pinv(J) @ (e / np.linalg.norm(e))
    acc = np.min(qdd_max / np.abs(w))
    e0 = acc / gain ** 2
    norm = np.linalg.norm(e)
    return gain * norm if norm <= e0 else np.sqrt(2.0 * acc * (norm - 0.5 * e0))


def test_braking_correction_is_linear_then_on_the_braking_curve():
    rng = np.random.default_rng(4)
    J, qdd_max, gain = rng.normal(size=(3, N)), CFG.robot.qdd_max, 200.0
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    for size in (1e-6, 1e-4, 1e-3, 2.5e-2, 0.3):
        e = size * direction
        v = e.copy()
        k_eff = kernels.braking_correction(v, J, qdd_max, gain)
        np.testing.assert_allclose(np.linalg.norm(v), _braking_speed(e, J, qdd_max, gain),
                                   rtol=1e-10)
        np.testing.assert_allclose(v, k_eff * e, rtol=1e-12)      # along e
        assert k_eff <= gain
    assert kernels.braking_correction(1e-6 * direction, J, qdd_max, gain) == gain
    # C1 where the curve takes over: value and slope continuous at e0
    w = np.linalg.pinv(J) @ direction
    e0 = np.min(qdd_max / np.abs(w)) / gain ** 2
    speeds = []
    for size in (e0 * (1 - 1e-6), e0, e0 * (1 + 1e-6)):
        v = size * direction
        kernels.braking_correction(v, J, qdd_max, gain)
        speeds.append(np.linalg.norm(v))
    np.testing.assert_allclose(np.diff(speeds) / (1e-6 * e0), gain, rtol=1e-4)
    # 25 mm off the path (the rounded square's corner): K e_c = 5 m/s, the curve 1-2 m/s
    v = 2.5e-2 * direction
    kernels.braking_correction(v, J, qdd_max, gain)
    assert np.linalg.norm(v) < 0.5 * gain * 2.5e-2


def test_braking_correction_keeps_k_where_j_is_singular_or_e_is_zero():
    J = np.zeros((3, N))
    J[0, 0] = 1.0                                     # rank 1
    e = np.array([0.1, 0.0, 0.0])
    assert kernels.braking_correction(e, J, CFG.robot.qdd_max, 200.0) == 200.0
    np.testing.assert_allclose(e, [20.0, 0.0, 0.0])
    zero = np.zeros(3)
    assert kernels.braking_correction(zero, np.eye(3, N), CFG.robot.qdd_max, 200.0) == 200.0
    np.testing.assert_array_equal(zero, 0.0)


def test_advance_integrates_clips_and_measures_the_limit_excess():
    rng = np.random.default_rng(4)
    integ = Integrator(2, 1e-3)
    z = np.zeros((N, 2))
    z[:, 0] = 0.5 * LIMITS.upper[0]
    x = np.concatenate([rng.uniform(-30.0, 30.0, N), [0.7]])      # beyond the 12 rad/s^2
    C = np.zeros((N, N, 2))
    C[np.arange(N), np.arange(N), 0] = 1.0                         # q_j <= q_max_j
    C = C.reshape(N, 2 * N)
    z_next, u = np.zeros_like(z), np.zeros(N)
    excess = kernels.advance(x, LIMITS.lower[2], LIMITS.upper[2], z, integ.phi_t, integ.gamma,
                             C, LIMITS.upper[0], z_next, u)
    np.testing.assert_allclose(u, np.clip(x[:N], LIMITS.lower[2], LIMITS.upper[2]))
    ref = z.copy()
    integ.step(ref, u)
    np.testing.assert_allclose(z_next, ref, atol=1e-15)
    np.testing.assert_allclose(excess, np.max(z_next[:, 0] - LIMITS.upper[0]), atol=1e-15)
    assert excess < 0.0
    z[3, 0] = LIMITS.upper[0][3]                                   # at the limit, moving on
    z[3, 1] = 1.0
    excess = kernels.advance(x, LIMITS.lower[2], LIMITS.upper[2], z, integ.phi_t, integ.gamma,
                             C, LIMITS.upper[0], z_next, u)
    assert excess > 1e-4


@pytest.mark.parametrize('secondary, preview', [
    ('elbow_height', 'nominal'), ('joint_range', 'nominal'), ('minimum_norm', 'nominal'),
    ('elbow_height', 'blended')])
def test_the_tick_keeps_no_memory_and_allocates_little(secondary, preview):
    """After warm-up, 500 ticks of X1: no traced memory kept; transient peak < 16 kB.

    What a tick still allocates are small Python objects: DAQP's result arrays, pinocchio's
    6 x n Jacobian returns (no out= form), the result tuples (measured peak about 6 kB).
    """
    import gc
    import tracemalloc

    from predictive_ik.core import make_controller
    from predictive_ik.paths import path_x1, Trajectory
    from predictive_ik.robot.kinematics import default_kinematics
    from predictive_ik.robot.static_ik import static_ik
    kin = default_kinematics(CFG)
    ik = dataclasses.replace(CFG.ik, secondary_task=secondary, preview=preview)
    ctl = make_controller(kin, CFG.robot, ik, CFG.solver)
    ctl.start(Trajectory(path_x1(), 2.0), static_ik(kin, CFG.robot, path_x1().start))
    for _ in range(200):
        ctl.step()
    gc.disable()
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(500):
            assert ctl.step().ok
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
        gc.enable()
    assert current - base < 4096, current - base
    assert peak - base < 16384, peak - base
