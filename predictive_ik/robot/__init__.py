"""predictive_ik.robot: the URDF (single source of truth) and its pinocchio kinematics."""
from predictive_ik.robot.kinematics import default_kinematics, Kinematics, REFERENCE_FRAME
from predictive_ik.robot.reachability import check_reachable, UnreachablePoint
from predictive_ik.robot.static_ik import static_ik

__all__ = ['Kinematics', 'REFERENCE_FRAME', 'UnreachablePoint', 'check_reachable',
           'default_kinematics', 'static_ik']
