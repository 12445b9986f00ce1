"""predictive_ik.bags: rosbag2 record/replay/analysis helpers built on rosbags (no rclpy)."""
from predictive_ik.bags.arrays import (float64_arrays, joint_state_arrays, JointStateArrays,
                                       pose_arrays, PoseArrays, ScalarArrays,
                                       trajectory_point_arrays, TrajectoryPointArrays)
from predictive_ik.bags.cdr import exact_cdr_length, normalize_cdr, TYPESTORE
from predictive_ik.bags.qos import is_best_effort, is_transient_local, make_qos
from predictive_ik.bags.reader import bag_topics, BagMessage, read_bag, read_raw, TopicInfo
from predictive_ik.bags.writer import BagWriter, STORAGES

__all__ = [
    'BagMessage', 'BagWriter', 'JointStateArrays', 'PoseArrays', 'STORAGES', 'ScalarArrays',
    'TYPESTORE', 'TopicInfo', 'TrajectoryPointArrays', 'bag_topics', 'exact_cdr_length',
    'float64_arrays', 'is_best_effort', 'is_transient_local', 'joint_state_arrays',
    'make_qos', 'normalize_cdr', 'pose_arrays', 'read_bag', 'read_raw',
    'trajectory_point_arrays',
]
