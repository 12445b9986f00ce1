"""The MuJoCo model compiled from the URDF equals the pinocchio model (kinematics, M, bias)."""
import mujoco
import numpy as np
import pytest

from predictive_ik.config import load_config
from predictive_ik.errors import InputError
from predictive_ik.robot import default_kinematics
from predictive_ik.sim.model import (actuator_indices, build_mj_model, dof_indices,
                                     joint_qpos_indices, render_png)

CONFIG = load_config()
N_RANDOM = 50
TOL = 1e-9
VELOCITY_SCALE = 1.0    # random velocities up to +-qd_max [rad/s]


@pytest.fixture(scope='module')
def kin():
    return default_kinematics(CONFIG)


@pytest.fixture(scope='module')
def mj():
    model = build_mj_model(CONFIG)
    names = CONFIG.robot.joints
    return model, mujoco.MjData(model), joint_qpos_indices(model, names), \
        dof_indices(model, names)


def _site_jacobian(model, data, name, dof):
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, model.site(name).id)
    return jacp[:, dof], jacr[:, dof]


def test_model_options_are_those_of_the_rigid_body_model(mj):
    model, _, qadr, dof = mj
    assert model.nq == model.nv == model.nu == 9
    np.testing.assert_allclose(model.opt.gravity, [0.0, 0.0, -9.81])
    assert model.opt.timestep == CONFIG.sim.timestep
    for arr in (model.dof_damping, model.dof_armature, model.dof_frictionloss,
                model.jnt_stiffness):
        np.testing.assert_array_equal(arr, 0.0)
    np.testing.assert_allclose(model.jnt_range[:, 1], CONFIG.robot.q_max)
    act = actuator_indices(model, CONFIG.robot.joints)
    np.testing.assert_allclose(model.actuator_ctrlrange[act, 1], CONFIG.sim.tau_max)
    np.testing.assert_array_equal(model.actuator_gear[act, 0], 1.0)
    np.testing.assert_array_equal(model.actuator_trnid[act, 0],
                                  [model.joint(n).id for n in CONFIG.robot.joints])
    assert model.body_mass.sum() == pytest.approx(56.01)
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    assert model.site('tcp').id >= 0 and model.site('elbow').id >= 0


def test_payload_adds_mass_at_the_tcp():
    model = build_mj_model(CONFIG, payload_mass=2.0)
    assert model.body_mass.sum() == pytest.approx(58.01)
    assert model.body_mass[model.body('payload').id] == pytest.approx(2.0)
    assert model.body_parentid[model.body('payload').id] == model.body('tcp').id
    with pytest.raises(InputError, match='payload_mass'):
        build_mj_model(CONFIG, payload_mass=-1.0)


def test_pinocchio_and_mujoco_agree(kin, mj):
    model, data, qadr, dof = mj
    rng = np.random.default_rng(7)
    mass = np.zeros((model.nv, model.nv))
    worst = {}

    def check(name, a, b):
        worst[name] = max(worst.get(name, 0.0), float(np.max(np.abs(a - b))))

    for _ in range(N_RANDOM):
        q = rng.uniform(CONFIG.robot.q_min, CONFIG.robot.q_max)
        qd = VELOCITY_SCALE * rng.uniform(-CONFIG.robot.qd_max, CONFIG.robot.qd_max)
        data.qpos[:] = 0.0
        data.qvel[:] = 0.0
        data.qpos[qadr] = q
        mujoco.mj_forward(model, data)
        check('tcp', data.site('tcp').xpos, kin.tcp(q))
        check('tcp_R', data.site('tcp').xmat.reshape(3, 3), kin.tcp_pose(q)[1])
        check('elbow', data.site('elbow').xpos, kin.elbow(q))
        jacp, jacr = _site_jacobian(model, data, 'tcp', dof)
        jac6 = kin.tcp_jacobian6(q)
        check('J_tcp', jacp, jac6[:3])
        check('Jw_tcp', jacr, jac6[3:])
        check('J_elbow', _site_jacobian(model, data, 'elbow', dof)[0], kin.elbow_jacobian(q))
        mujoco.mj_fullM(model, data, mass)   # MuJoCo 4: (m, d, dst)
        check('M', mass[np.ix_(dof, dof)], kin.mass_matrix(q))
        check('gravity', data.qfrc_bias[dof], kin.gravity(q))
        data.qvel[dof] = qd
        mujoco.mj_forward(model, data)
        check('bias', data.qfrc_bias[dof], kin.inverse_dynamics(q, qd, np.zeros(kin.n)))
    print(worst)
    assert max(worst.values()) < TOL, worst


def test_render_png_draws_the_robot(mj, tmp_path):
    model = mj[0]
    path = tmp_path / 'robot.png'
    pixels = render_png(model, CONFIG.robot.q_home, path, width=160, height=120)
    assert path.stat().st_size > 0
    assert pixels.shape == (120, 160, 3)
    # The orange iiwa links are in the picture: red channel well above blue somewhere.
    orange = (pixels[..., 0].astype(int) - pixels[..., 2].astype(int)) > 100
    assert orange.sum() > 20
    with pytest.raises(InputError, match='q must have'):
        render_png(model, np.zeros(3), tmp_path / 'bad.png')
