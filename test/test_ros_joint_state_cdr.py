"""The raw JointState reader agrees with rclpy's deserialisation, and falls back when unsure."""
import array

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from predictive_ik.ros.joint_state_cdr import JointStateCdr, JointStateReader

NAMES = [f'iiwa_{k}' for k in range(1, 8)] + ['planar_1', 'planar_2']
_text = st.text(st.characters(codec='utf-8', exclude_characters='\x00'), max_size=12)
_floats = st.floats(allow_nan=False, width=64)


def _message(names, frame_id, position, velocity, effort, stamp=(3, 4)):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = array.array('d', position)
    msg.velocity = array.array('d', velocity)
    msg.effort = array.array('d', effort)
    return msg


def _assert_same(view, msg):
    assert view.name == list(msg.name)
    for field in ('position', 'velocity', 'effort'):
        np.testing.assert_array_equal(getattr(view, field), np.array(getattr(msg, field)))
    assert view.stamp_ns == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@settings(max_examples=200, deadline=None)
@given(names=st.lists(_text, max_size=6), frame_id=_text,
       arrays=st.lists(st.lists(_floats, max_size=5), min_size=3, max_size=3),
       stamp=st.tuples(st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(0, 999_999_999)))
def test_matches_deserialize(names, frame_id, arrays, stamp):
    msg = _message(names, frame_id, *arrays, stamp=stamp)
    raw = serialize_message(msg)
    _assert_same(JointStateCdr().parse(raw), deserialize_message(raw, JointState))


def test_names_cached_and_changed():
    parser = JointStateCdr()
    q = np.arange(9.0)
    first = parser.parse(serialize_message(_message(NAMES, 'world', q, -q, [])))
    names = first.name
    second = parser.parse(serialize_message(_message(NAMES, 'w', 2 * q, q, q)))
    assert second.name is names          # same serialized names: the list is reused
    np.testing.assert_array_equal(second.position, 2 * q)
    np.testing.assert_array_equal(second.effort, q)
    third = parser.parse(serialize_message(_message(NAMES[::-1], 'w', q, q, [])))
    assert third.name == NAMES[::-1]
    assert third.effort.size == 0


@pytest.mark.parametrize('cut', [1, 3, 8, 20, 60, 150])
def test_truncated_or_foreign_bytes_give_none(cut):
    raw = serialize_message(_message(NAMES, 'world', np.ones(9), np.ones(9), np.ones(9)))
    assert JointStateCdr().parse(raw[:-cut]) is None
    assert JointStateCdr().parse(b'\x00\x00' + raw[2:]) is None      # big endian header


def _reader():
    lo, hi, vmax = -np.ones(9), np.ones(9), 2.0 * np.ones(9)
    return JointStateReader(NAMES, lo, hi, vmax)


def test_reader_orders_and_accepts_inside_the_bounds():
    parser, reader = JointStateCdr(), _reader()
    q = np.linspace(-0.9, 0.9, 9)
    qd = np.linspace(-1.9, 1.9, 9)
    order = [8, 0, 7, 1, 6, 2, 5, 3, 4]
    names = [NAMES[k] for k in order] + ['extra']
    msg = _message(names, 'world', list(q[order]) + [50.0], list(qd[order]) + [0.0], [])
    assert reader.read(parser.parse(serialize_message(msg)))
    np.testing.assert_array_equal(reader.q, q)
    np.testing.assert_array_equal(reader.qd, qd)
    assert reader.read(msg)                        # a deserialized message works too
    assert reader.read(_message(NAMES, '', q, [], []))
    np.testing.assert_array_equal(reader.qd, np.zeros(9))


@pytest.mark.parametrize('k, q_k, qd_k', [(3, 1.01, 0.0), (0, -1.01, 0.0), (8, 0.0, 2.01),
                                          (5, 0.0, -2.01), (2, np.nan, 0.0), (4, 0.0, np.inf)])
def test_reader_declines_outside_the_bounds(k, q_k, qd_k):
    q, qd = np.zeros(9), np.zeros(9)
    q[k], qd[k] = q_k, qd_k
    parser, reader = JointStateCdr(), _reader()
    assert not reader.read(parser.parse(serialize_message(_message(NAMES, 'w', q, qd, []))))


def test_reader_declines_malformed():
    reader, q = _reader(), np.zeros(9)
    assert not reader.read(_message(NAMES[:-1], 'w', q[:-1], [], []))        # missing joint
    assert not reader.read(_message(NAMES + NAMES[:1], 'w', np.zeros(10), [], []))  # dup
    assert not reader.read(_message(NAMES, 'w', q[:5], [], []))              # short position
    assert not reader.read(_message(NAMES, 'w', q, q[:3], []))               # short velocity
