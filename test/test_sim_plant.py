"""MujocoPlant on a small inline 3-link arm (two pitch joints, one yaw joint, motors)."""
import mujoco
import numpy as np
import pytest

from predictive_ik.config import SimConfig
from predictive_ik.errors import InputError
from predictive_ik.sim.controller import PPIController
from predictive_ik.sim.plant import add_point_mass, MujocoPlant

ARM_XML = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <body name="l1" pos="0 0 1">
      <joint name="j1" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.04" mass="3"/>
      <body name="l2" pos="0.5 0 0">
        <joint name="j2" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="2"/>
        <site name="elbow"/>
        <body name="l3" pos="0.4 0 0">
          <joint name="j3" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.5"/>
          <site name="tcp" pos="0.2 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" ctrlrange="-80 80" ctrllimited="true"/>
    <motor joint="j2" ctrlrange="-40 40" ctrllimited="true"/>
    <motor joint="j3" gear="2" ctrlrange="-5 5" ctrllimited="true"/>
  </actuator>
</mujoco>
"""
JOINTS = ('j1', 'j2', 'j3')
Q0 = np.array([0.3, -0.5, 0.2])
DT = 1e-3
AMP, FREQ = 0.2, 0.3                      # sinusoid reference: 0.2 rad at 0.3 Hz
W = 2 * np.pi * FREQ
T_OUT = 1.0 / (2 * np.pi * 4.0)           # 39.8 ms


@pytest.fixture(scope='module')
def arm():
    return mujoco.MjModel.from_xml_string(ARM_XML)


def make(arm, **sim):
    return MujocoPlant(arm, JOINTS, SimConfig(**sim), Q0)


def sinusoid(t):
    s, c = np.sin(W * t), np.cos(W * t)
    ones = np.ones(3)
    return Q0 + AMP * s * ones, AMP * W * c * ones, -AMP * W * W * s * ones


def track(plant, seconds, offset=0.0):
    """Track the sinusoid from q0 + offset; the error is measured before each step."""
    plant.reset(Q0 + offset)
    steps = int(round(seconds / DT))
    err = np.empty(steps)
    tau = np.empty((steps, 3))
    for k in range(steps):
        qr, qdr, qddr = sinusoid(plant.time)
        err[k] = np.abs(plant.q_true - qr).max()
        plant.step(qr, qdr, qddr)
        tau[k] = plant.tau
    return err, tau


def test_limits_come_from_ctrlrange_times_gear(arm):
    plant = make(arm)
    np.testing.assert_allclose(plant.tau_max, [80.0, 40.0, 10.0])
    assert plant.model.opt.timestep == DT
    assert arm.opt.timestep == 0.002                      # the caller's model is untouched


def test_controller_dynamics_equal_mujoco_forward(arm):
    plant = make(arm, inertia_error=0.25)
    rng = np.random.default_rng(1)
    data = mujoco.MjData(arm)
    full = np.zeros((3, 3))
    for _ in range(5):
        q, qd = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        plant.reset(q, qd)
        plant._controller_dynamics()
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(arm, data)
        mujoco.mj_fullM(arm, data, full)
        np.testing.assert_allclose(plant._m, 1.25 * full, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(plant._h, data.qfrc_bias, rtol=1e-12, atol=1e-12)


def test_tracks_sinusoid_and_error_decays_from_offset(arm):
    plant = make(arm)
    err, tau = track(plant, 5.0, offset=0.02)
    assert err[0] == pytest.approx(0.02)
    assert err[-1000:].max() < 1e-4              # last second (measured 1.4e-5 rad)
    assert err[1000:2000].max() < 0.05 * err[0]  # decayed within the first second
    assert np.all(np.abs(tau) <= plant.tau_max)
    # the joints really moved: position at the end equals the reference's
    assert np.abs(plant.q - sinusoid(plant.time)[0]).max() < 1e-4


def test_torque_limits_hold_on_every_step_of_a_saturating_reference(arm):
    plant = make(arm)
    steps = 2000
    q_ref = Q0 + np.array([1.5, -1.5, 2.0])     # far steps: all three motors saturate
    zero = np.zeros(3)
    tau = np.empty((steps, 3))
    for k in range(steps):
        plant.step(q_ref, zero, zero)
        tau[k] = plant.tau
        # the actuator force MuJoCo applied is the controller's torque
        np.testing.assert_allclose(plant.data.qfrc_actuator, tau[k], atol=1e-9)
    assert np.all(np.abs(tau) <= plant.tau_max)
    hit = np.isclose(np.abs(tau), plant.tau_max).sum(axis=0)
    assert np.all(hit > 20)                      # every joint spent time on its limit
    assert np.all(np.isfinite(plant.q))


def rise_time(plant, joint, size, velocity=False, seconds=0.4):
    """63 % time of a small position (or velocity) step on one joint [s]."""
    plant.reset(Q0)
    hold = Q0.copy()
    zero = np.zeros(3)
    for _ in range(200):                         # settle the gravity hold first
        plant.step(hold, zero, zero)
    plant.reset(plant.q_true, plant.qd_true)
    start = plant.q_true[joint]
    q_ref, qd_ref = hold.copy(), zero.copy()
    if velocity:
        qd_ref[joint] = size
    else:
        q_ref[joint] += size
    t, y = [], []
    for _ in range(int(seconds / DT)):
        if velocity:
            q_ref[joint] = hold[joint]           # position loop is open (Kp = 0) anyway
        plant.step(q_ref, qd_ref, zero)
        t.append(plant.time)
        y.append(plant.qd_true[joint] if velocity else plant.q_true[joint] - start)
    y = np.asarray(y) / size
    return np.asarray(t)[np.argmax(y >= 0.632)], y


@pytest.mark.parametrize('joint', [0, 1, 2])
def test_position_step_time_constant_matches_outer_bandwidth(arm, joint):
    rise, y = rise_time(make(arm), joint, 0.01)
    assert abs(rise - T_OUT) < 0.3 * T_OUT       # about 41 ms
    assert y.max() < 1.05


@pytest.mark.parametrize('joint', [0, 2])
def test_velocity_step_matches_inner_bandwidth(arm, joint):
    plant = make(arm)
    plant.controller = PPIController(3, DT, 0.0, 11.0, plant.tau_max)   # velocity control
    rise, y = rise_time(plant, joint, 0.1, velocity=True, seconds=0.3)
    t_in = 1.0 / (2 * np.pi * 11.0)
    assert abs(rise - t_in) < 0.3 * t_in         # about 12.5 ms
    assert y.max() < 1.2
    assert abs(y[-1] - 1.0) < 0.01


def test_anti_windup_on_the_plant(arm):
    """Joint 1 (about 1.9 kg m^2, 80 N m) is asked to go 1.5 rad away: long at the limit."""
    plant = make(arm)
    zero = np.zeros(3)
    q_ref = Q0 + np.array([1.5, 0.0, 0.0])
    peak, sat, integral = -np.inf, 0, 0.0
    for _ in range(4000):
        plant.step(q_ref, zero, zero)
        peak = max(peak, plant.q_true[0] - q_ref[0])
        sat += bool(plant.controller.saturated[0])
        integral = max(integral, abs(plant.controller.integral[0]))
    assert sat > 300
    assert integral < 0.2                        # (unclamped: Kp * 2 rad * 0.3 s = 15 rad)
    assert peak < 1.0                            # bounded (braking distance, not windup)
    assert np.abs(plant.q_true - q_ref).max() < 1e-3


def test_add_point_mass_moves_mass_com_and_inertia(arm):
    model = mujoco.MjModel.from_xml_string(ARM_XML)
    b = model.site_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, 'tcp')]
    m0, c0 = float(model.body_mass[b]), model.body_ipos[b].copy()
    add_point_mass(model, 'tcp', 1.5)
    assert model.body_mass[b] == pytest.approx(m0 + 1.5)
    site = model.site_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, 'tcp')]
    np.testing.assert_allclose(model.body_ipos[b], (m0 * c0 + 1.5 * site) / (m0 + 1.5))
    # gravity torque on j1 at the zero pose grows by m g x_tcp
    d0, d1 = mujoco.MjData(arm), mujoco.MjData(model)
    mujoco.mj_forward(arm, d0)
    mujoco.mj_forward(model, d1)
    x_tcp = d1.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, 'tcp')][0]
    dg = d1.qfrc_bias[0] - d0.qfrc_bias[0]
    assert abs(dg) == pytest.approx(1.5 * 9.81 * x_tcp, rel=1e-9)
    with pytest.raises(InputError, match='payload'):
        add_point_mass(model, 'tcp', -1.0)


def test_payload_inertia_error_and_noise_change_the_run_but_stay_stable(arm):
    base, _ = track(make(arm), 3.0, offset=0.02)
    cases = {
        'payload': make(arm, payload_mass=0.3),
        'inertia': make(arm, inertia_error=0.3),
        'noise': make(arm, position_noise=1e-4, velocity_noise=1e-3),
    }
    assert cases['payload'].model.body_mass.sum() == pytest.approx(arm.body_mass.sum() + 0.3)
    assert cases['payload']._ctrl_model.body_mass.sum() == pytest.approx(arm.body_mass.sum())
    tail = {}
    for name, plant in cases.items():
        err, tau = track(plant, 3.0, offset=0.02)
        assert np.all(np.abs(tau) <= plant.tau_max)
        tail[name] = err[-1000:].max()
        assert tail[name] < 5e-3, name           # still tracking (stable)
        assert np.abs(err - base).max() > 2.0 * base[-1000:].max(), name  # measurably changed
    # the payload's gravity is integrated away: its error is a transient, not an offset
    assert tail['payload'] < 2e-3


def test_noise_is_seeded(arm):
    runs = []
    for seed in (4, 4, 5):
        plant = MujocoPlant(arm, JOINTS, SimConfig(position_noise=1e-3), Q0, seed=seed)
        for _ in range(50):
            plant.step(Q0, np.zeros(3), np.zeros(3))
        runs.append(plant.q_true)
        assert np.abs(plant.q - plant.q_true).max() < 6e-3   # 6 sigma
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.abs(runs[0] - runs[2]).max() > 1e-7


def test_sites_and_time(arm):
    plant = make(arm)
    plant.reset([0.3, -0.5, 0.0])
    np.testing.assert_allclose(plant.tcp_position(), plant.site_position('tcp'))
    out = np.empty(3)
    assert plant.elbow_position(out=out) is out
    r = np.linalg.norm(plant.tcp_position() - plant.elbow_position())
    assert r == pytest.approx(0.6)                 # 0.4 + 0.2 m along the arm
    for _ in range(10):
        plant.step(plant.q, np.zeros(3), np.zeros(3))
    assert plant.time == pytest.approx(10 * DT)


def test_bad_inputs_are_named(arm):
    with pytest.raises(InputError, match='nope'):
        MujocoPlant(arm, ('j1', 'nope', 'j3'), SimConfig(), Q0)
    with pytest.raises(InputError, match='q0'):
        MujocoPlant(arm, JOINTS, SimConfig(), np.zeros(2))
    plant = make(arm)
    with pytest.raises(InputError, match='q_ref'):
        plant.step(np.array([0.0, np.nan, 0.0]), np.zeros(3), np.zeros(3))
    with pytest.raises(Exception, match='tau_max'):
        MujocoPlant(arm, JOINTS, SimConfig(tau_max=(1.0, 2.0)), Q0)
