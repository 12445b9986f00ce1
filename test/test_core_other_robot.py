"""The core is robot-agnostic: a 3-dof planar arm from an inline URDF, and the pose task m = 6."""
import numpy as np

from predictive_ik import load_config
from predictive_ik.config import RobotConfig
from predictive_ik.core import make_controller, run_closed_loop
from predictive_ik.core.orientation import rotation_error
from predictive_ik.paths import CirclePath, distance_to_path, path_x1, Trajectory
from predictive_ik.robot.kinematics import default_kinematics, Kinematics
from predictive_ik.robot.static_ik import static_ik

PLANAR_URDF = """<?xml version="1.0"?>
<robot name="planar3">
  <link name="base"/>
  {links}
  <link name="tip"/>
  <joint name="tip_fixed" type="fixed">
    <parent link="l3"/><child link="tip"/><origin xyz="0.3 0 0"/>
  </joint>
</robot>
"""
LINK = """
  <link name="l{i}">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.0"/>
      <inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j{i}" type="revolute">
    <parent link="{parent}"/><child link="l{i}"/><origin xyz="{x} 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" velocity="2.0" effort="10"/>
  </joint>"""


def planar_arm(tmp_path):
    links = ''.join(LINK.format(i=i, parent='base' if i == 1 else f'l{i - 1}',
                                x=0.0 if i == 1 else 0.3) for i in (1, 2, 3))
    urdf = tmp_path / 'planar3.urdf'
    urdf.write_text(PLANAR_URDF.format(links=links))
    joints = ('j1', 'j2', 'j3')
    robot = RobotConfig(urdf=str(urdf), joints=joints, task_frame='tip', secondary_frame='l2',
                        q_max=[2.5] * 3, qd_max=[2.0] * 3, qdd_max=[10.0] * 3,
                        qddd_max=[1e4] * 3, q_home=[0.3, 0.6, 0.6])
    return Kinematics(urdf, joints, 'tip', 'l2'), robot


def test_three_dof_planar_arm_follows_a_circle(tmp_path):
    kin, robot = planar_arm(tmp_path)
    assert kin.n == 3
    cfg = load_config()
    ik = cfg.ik.__class__(**{**cfg.ik.__dict__, 'secondary_task': 'none'})
    ctl = make_controller(kin, robot, ik, cfg.solver)
    p = cfg.ik.instants
    assert ctl.n == 3 and ctl.qp.nv == 3 * p + p       # c = p moves of n joints, p scalings
    q0 = np.array([0.3, 0.6, 0.6])
    start = kin.tcp(q0)
    path = CirclePath(center=start - [0.1, 0.0, 0.0], radius=0.1, normal=[0, 0, 1],
                      ref_dir=[1, 0, 0])
    np.testing.assert_allclose(path.start, start, atol=1e-12)
    log = run_closed_loop(ctl, Trajectory(path, 1.5), q0, t_max=3.0)
    assert ctl.done
    assert np.all(np.abs(log.q) <= 2.5 + 1e-6)
    assert np.all(np.abs(log.qd) <= 2.0 + 1e-6)
    assert np.all(np.abs(log.qdd) <= 10.0 + 1e-6)
    assert distance_to_path(path, log.tcp).max() < 1e-3


def test_pose_task_keeps_the_orientation(tmp_path):
    cfg = load_config().with_ik(task_dim=6, secondary_task='none')
    kin = default_kinematics(cfg)
    q0 = static_ik(kin, cfg.robot, path_x1().start)
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    assert ctl.qp.A1.shape[0] == 6 * ctl.horizon.p
    log = run_closed_loop(ctl, Trajectory(path_x1(), 4.0), q0, t_max=1.0)
    R0 = kin.tcp_pose(q0)[1]
    worst = max(np.linalg.norm(rotation_error(R0, kin.tcp_pose(q)[1])) for q in log.q[::50])
    assert worst < 1e-2                                   # rad
    assert distance_to_path(path_x1(), log.tcp).max() < 1e-3
    assert np.all(np.abs(log.qdd) <= cfg.robot.qdd_max + 1e-6)


def test_rotation_error_is_the_axis_angle():
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    for theta in (1e-12, 0.3, 2.0, np.pi - 1e-3):
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K
        np.testing.assert_allclose(rotation_error(R, np.eye(3)), theta * axis, atol=1e-6)
