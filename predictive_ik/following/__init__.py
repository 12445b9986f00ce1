"""predictive_ik.following: following paths with a controller, safely, without ROS.

The state machine of the IK node (:class:`PathFollower`, states :class:`State`), the checks of
measured joint states and the node's timing figures as named structures.
"""
from predictive_ik.following.diagnostics import StatusWindow, TickCounters
from predictive_ik.following.follower import MOVING, PathFollower, RecordingLog, State
from predictive_ik.following.joint_state import first_far_joint, JointStateCheck

__all__ = ['JointStateCheck', 'MOVING', 'PathFollower', 'RecordingLog', 'State',
           'StatusWindow', 'TickCounters', 'first_far_joint']
