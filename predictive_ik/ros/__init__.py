"""predictive_ik.ros: the only package that imports rclpy and message types.

Conversions and topic names are imported eagerly; the node classes lazily (``SimNode`` pulls in
MuJoCo), so ``from predictive_ik.ros import JointStateMapper`` stays light.
"""
import importlib

from predictive_ik.ros import topics
from predictive_ik.ros.conversions import (arrays_to_joint_state, arrays_to_trajectory_point,
                                           duration_to_seconds, joint_state_to_arrays,
                                           JointStateMapper, ns_to_time, path_to_points,
                                           PathPoints, points_to_path, seconds_to_duration,
                                           time_to_ns, time_to_seconds,
                                           trajectory_point_to_arrays)
from predictive_ik.ros.parameters import config_specs, declare, Spec
from predictive_ik.ros.runner import message_class, qos_profile, run

_LAZY = {
    'RecordNode': 'predictive_ik.ros.record_node',
    'ReplayNode': 'predictive_ik.ros.replay_node',
    'SendPathNode': 'predictive_ik.ros.send_path',
    'sample_path': 'predictive_ik.ros.send_path',
    'SimNode': 'predictive_ik.ros.sim_node',
}

__all__ = [
    'JointStateMapper', 'PathPoints', 'arrays_to_joint_state', 'arrays_to_trajectory_point',
    'Spec', 'config_specs', 'declare',
    'duration_to_seconds', 'joint_state_to_arrays', 'message_class', 'ns_to_time',
    'path_to_points', 'points_to_path', 'qos_profile', 'run', 'seconds_to_duration',
    'time_to_ns', 'time_to_seconds', 'topics', 'trajectory_point_to_arrays', *_LAZY,
]


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
