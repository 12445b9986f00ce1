"""record and replay nodes in process: raw subscriptions -> bag -> rosbags/rclpy, and back."""
import time

from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from predictive_ik.bags import (BagWriter, float64_arrays, make_qos, read_bag, read_raw,
                                TYPESTORE)
from predictive_ik.ros.conversions import points_to_path
from predictive_ik.ros.record_node import RecordNode
from predictive_ik.ros.replay_node import ReplayNode
from predictive_ik.ros.runner import qos_profile
from ros_harness import RosEnv

pytestmark = pytest.mark.dds

TIMEOUT = 5.0  # [s] upper bound of every wait (a failing test stops here)
ODD_NAMES = ['a', 'bb', 'ccc']  # odd count and lengths: buffers that are not 8-byte aligned


def test_record_raw_joint_states_read_back_by_rosbags(tmp_path):
    bag_path = tmp_path / 'bag'
    with RosEnv() as env:
        talker = env.node('talker')
        pub = talker.create_publisher(JointState, 'joint_states', 10)
        path_pub = talker.create_publisher(
            Path, 'predictive_ik/path',
            qos_profile(1, transient_local=True))
        # Published before the recorder exists: only a transient-local subscription gets it.
        path_pub.publish(points_to_path(np.eye(3), [0.0, 1.0, 2.0]))
        rec = env.add(RecordNode(bag_path, topics=['joint_states', 'predictive_ik/path'],
                                 context=env.context, namespace=env.namespace))
        assert env.spin_until(lambda: len(rec.recorded_topics) == 2
                              and pub.get_subscription_count() == 1, TIMEOUT)
        for k in range(7):
            pub.publish(JointState(name=ODD_NAMES, position=[float(k), 0.5, -0.5]))
        topic = env.namespace + '/joint_states'
        assert env.spin_until(lambda: rec.bag.count(topic) == 7
                              and rec.bag.count(env.namespace + '/predictive_ik/path') == 1,
                              TIMEOUT)
    # RosEnv.close destroyed the recorder, which closed the bag.
    msgs = list(read_bag(bag_path, topics=[topic]))
    assert len(msgs) == 7
    assert all(list(m.msg.name) == ODD_NAMES for m in msgs)
    np.testing.assert_array_equal([m.msg.position[0] for m in msgs], np.arange(7.0))
    assert all(a.t_ns <= b.t_ns for a, b in zip(msgs, msgs[1:]))
    raw = list(read_raw(bag_path, topics=[topic]))
    assert list(deserialize_message(raw[3].msg, JointState).position) == [3.0, 0.5, -0.5]
    path_msgs = list(read_bag(bag_path, topics=[env.namespace + '/predictive_ik/path']))
    assert len(path_msgs[0].msg.poses) == 3


def test_record_sqlite3_with_duration(tmp_path):
    with RosEnv() as env:
        talker = env.node('talker')
        pub = talker.create_publisher(Float64, 'predictive_ik/scaling', 10)
        rec = env.add(RecordNode(tmp_path / 'bag', topics=['predictive_ik/scaling'],
                                 storage='sqlite3', duration=1.0, context=env.context,
                                 namespace=env.namespace))
        assert env.spin_until(lambda: pub.get_subscription_count() == 1, TIMEOUT)
        pub.publish(Float64(data=0.25))
        assert env.spin_until(lambda: rec.done, TIMEOUT)
        pub.publish(Float64(data=0.5))  # after the stop: not recorded
        env.spin_for(0.1)
    data = float64_arrays(read_bag(tmp_path / 'bag')).data
    np.testing.assert_array_equal(data, [0.25])


def _make_bag(path, topic, n, dt_ns):
    with BagWriter(path) as bag:
        bag.add_topic(topic, 'std_msgs/msg/Float64', qos=[make_qos()])
        for k in range(n):
            bag.write_message(topic, 5_000_000_000 + k * dt_ns,
                              TYPESTORE.types['std_msgs/msg/Float64'](data=float(k)))


def test_replay_count_order_and_rate(tmp_path):
    n, dt_ns, rate = 30, 20_000_000, 4.0  # 30 messages over 0.58 s, replayed 4x as fast
    with RosEnv() as env:
        topic = env.namespace + '/predictive_ik/scaling'
        _make_bag(tmp_path / 'bag', topic, n, dt_ns)
        probe = env.probe()
        got = probe.listen(topic, Float64, qos=100)
        node = env.add(ReplayNode(tmp_path / 'bag', rate=rate, autostart=False,
                                  context=env.context, namespace=env.namespace))
        assert node.total == n
        assert env.spin_until(
            lambda: node.publishers_by_topic[topic].get_subscription_count() == 1, TIMEOUT)
        t_start = time.monotonic()
        node.start()
        assert env.spin_until(lambda: node.done and len(got) == n, TIMEOUT)
        elapsed = time.monotonic() - t_start
    assert [m.data for m in got] == [float(k) for k in range(n)]
    # Messages are never released early: the replay lasts at least span / rate.
    assert elapsed >= (n - 1) * dt_ns * 1e-9 / rate
    stamps = np.array(probe.stamps_ns[topic])
    assert np.all(np.diff(stamps) >= 0)


def test_record_then_replay_keeps_latched_path(tmp_path):
    """A recorded run (latched path + stream) replays with the recorded QoS."""
    with RosEnv() as env:
        talker = env.node('talker')
        path_pub = talker.create_publisher(Path, 'predictive_ik/path',
                                           qos_profile(1, transient_local=True))
        s_pub = talker.create_publisher(Float64, 'predictive_ik/scaling', 10)
        rec = env.add(RecordNode(tmp_path / 'bag',
                                 topics=['predictive_ik/path', 'predictive_ik/scaling'],
                                 context=env.context, namespace=env.namespace))
        path_pub.publish(points_to_path(np.eye(3), [0.0, 1.0, 2.0]))
        assert env.spin_until(lambda: len(rec.recorded_topics) == 2
                              and s_pub.get_subscription_count() == 1, TIMEOUT)
        for k in range(10):
            s_pub.publish(Float64(data=0.1 * k))
        s_topic = env.namespace + '/predictive_ik/scaling'
        p_topic = env.namespace + '/predictive_ik/path'
        assert env.spin_until(lambda: rec.bag.count(s_topic) == 10
                              and rec.bag.count(p_topic) == 1, TIMEOUT)
        env.executor.remove_node(rec)
        rec.destroy_node()
        env.nodes.remove(rec)
        talker.destroy_publisher(path_pub)
        talker.destroy_publisher(s_pub)

        replay = env.add(ReplayNode(tmp_path / 'bag', rate=10.0, context=env.context,
                                    namespace=env.namespace))
        assert env.spin_until(lambda: replay.done, TIMEOUT)
        # subscribers that join after the replay: only the latched path is still there
        probe = env.probe()
        paths = probe.listen(p_topic, Path, qos=qos_profile(1, transient_local=True))
        late = probe.listen(s_topic, Float64, qos=100)
        assert env.spin_until(lambda: len(paths) == 1, TIMEOUT)
        env.spin_for(0.2)
    assert len(paths[0].poses) == 3 and late == []
    assert replay.published == 11
