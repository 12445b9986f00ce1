"""Pinocchio kinematics of the URDF: identified geometry, Jacobians, batch buffers."""
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from predictive_ik.config import load_config
from predictive_ik.errors import ConfigError, InputError
from predictive_ik.robot import default_kinematics, Kinematics
from predictive_ik.robot import make_urdf

CONFIG = load_config()
N_RANDOM = 20
FD_STEP = 1e-6      # central-difference step [rad]
FD_TOL = 1e-6       # agreement of analytic and numeric Jacobians


@pytest.fixture(scope='module')
def kin():
    return default_kinematics(CONFIG)


def _random_q(seed, count=N_RANDOM):
    rng = np.random.default_rng(seed)
    return rng.uniform(CONFIG.robot.q_min, CONFIG.robot.q_max, size=(count, CONFIG.robot.n))


#: iiwa link offsets along the hanging arm at q = 0 [m]: base to joint 2 (0.1575 + 0.2025),
#: joint 2 to the elbow (joint 4: 0.2045 + 0.2155), elbow to the flange (0.1845 + 0.2155
#: + 0.081 + 0.045), and the 0.2 m tool.
SHOULDER, UPPER_ARM, FOREARM_WRIST, TOOL = 0.36, 0.42, 0.526, 0.2
GEOMETRY = make_urdf.PlanarGeometry()


def test_reference_geometry_at_zero(kin):
    q = np.zeros(kin.n)
    g = GEOMETRY
    reach = (g.base_xy[0] + sum(g.lengths), g.base_xy[1])
    # identified geometry (docs/robot.md): joint 1 at (0, 0.6, 1.94), links 0.8 / 0.6, drops 0.12
    np.testing.assert_allclose(g.iiwa_base_z, 1.70, atol=1e-12)
    np.testing.assert_allclose(reach, (1.4, 0.6), atol=1e-12)
    z_tcp = g.iiwa_base_z - SHOULDER - UPPER_ARM - FOREARM_WRIST - TOOL
    np.testing.assert_allclose(kin.tcp(q), [*reach, z_tcp], atol=1e-9)
    np.testing.assert_allclose(kin.elbow(q), [*reach, g.iiwa_base_z - SHOULDER - UPPER_ARM],
                               atol=1e-9)
    _, rot = kin.tcp_pose(q)
    np.testing.assert_allclose(rot[:, 2], [0.0, 0.0, -1.0], atol=1e-12)  # tool points down


def test_planar_base_constant_is_the_urdfs_joint_1(kin):
    root = ET.fromstring((make_urdf.URDF_DIR / make_urdf.URDF_NAME).read_bytes())
    joint = next(j for j in root.iter('joint') if j.get('name') == 'planar_1')
    xyz = [float(v) for v in joint.find('origin').get('xyz').split()]
    assert xyz == [*make_urdf.PLANAR_BASE_XY, make_urdf.CEILING_Z]
    placement = kin.model.jointPlacements[kin.model.getJointId('planar_1')]
    np.testing.assert_allclose(placement.translation, xyz, atol=1e-15)
    # the elbow height bound: z_e <= base z - 0.36 - 0.42 cos(q_max[iiwa_2]) over the range
    q = np.zeros(kin.n)
    q[3] = CONFIG.robot.q_max[3]
    np.testing.assert_allclose(kin.elbow(q)[2], GEOMETRY.iiwa_base_z - SHOULDER
                               - UPPER_ARM * np.cos(CONFIG.robot.q_max[3]), atol=1e-9)


def test_geometry_parameters_move_the_urdf(tmp_path):
    g = make_urdf.PlanarGeometry(base_xy=(-0.6, 0.0), ceiling_z=1.8, lengths=(0.7, 0.5),
                                 drop=0.1)
    path = tmp_path / 'robot.urdf'
    path.write_text(make_urdf.build_urdf(g), encoding='utf-8')
    other = Kinematics(path, CONFIG.robot.joints)
    np.testing.assert_allclose(other.elbow(np.zeros(other.n)),
                               [-0.6 + 1.2, 0.0, 1.8 - 0.2 - SHOULDER - UPPER_ARM], atol=1e-9)
    with pytest.raises(ValueError, match='lengths'):
        make_urdf.PlanarGeometry(lengths=(0.8, -0.1))


def test_urdf_limits_are_the_papers(kin):
    assert kin.n == 9
    assert kin.joint_names == CONFIG.robot.joints
    np.testing.assert_allclose(kin.model.upperPositionLimit, CONFIG.robot.q_max)
    np.testing.assert_allclose(kin.model.lowerPositionLimit, CONFIG.robot.q_min)
    np.testing.assert_allclose(kin.model.velocityLimit, CONFIG.robot.qd_max)
    np.testing.assert_allclose(kin.model.effortLimit, CONFIG.sim.tau_max)
    total = sum(inertia.mass for inertia in kin.model.inertias)
    assert total == pytest.approx(15 + 10 + 5 + 5.76 + 6.35 + 3 * 3.5 + 1.8 + 1.2 + 0.4)


def test_joint_rotations_match_the_notes_quaternions(kin):
    # iiwa_2 .. iiwa_7 relative to their parent joint: the rpy in the URDF equal the quats.
    for i, body in enumerate(make_urdf.IIWA_BODIES[2:], start=2):
        placement = kin.model.jointPlacements[kin.model.getJointId(f'iiwa_{i}')]
        np.testing.assert_allclose(placement.rotation, make_urdf.quat_to_matrix(body[1]),
                                   atol=1e-15)
        np.testing.assert_allclose(placement.translation, body[0], atol=1e-15)
    # iiwa_1 carries the fixed base: 180 deg about x at (l2, 0, -drop) in planar link 2.
    placement = kin.model.jointPlacements[kin.model.getJointId('iiwa_1')]
    np.testing.assert_allclose(placement.rotation, np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    np.testing.assert_allclose(placement.translation,
                               [GEOMETRY.lengths[1], 0.0, -GEOMETRY.drop - 0.1575], atol=1e-15)


def test_committed_urdf_is_the_generated_one():
    path = make_urdf.URDF_DIR / make_urdf.URDF_NAME
    assert path.read_text(encoding='utf-8') == make_urdf.build_urdf()


def _angular_fd(kin, q, j):
    dq = np.zeros(kin.n)
    dq[j] = FD_STEP
    _, r_plus = kin.tcp_pose(q + dq)
    _, r_minus = kin.tcp_pose(q - dq)
    return pin.log3(r_plus @ r_minus.T) / (2 * FD_STEP)


def test_jacobians_match_central_differences(kin):
    for q in _random_q(1, 5):
        jac6 = kin.tcp_jacobian6(q)
        jac_e = kin.elbow_jacobian(q)
        for j in range(kin.n):
            dq = np.zeros(kin.n)
            dq[j] = FD_STEP
            fd = (kin.tcp(q + dq) - kin.tcp(q - dq)) / (2 * FD_STEP)
            np.testing.assert_allclose(jac6[:3, j], fd, atol=FD_TOL)
            np.testing.assert_allclose(jac6[3:, j], _angular_fd(kin, q, j), atol=FD_TOL)
            fd_e = (kin.elbow(q + dq) - kin.elbow(q - dq)) / (2 * FD_STEP)
            np.testing.assert_allclose(jac_e[:, j], fd_e, atol=FD_TOL)
        np.testing.assert_allclose(kin.elbow_z_jacobian(q), jac_e[2:3])
        np.testing.assert_allclose(kin.tcp_jacobian(q), jac6[:3])


def test_evaluate_equals_convenience_and_keeps_its_buffers(kin):
    buffers = [kin.x, kin.R, kin.J, kin.xe, kin.Je]
    ids = [id(b) for b in buffers]
    before = [b.copy() for b in buffers]
    for seed, k in ((2, 3), (3, 5), (4, kin.max_batch)):
        Q = _random_q(seed, k)
        assert kin.evaluate(Q) == k
        for i, q in enumerate(Q):
            p, rot = kin.tcp_pose(q)
            np.testing.assert_allclose(kin.x[i], p, atol=1e-14)
            np.testing.assert_allclose(kin.R[i], rot, atol=1e-14)
            np.testing.assert_allclose(kin.J[i], kin.tcp_jacobian6(q), atol=1e-14)
            np.testing.assert_allclose(kin.xe[i], kin.elbow(q), atol=1e-14)
            np.testing.assert_allclose(kin.Je[i], kin.elbow_jacobian(q), atol=1e-14)
    assert [id(b) for b in (kin.x, kin.R, kin.J, kin.xe, kin.Je)] == ids
    for old, new in zip(before, (kin.x, kin.R, kin.J, kin.xe, kin.Je)):
        assert not np.array_equal(old, new)
    q = _random_q(5, 1)[0]
    kin.evaluate_one(q)
    np.testing.assert_allclose(kin.x[0], kin.tcp(q), atol=1e-14)


def test_evaluate_rejects_bad_shapes(kin):
    with pytest.raises(InputError, match='Q must have shape'):
        kin.evaluate(np.zeros((kin.max_batch + 1, kin.n)))
    with pytest.raises(InputError, match='Q must have shape'):
        kin.evaluate(np.zeros((2, kin.n - 1)))
    with pytest.raises(InputError, match='q must be'):
        kin.tcp(np.zeros(kin.n + 1))


def test_unknown_joint_or_frame_is_a_config_error():
    urdf = CONFIG.robot.urdf_path()
    with pytest.raises(ConfigError, match='planar_9'):
        Kinematics(urdf, ['planar_1', 'planar_9'])
    with pytest.raises(ConfigError, match='hand'):
        Kinematics(urdf, CONFIG.robot.joints, task_frame='hand')


def test_reduced_permuted_model_equals_the_full_one(kin):
    names = [f'iiwa_{i}' for i in range(7, 0, -1)]        # iiwa only, reversed order
    sub = Kinematics(CONFIG.robot.urdf_path(), names, max_batch=2)
    assert sub.n == 7
    cols = [kin.joint_names.index(n) for n in names]
    Q = _random_q(6, 2)
    Q[:, :2] = 0.0                                        # the locked planar joints
    sub.evaluate(np.ascontiguousarray(Q[:, cols]))
    for i, q in enumerate(Q):
        np.testing.assert_allclose(sub.x[i], kin.tcp(q), atol=1e-12)
        np.testing.assert_allclose(sub.J[i], kin.tcp_jacobian6(q)[:, cols], atol=1e-12)
        np.testing.assert_allclose(sub.Je[i], kin.elbow_jacobian(q)[:, cols], atol=1e-12)
        np.testing.assert_allclose(sub.mass_matrix(q[cols]),
                                   kin.mass_matrix(q)[np.ix_(cols, cols)], atol=1e-12)
        np.testing.assert_allclose(sub.gravity(q[cols]), kin.gravity(q)[cols], atol=1e-10)


def test_evaluate_poses_only_before_jacobians_from(kin):
    Q = _random_q(7, 4)
    kin.evaluate(_random_q(8, 4))
    J_old, Je_old = kin.J[0].copy(), kin.Je[0].copy()
    kin.evaluate(Q, jacobians_from=1)
    for i, q in enumerate(Q):
        p, rot = kin.tcp_pose(q)
        np.testing.assert_allclose(kin.x[i], p, atol=1e-14)
        np.testing.assert_allclose(kin.R[i], rot, atol=1e-14)
        np.testing.assert_allclose(kin.xe[i], kin.elbow(q), atol=1e-14)
        if i >= 1:
            np.testing.assert_allclose(kin.J[i], kin.tcp_jacobian6(q), atol=1e-14)
            np.testing.assert_allclose(kin.Je[i], kin.elbow_jacobian(q), atol=1e-14)
    np.testing.assert_array_equal(kin.J[0], J_old)      # row 0: pose only
    np.testing.assert_array_equal(kin.Je[0], Je_old)


def test_compiled_chain_equals_pinocchios_path():
    """The compiled chain of evaluate (revolute joints) and its pinocchio path agree."""
    fast, slow = default_kinematics(CONFIG), default_kinematics(CONFIG)
    assert fast._chain is not None
    slow._chain = None
    Q = _random_q(9, fast.max_batch)
    for jac_from, poses in ((0, None), (1, 1), (0, 1)):
        for kin in (fast, slow):
            kin.evaluate(Q, jacobians_from=jac_from, poses_until=poses)
        for a, b in zip((fast.x, fast.R, fast.J, fast.xe, fast.Je),
                        (slow.x, slow.R, slow.J, slow.xe, slow.Je)):
            np.testing.assert_allclose(a, b, atol=1e-14)
