"""Message <-> numpy conversions: name matching, lengths, durations, paths."""
from nav_msgs.msg import Path
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from predictive_ik.errors import InputError
from predictive_ik.ros.conversions import (arrays_to_joint_state, arrays_to_trajectory_point,
                                           duration_to_seconds, joint_state_to_arrays,
                                           JointStateMapper, ns_to_time, path_to_points,
                                           points_to_path, seconds_to_duration, time_to_ns,
                                           trajectory_point_to_arrays)

JOINTS = ['planar_1', 'planar_2', 'iiwa_1']


def test_joint_state_any_order_extra_joints_ignored():
    msg = JointState(name=['gripper', 'iiwa_1', 'planar_1', 'planar_2'],
                     position=[9.0, 3.0, 1.0, 2.0], velocity=[-9.0, -3.0, -1.0, -2.0])
    q, qd = joint_state_to_arrays(msg, JOINTS)
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(qd, [-1.0, -2.0, -3.0])


def test_joint_state_mapper_writes_in_place_and_follows_name_changes():
    mapper = JointStateMapper(JOINTS)
    q, qd = np.zeros(3), np.zeros(3)
    out_q, out_qd = mapper.read(JointState(name=JOINTS, position=[1.0, 2.0, 3.0]), q, qd)
    assert out_q is q and out_qd is None
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])
    mapper.read(JointState(name=JOINTS[::-1], position=[1.0, 2.0, 3.0],
                           velocity=[4.0, 5.0, 6.0]), q, qd)
    np.testing.assert_array_equal(q, [3.0, 2.0, 1.0])
    np.testing.assert_array_equal(qd, [6.0, 5.0, 4.0])


def test_joint_state_missing_joint_is_named():
    msg = JointState(name=['planar_1', 'iiwa_1'], position=[1.0, 3.0])
    with pytest.raises(InputError, match='planar_2'):
        joint_state_to_arrays(msg, JOINTS)


@pytest.mark.parametrize('position, velocity, field', [
    ([1.0, 2.0], [], 'position'),
    ([1.0, 2.0, 3.0], [1.0], 'velocity'),
])
def test_joint_state_wrong_length(position, velocity, field):
    msg = JointState(name=JOINTS, position=position, velocity=velocity)
    with pytest.raises(InputError, match=field):
        joint_state_to_arrays(msg, JOINTS)


def test_joint_state_duplicates_rejected():
    with pytest.raises(InputError, match='duplicates'):
        JointStateMapper(['a', 'a'])
    with pytest.raises(InputError, match='duplicates'):
        joint_state_to_arrays(JointState(name=['a', 'a'], position=[1.0, 2.0]), ['a'])


def test_arrays_to_joint_state_round_trip_and_stamp():
    msg = arrays_to_joint_state(JOINTS, [0.1, 0.2, 0.3], qd=[1.0, 2.0, 3.0],
                                stamp_ns=3_250_000_000)
    assert list(msg.name) == JOINTS
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 250_000_000)
    q, qd = joint_state_to_arrays(msg, JOINTS[::-1])
    np.testing.assert_allclose(q, [0.3, 0.2, 0.1])
    np.testing.assert_allclose(qd, [3.0, 2.0, 1.0])
    with pytest.raises(InputError, match='velocity has 2'):
        arrays_to_joint_state(JOINTS, [0.1, 0.2, 0.3], qd=[1.0, 2.0])


def test_trajectory_point_round_trip():
    msg = arrays_to_trajectory_point([1.0, 2.0], [0.5, -0.5], [3.0, 4.0], time_from_start=0.001)
    assert (msg.time_from_start.sec, msg.time_from_start.nanosec) == (0, 1_000_000)
    q, qd, qdd = trajectory_point_to_arrays(msg, 2)
    np.testing.assert_array_equal(q, [1.0, 2.0])
    np.testing.assert_array_equal(qd, [0.5, -0.5])
    np.testing.assert_array_equal(qdd, [3.0, 4.0])


def test_trajectory_point_absent_fields_are_zero_and_lengths_checked():
    q, qd, qdd = trajectory_point_to_arrays(JointTrajectoryPoint(positions=[1.0, 2.0]), 2)
    np.testing.assert_array_equal(qd, [0.0, 0.0])
    np.testing.assert_array_equal(qdd, [0.0, 0.0])
    with pytest.raises(InputError, match='positions has 2 entries, expected 3'):
        trajectory_point_to_arrays(JointTrajectoryPoint(positions=[1.0, 2.0]), 3)
    with pytest.raises(InputError, match='velocities has 1'):
        trajectory_point_to_arrays(JointTrajectoryPoint(positions=[1.0, 2.0], velocities=[1.0]),
                                   2)
    with pytest.raises(InputError, match='not finite'):
        trajectory_point_to_arrays(JointTrajectoryPoint(positions=[1.0, float('nan')]), 2)
    with pytest.raises(InputError, match='accelerations has 1'):
        arrays_to_trajectory_point([1.0, 2.0], qdd=[1.0])


@pytest.mark.parametrize('t, sec, nanosec', [(1.5, 1, 500_000_000), (0.0, 0, 0),
                                             (-0.25, -1, 750_000_000), (2.000000001, 2, 1)])
def test_duration_helpers(t, sec, nanosec):
    d = seconds_to_duration(t)
    assert (d.sec, d.nanosec) == (sec, nanosec)
    assert duration_to_seconds(d) == pytest.approx(t, abs=1e-9)
    stamp = ns_to_time(sec * 1_000_000_000 + nanosec)
    assert time_to_ns(stamp) == sec * 1_000_000_000 + nanosec


def test_path_round_trip_relative_stamps():
    pts = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.2, 0.05, 1.0]])
    t = np.array([0.0, 0.4, 1.25])
    msg = points_to_path(pts, t, frame_id='world', stamp_ns=10_000_000_000)
    assert msg.header.frame_id == 'world'
    assert msg.poses[2].header.stamp.sec == 11 and msg.poses[2].header.stamp.nanosec == 25e7
    out = path_to_points(msg)
    np.testing.assert_allclose(out.points, pts)
    np.testing.assert_allclose(out.t, t, atol=1e-9)
    assert out.t0_ns == 10_000_000_000 and out.frame_id == 'world'


def test_path_errors():
    with pytest.raises(InputError, match='empty'):
        path_to_points(Path())
    msg = points_to_path(np.zeros((3, 3)), [0.0, 0.5, 0.2])
    with pytest.raises(InputError, match=r'poses\[2\]'):
        path_to_points(msg)
    with pytest.raises(InputError, match='shape'):
        points_to_path(np.zeros((3, 2)), [0.0, 0.5, 1.0])
