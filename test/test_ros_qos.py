"""QoS of every subscription: a publisher made the usual way (depth 10) is heard.

``create_publisher(T, topic, 10)`` gives RELIABLE, VOLATILE, KEEP_LAST 10. A subscription that
asks for more (TRANSIENT_LOCAL) is incompatible with it and DDS drops every message: these
tests make the default publishers and check that they are matched and delivered.
"""
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from conftest import circle_points, EchoPlant, HOME_TCP, ik_node, path_msg
from predictive_ik.paths import path_x2
from predictive_ik.ros.send_path import sample_path, SendPathNode
from predictive_ik.ros.sim_node import SimNode
from ros_harness import RosEnv

pytestmark = pytest.mark.dds

TIMEOUT = 20.0      # [s] bound of a wait


def _default_publisher(env, msg_type, topic):
    pub = env.node(f'user_{msg_type.__name__.lower()}').create_publisher(msg_type, topic, 10)
    qos = pub.qos_profile
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.VOLATILE and qos.depth == 10
    return pub


def test_every_subscription_matches_a_default_publisher():
    with RosEnv() as env:
        ik_node(env)
        env.add(SimNode(context=env.context, namespace=env.namespace))
        pubs = {topic: _default_publisher(env, t, topic) for topic, t in (
            ('predictive_ik/path', Path), ('joint_states', JointState),
            ('predictive_ik/joint_command', JointTrajectoryPoint))}
        # get_subscription_count() counts matched (QoS-compatible) subscriptions only
        assert env.spin_until(lambda: all(p.get_subscription_count() > 0
                                          for p in pubs.values()), TIMEOUT), {
            t: p.get_subscription_count() for t, p in pubs.items()}


def test_default_qos_path_publisher_is_followed():
    with RosEnv() as env:
        env.add(EchoPlant(env.context, env.namespace))
        ik = ik_node(env, state_timeout=0.2)    # the test process's own stalls are not tested
        pub = _default_publisher(env, Path, 'predictive_ik/path')
        assert env.spin_until(lambda: ik.have_state and pub.get_subscription_count() > 0,
                              TIMEOUT)
        pts = circle_points(HOME_TCP + [0.0, -0.03, 0.0], 0.03, n=60)
        pub.publish(path_msg(pts, 0.5))
        assert env.spin_until(lambda: ik.state == 'done', TIMEOUT), list(ik.events)
        assert ik.paths_received == 1 and ik.paths_adopted == 1 and not ik.rejections
        assert np.linalg.norm(ik.kin.tcp(ik.ctl.z[:, 0]) - pts[-1]) < 1e-3


def test_send_path_reaches_a_volatile_subscriber_that_joins_later():
    with RosEnv() as env:
        sender = env.add(SendPathNode(sample_path(path_x2(), 1.2), context=env.context,
                                      namespace=env.namespace))
        env.spin_for(0.3)                       # published before anyone listens
        got = env.probe().listen('predictive_ik/path', Path, qos=10)
        assert env.spin_until(lambda: len(got) >= 1, TIMEOUT)
        assert sender.publications >= 2         # once at start, again on the match
        assert len(got[0].poses) == len(sender.message.poses)
