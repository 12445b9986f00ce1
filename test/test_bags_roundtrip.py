"""Bags written with BagWriter read back with rosbags and with rclpy, in mcap and sqlite3."""
import subprocess
import sys

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.serde import SerdeError
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectoryPoint

from predictive_ik.bags import (bag_topics, BagWriter, exact_cdr_length, float64_arrays,
                                is_transient_local, joint_state_arrays, make_qos,
                                normalize_cdr, pose_arrays, read_bag, read_raw,
                                trajectory_point_arrays, TYPESTORE)
from predictive_ik.errors import InputError
from predictive_ik.ros.conversions import (arrays_to_joint_state, arrays_to_trajectory_point,
                                           points_to_path)

JOINTS = ['j1', 'j2', 'j3']  # odd number of names: the case where rclpy pads the buffer
T0 = 1_700_000_000_000_000_000  # an absolute bag time [ns]
DT = 1_000_000  # 1 ms [ns]


def _pose(x):
    p = PoseStamped()
    p.header.frame_id = 'world'
    p.pose.position.x, p.pose.position.y, p.pose.position.z = x, 2.0 * x, 1.0
    p.pose.orientation.w = 1.0
    return p


def _messages(n=5):
    """(topic, msgtype, rclpy message) triples, time-ordered."""
    out = []
    for k in range(n):
        q = np.array([0.1, 0.2, 0.3]) * k
        out.append(('/joint_states', 'sensor_msgs/msg/JointState',
                    arrays_to_joint_state(JOINTS, q, qd=-q, stamp_ns=T0 + k * DT)))
        out.append(('/cmd', 'trajectory_msgs/msg/JointTrajectoryPoint',
                    arrays_to_trajectory_point(q, q + 1.0, q + 2.0, time_from_start=0.001 * k)))
        out.append(('/scaling', 'std_msgs/msg/Float64', Float64(data=1.0 - 0.1 * k)))
        out.append(('/tcp', 'geometry_msgs/msg/PoseStamped', _pose(0.01 * k)))
    out.append(('/path', 'nav_msgs/msg/Path',
                points_to_path(np.eye(3), [0.0, 0.5, 1.0], stamp_ns=T0)))
    return out


def _write(path, storage, normalize=True):
    msgs = _messages()
    with BagWriter(path, storage=storage, normalize=normalize) as bag:
        for i, (topic, msgtype, msg) in enumerate(msgs):
            qos = [make_qos(transient_local=topic == '/path')]
            bag.add_topic(topic, msgtype, qos=qos)
            bag.write(topic, T0 + i * DT, serialize_message(msg))
    return msgs


def test_rclpy_serialization_is_padded_and_trimming_fixes_it():
    """The raw problem: serialize_message output is longer than the CDR message."""
    raw = serialize_message(JointState(name=JOINTS, position=[1.0, 2.0, 3.0]))
    with pytest.raises(SerdeError, match='size mismatch'):
        TYPESTORE.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
    exact = exact_cdr_length(raw, 'sensor_msgs/msg/JointState')
    assert exact < len(raw)
    trimmed = normalize_cdr(raw, 'sensor_msgs/msg/JointState')
    assert len(trimmed) == exact
    msg = TYPESTORE.deserialize_cdr(trimmed, 'sensor_msgs/msg/JointState')
    assert list(msg.name) == JOINTS
    np.testing.assert_array_equal(msg.position, [1.0, 2.0, 3.0])
    back = deserialize_message(trimmed, JointState)
    assert list(back.name) == JOINTS and list(back.position) == [1.0, 2.0, 3.0]


def test_exact_cdr_length_rejects_garbage():
    with pytest.raises(InputError, match='no CDR header'):
        exact_cdr_length(b'\x07\x07\x00\x00', 'std_msgs/msg/Float64')
    with pytest.raises(InputError, match='not in the type store'):
        exact_cdr_length(b'\x00\x01\x00\x00', 'nope_msgs/msg/Nope')
    with pytest.raises(InputError, match='corrupt|truncated'):
        exact_cdr_length(b'\x00\x01\x00\x00\x01', 'std_msgs/msg/Float64')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_write_read_rosbags_and_rclpy(tmp_path, storage):
    path = tmp_path / 'bag'
    msgs = _write(path, storage)
    read = list(read_bag(path))
    assert [(m.topic, m.msgtype) for m in read] == [(t, ty) for t, ty, _ in msgs]
    assert [m.t_ns for m in read] == [T0 + i * DT for i in range(len(msgs))]
    classes = {'sensor_msgs/msg/JointState': JointState, 'std_msgs/msg/Float64': Float64,
               'trajectory_msgs/msg/JointTrajectoryPoint': JointTrajectoryPoint,
               'geometry_msgs/msg/PoseStamped': PoseStamped, 'nav_msgs/msg/Path': Path}
    for (_, msgtype, original), raw in zip(msgs, read_raw(path)):
        assert deserialize_message(raw.msg, classes[msgtype]) == original

    js = joint_state_arrays([m for m in read if m.topic == '/joint_states'], ['j3', 'j1'])
    np.testing.assert_allclose(js.position[:, 0], 0.3 * np.arange(5))
    np.testing.assert_allclose(js.velocity[:, 1], -0.1 * np.arange(5))
    np.testing.assert_allclose(js.stamp - js.stamp[0], 1e-3 * np.arange(5), atol=1e-6)
    cmd = trajectory_point_arrays([m for m in read if m.topic == '/cmd'])
    np.testing.assert_allclose(cmd.accelerations[-1], [2.4, 2.8, 3.2])
    np.testing.assert_allclose(cmd.time_from_start, 1e-3 * np.arange(5))
    s = float64_arrays([m for m in read if m.topic == '/scaling'])
    np.testing.assert_allclose(s.data, [1.0, 0.9, 0.8, 0.7, 0.6])
    tcp = pose_arrays([m for m in read if m.topic == '/tcp'])
    np.testing.assert_allclose(tcp.position[4], [0.04, 0.08, 1.0])
    np.testing.assert_allclose(tcp.orientation[:, 3], 1.0)

    info = bag_topics(path)
    assert info['/joint_states'].count == 5 and info['/path'].count == 1
    assert is_transient_local(info['/path'].qos)
    assert not is_transient_local(info['/scaling'].qos)


def test_unnormalized_bag_is_unreadable_by_rosbags(tmp_path):
    """Without the trimming the very same bag fails in rosbags: the fix is needed."""
    _write(tmp_path / 'raw', 'mcap', normalize=False)
    with pytest.raises(SerdeError, match='size mismatch'):
        list(read_bag(tmp_path / 'raw', topics=['/joint_states']))


def test_topic_filter_and_errors(tmp_path):
    path = tmp_path / 'bag'
    _write(path, 'sqlite3')
    assert {m.topic for m in read_bag(path, topics=['/scaling'])} == {'/scaling'}
    with pytest.raises(InputError, match='/nope'):
        list(read_bag(path, topics=['/nope']))
    with pytest.raises(InputError, match='does not exist'):
        list(read_bag(tmp_path / 'missing'))
    with pytest.raises(InputError, match='exists'):
        BagWriter(path)
    with pytest.raises(InputError, match='storage'):
        BagWriter(tmp_path / 'x', storage='rosbag1')
    with BagWriter(tmp_path / 'y') as bag:
        with pytest.raises(InputError, match='not registered'):
            bag.write('/a', 0, serialize_message(Float64()))
        bag.add_topic('/a', 'std_msgs/msg/Float64')
        with pytest.raises(InputError, match='registered as'):
            bag.add_topic('/a', 'std_msgs/msg/String')
        with pytest.raises(InputError, match='not in the type store'):
            bag.add_topic('/b', 'nope_msgs/msg/Nope')
    with pytest.raises(InputError, match='closed'):
        bag.write('/a', 0, serialize_message(Float64()))


def test_write_message_rosbags_object(tmp_path):
    msg_cls = TYPESTORE.types['std_msgs/msg/Float64']
    with BagWriter(tmp_path / 'bag') as bag:
        for k in range(3):
            bag.write_message('/s', k, msg_cls(data=float(k)))
        assert bag.count('/s') == 3
    np.testing.assert_array_equal(float64_arrays(read_bag(tmp_path / 'bag')).data, [0, 1, 2])


def test_bags_package_is_ros_free():
    code = ('import sys, predictive_ik.bags; '
            'bad = [m for m in sys.modules if m.split(".")[0] in ("rclpy", "sensor_msgs")]; '
            'sys.exit(1 if bad else 0)')
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0
