"""The raw Path reader gives what rclpy's deserialisation gives, where parse_path looks."""
from geometry_msgs.msg import PoseStamped
from hypothesis import given, settings, strategies as st
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from predictive_ik.ros.path_cdr import path_from_cdr, path_pose_count, restamp, stamp_offsets
from predictive_ik.ros.path_input import parse_path
from predictive_ik.ros.send_path import path_message, resolve_path, sample_path

_text = st.text(st.characters(codec='utf-8', exclude_characters='\x00'), max_size=7)
_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
_pose = st.tuples(st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(0, 2 ** 32 - 1), _text,
                  st.tuples(_float, _float, _float), st.tuples(_float, _float, _float, _float))


def _path(frame_id, poses):
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 8
    for sec, nsec, frame, xyz, quat in poses:
        ps = PoseStamped()
        ps.header.stamp.sec, ps.header.stamp.nanosec = sec, nsec
        ps.header.frame_id = frame
        p, q = ps.pose.position, ps.pose.orientation
        p.x, p.y, p.z = xyz
        q.x, q.y, q.z, q.w = quat
        msg.poses.append(ps)
    return msg


def _fields(msg):
    return (msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec,
            [(ps.header.stamp.sec, ps.header.stamp.nanosec, ps.header.frame_id,
              ps.pose.position.x, ps.pose.position.y, ps.pose.position.z)
             for ps in msg.poses])


@settings(max_examples=150, deadline=None)
@given(frame_id=_text, poses=st.lists(_pose, max_size=6))
def test_matches_deserialize(frame_id, poses):
    raw = serialize_message(_path(frame_id, poses))
    got, want = _fields(path_from_cdr(raw)), _fields(deserialize_message(raw, Path))
    assert got[:3] == want[:3]
    assert len(got[3]) == len(want[3])
    for a, b in zip(got[3], want[3]):
        assert a[:3] == b[:3]
        np.testing.assert_array_equal(a[3:], b[3:])     # NaN == NaN here
    assert path_pose_count(raw) == len(poses)
    # restamping the bytes gives the message with those stamps (rclpy reads it)
    stamps = [10 ** 9 * (k + 3) + 17 * k for k in range(len(poses) + 1)]
    again = deserialize_message(restamp(raw, stamp_offsets(raw), stamps), Path)
    assert [(s.sec, s.nanosec) for s in [again.header.stamp]
            + [ps.header.stamp for ps in again.poses]] == [divmod(t, 10 ** 9) for t in stamps]
    for a, b in zip(_fields(again)[3], want[3]):
        assert a[2] == b[2]
        np.testing.assert_array_equal(a[3:], b[3:])


def test_x1_parses_like_the_message():
    geometric, t_tot = resolve_path('X1', None, 2.0)
    msg = path_message(sample_path(geometric, t_tot), stamp_ns=10 ** 18)
    raw = serialize_message(msg)
    a = parse_path(path_from_cdr(raw), 'world', 10000)
    b = parse_path(deserialize_message(raw, Path), 'world', 10000)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.t, b.t)
    assert a.key == b.key and a.t_tot == b.t_tot == pytest.approx(2.0)


@pytest.mark.parametrize('cut', [1, 7, 30, 200])
def test_truncated_or_foreign_bytes_give_none(cut):
    raw = serialize_message(_path('world', [(1, 2, 'world', (0.1, 0.2, 0.3), (0, 0, 0, 1))] * 4))
    assert path_from_cdr(raw[:-cut]) is None
    assert path_from_cdr(b'\x00\x00' + raw[2:]) is None
    assert path_pose_count(b'\x00\x00' + raw[2:]) is None
    assert stamp_offsets(raw[:-cut]) is None
    assert stamp_offsets(b'\x00\x00' + raw[2:]) is None
