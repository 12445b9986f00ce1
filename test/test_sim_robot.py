"""P-PI torque loop on the 9-dof robot (build_mj_model from the package URDF)."""
import dataclasses

import mujoco
import numpy as np
import pytest

from predictive_ik.config import load_config
from predictive_ik.robot import make_urdf
from predictive_ik.sim import PPIController, robot_plant

CFG = load_config()
Q0 = CFG.robot.q_home.copy()
N = CFG.robot.n
DT = CFG.sim.timestep
AMP, FREQ = 0.2, 0.3                      # 0.2 rad at 0.3 Hz on every joint around home
W = 2 * np.pi * FREQ
OFFSET = 0.005                            # initial position offset [rad] (no saturation)
T_OUT = 1.0 / (2 * np.pi * CFG.sim.outer_bandwidth)
# +0.5 rad on every joint from home saturates the torques; the arm reaching out from home swings
# the planar joints for about 4 s before it settles (measured: 0.44 rad left at 3 s, 0 at 4 s).
SATURATED_STEPS = 5000


def config(**sim):
    return dataclasses.replace(CFG, sim=dataclasses.replace(CFG.sim, **sim))


def reference(t):
    s, c = np.sin(W * t), np.cos(W * t)
    return Q0 + AMP * s, np.full(N, AMP * W * c), np.full(N, -AMP * W * W * s)


def track(plant, seconds):
    """Sinusoids from q0 + OFFSET at the reference velocity; error before each step [rad]."""
    plant.reset(Q0 + OFFSET, reference(0.0)[1])
    steps = int(round(seconds / DT))
    err = np.empty(steps)
    tau_ratio = 0.0
    for k in range(steps):
        qr, qdr, qddr = reference(plant.time)
        err[k] = np.abs(plant.q_true - qr).max()
        plant.step(qr, qdr, qddr)
        tau_ratio = max(tau_ratio, float(np.max(np.abs(plant.tau) / plant.tau_max)))
    return err, tau_ratio


@pytest.fixture(scope='module')
def nominal_run():
    plant = robot_plant(CFG)
    return track(plant, 4.0)


def test_robot_model_and_sites():
    plant = robot_plant(CFG)
    assert plant.n == 9 and plant.model.nu == 9
    np.testing.assert_allclose(plant.tau_max, CFG.sim.tau_max)
    np.testing.assert_allclose(plant.q, Q0)
    tcp, elbow = plant.tcp_position(), plant.elbow_position()
    base_z = make_urdf.PlanarGeometry().iiwa_base_z     # the iiwa hangs from here
    assert 1.0 < elbow[2] < base_z and tcp[2] < base_z
    q = Q0.copy()
    q[0] += 0.3                               # planar joint 1 turns the whole arm about z
    plant.reset(q)
    rz = np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    axis = np.array(make_urdf.PLANAR_BASE_XY)  # ... through the planar base
    np.testing.assert_allclose(plant.tcp_position()[:2], axis + rz @ (tcp[:2] - axis),
                               atol=1e-12)
    assert plant.tcp_position()[2] == pytest.approx(tcp[2])


def test_holds_home_against_gravity():
    plant = robot_plant(CFG)
    zero = np.zeros(N)
    for _ in range(500):
        plant.step(Q0, zero, zero)
    assert np.abs(plant.q_true - Q0).max() < 1e-9
    assert np.abs(plant.tau).max() > 10.0      # it is holding real gravity torques


def test_tracks_sinusoids_on_every_joint(nominal_run):
    err, tau_ratio = nominal_run
    assert err[0] == pytest.approx(OFFSET)
    assert err[-1000:].max() < 1e-4            # last second (measured 1.3e-5 rad)
    assert err[1000:2000].max() < 0.01 * OFFSET
    assert tau_ratio < 1.0                      # never at a limit


def test_limits_hold_on_every_step_of_a_saturating_step():
    plant = robot_plant(CFG)
    zero = np.zeros(N)
    q_ref = Q0 + 0.5
    hits = np.zeros(N, dtype=int)
    for _ in range(SATURATED_STEPS):
        plant.step(q_ref, zero, zero)
        assert np.all(np.abs(plant.tau) <= plant.tau_max)
        np.testing.assert_allclose(plant.data.qfrc_actuator, plant.tau, atol=1e-9)
        hits += np.isclose(np.abs(plant.tau), plant.tau_max)
    assert np.all(hits[:8] > 10)                # every joint but the light iiwa_7 saturated
    assert np.abs(plant.q_true - q_ref).max() < 1e-3   # and all settled


@pytest.mark.parametrize('joint', [0, 3, 8])
def test_position_step_time_constant(joint):
    plant = robot_plant(CFG)
    zero = np.zeros(N)
    q_ref = Q0.copy()
    q_ref[joint] += 0.005
    y = np.empty(300)
    for k in range(y.size):
        plant.step(q_ref, zero, zero)
        y[k] = (plant.q_true[joint] - Q0[joint]) / 0.005
    assert np.all(np.abs(plant.tau) < plant.tau_max)
    rise = DT * (1 + np.argmax(y >= 0.632))
    assert abs(rise - T_OUT) < 0.3 * T_OUT      # about 41 ms
    assert y.max() < 1.05


@pytest.mark.parametrize('joint', [0, 6])
def test_velocity_step_of_the_inner_loop(joint):
    plant = robot_plant(CFG)
    plant.controller = PPIController(N, DT, 0.0, CFG.sim.inner_bandwidth, plant.tau_max)
    zero = np.zeros(N)
    qd_ref = zero.copy()
    qd_ref[joint] = 0.05
    y = np.empty(200)
    for k in range(y.size):
        plant.step(Q0, qd_ref, zero)           # Kp = 0: q_ref is ignored
        y[k] = plant.qd_true[joint] / 0.05
    assert np.all(np.abs(plant.tau) < plant.tau_max)
    rise = DT * (1 + np.argmax(y >= 0.632))
    t_in = 1.0 / (2 * np.pi * CFG.sim.inner_bandwidth)
    assert abs(rise - t_in) < 0.3 * t_in        # about 12.5 ms
    assert y.max() < 1.2 and abs(y[-1] - 1.0) < 0.01


def test_payload_unknown_to_the_controller(nominal_run):
    plant = robot_plant(config(payload_mass=1.0))
    true_mass = plant.model.body_mass.sum()
    assert true_mass == pytest.approx(plant._ctrl_model.body_mass.sum() + 1.0)
    err, tau_ratio = track(plant, 4.0)
    base = nominal_run[0]
    assert err[-1000:].max() > 20.0 * base[-1000:].max()   # measurably worse (1.7e-3 rad)
    assert err[-1000:].max() < 5e-3                         # still tracking
    assert err[-1000:].max() < 1.2 * err[1000:2000].max()   # not growing
    assert tau_ratio <= 1.0


@pytest.mark.parametrize('sim', [dict(inertia_error=0.3), dict(inertia_error=-0.3),
                                 dict(position_noise=1e-4, velocity_noise=1e-3)])
def test_inertia_error_and_noise(nominal_run, sim):
    plant = robot_plant(config(**sim), seed=7)
    err, tau_ratio = track(plant, 3.0)
    base = nominal_run[0][:err.size]
    assert np.abs(err - base).max() > 2e-5               # the run changed
    assert err[-1000:].max() < 2e-4                       # still tracking (stable)
    assert tau_ratio <= 1.0                               # (+30 %: briefly at a limit)


def test_controller_model_inertia_is_scaled():
    plant = robot_plant(config(inertia_error=0.3))
    plant._controller_dynamics()
    full = np.zeros((N, N))
    data = mujoco.MjData(plant.model)
    data.qpos[:] = Q0
    mujoco.mj_forward(plant.model, data)
    mujoco.mj_fullM(plant.model, data, full)
    np.testing.assert_allclose(plant._m, 1.3 * full, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(plant._h, data.qfrc_bias, rtol=1e-12, atol=1e-9)


def test_render_frames_of_a_short_run(tmp_path):
    from PIL import Image

    from predictive_ik.sim import render_frames

    plant = robot_plant(CFG)
    qs = []
    for k in range(40):
        qr, qdr, qddr = reference(plant.time)
        plant.step(qr, qdr, qddr)
        qs.append(plant.q_true)
    try:
        paths = render_frames(plant.model, CFG.robot.joints, qs, tmp_path, every=20,
                              width=96, height=64)
    except Exception as exc:  # noqa: BLE001 - no GL context on this machine
        if 'gl' in str(exc).lower() or 'context' in str(exc).lower():
            pytest.skip(f'off-screen rendering unavailable: {exc}')
        raise
    assert [p.name for p in paths] == ['frame_00000.png', 'frame_00001.png']
    img = np.asarray(Image.open(paths[0]))
    assert img.shape == (64, 96, 3)
    assert img.std() > 1.0                      # not a blank image
