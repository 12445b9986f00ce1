"""Reading serialized nav_msgs/Path without rclpy's deserialisation (the IK node's path input).

``rclpy.serialization.deserialize_message`` of X1 as sent by ``send_path`` (829 poses) takes
about 40 ms in one C call that holds the GIL: run in the 1 ms loop, or in a worker thread, it
stops the IK ticks for that long. :func:`path_from_cdr` reads the same bytes with ``struct``
in plain Python (a worker thread gives the GIL back every switch interval) into light objects
with the attributes :func:`predictive_ik.ros.path_input.parse_path` reads:
``header.frame_id``, ``poses[i].header.stamp.sec / .nanosec``, ``poses[i].header.frame_id``,
``poses[i].pose.position.x / .y / .z`` (orientations are skipped: the task is the position).

Layout: plain CDR, little endian (encapsulation 0x0001, alignment counted from the byte after
the 4-byte encapsulation header), see :mod:`predictive_ik.ros.joint_state_cdr`::

    header (stamp int32 + uint32, frame_id string), poses sequence<PoseStamped>,
    PoseStamped = header, position 3 x float64, orientation 4 x float64

Anything else returns None (the caller falls back to rclpy).
"""
import struct
from typing import List, Optional

from predictive_ik.ros.joint_state_cdr import CDR_LE, HEADER

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_POINT = struct.Struct('<3d')
#: Bytes of a Pose: position (3) and orientation (4) float64.
POSE_BYTES = 7 * 8


class _Stamp:
    __slots__ = ('sec', 'nanosec')

    def __init__(self, sec: int, nanosec: int):
        self.sec, self.nanosec = sec, nanosec


class _Header:
    __slots__ = ('stamp', 'frame_id')

    def __init__(self, sec: int, nanosec: int, frame_id: str):
        self.stamp, self.frame_id = _Stamp(sec, nanosec), frame_id


class _Point:
    __slots__ = ('x', 'y', 'z')

    def __init__(self, x: float, y: float, z: float):
        self.x, self.y, self.z = x, y, z


class _Pose:
    __slots__ = ('position',)

    def __init__(self, point: _Point):
        self.position = point


class PoseStampedView:
    """``header`` (stamp, frame_id) and ``pose.position`` of one pose of the Path."""

    __slots__ = ('header', 'pose')

    def __init__(self, header: _Header, pose: _Pose):
        """Hold the header and the pose."""
        self.header, self.pose = header, pose


class PathView:
    """``header`` and ``poses`` (a list of :class:`PoseStampedView`) of a Path."""

    __slots__ = ('header', 'poses')

    def __init__(self, header: _Header, poses: List[PoseStampedView]):
        """Hold the header and the poses."""
        self.header, self.poses = header, poses


def _string(raw: bytes, o: int):
    """(text, next offset) of the CDR string at offset ``o`` (already 4-aligned)."""
    length = _U32.unpack_from(raw, o)[0]
    end = o + 4 + length
    if length == 0 or end > len(raw) or raw[end - 1] != 0:
        raise ValueError(f'bad CDR string at byte {o}')
    return raw[o + 4:end - 1].decode('utf-8'), end


def _align(o: int, n: int) -> int:
    return o + (-(o - HEADER) % n)


def path_pose_count(raw: bytes) -> Optional[int]:
    """Return the number of poses of a serialized Path (None when not plain LE CDR)."""
    try:
        if raw[:2] != CDR_LE:
            return None
        _, o = _string(raw, HEADER + 8)
        return _U32.unpack_from(raw, _align(o, 4))[0]
    except (struct.error, ValueError, UnicodeDecodeError):
        return None


def _layout(raw: bytes):
    """Return (header frame_id, iterator of (stamp offset, frame_id bytes, position offset)).

    The iterator walks the poses and raises ValueError (or struct.error) at the first one that
    is not plain little-endian CDR, as does this call for the header.
    """
    if raw[:2] != CDR_LE:
        raise ValueError('not plain little-endian CDR')
    frame_id, o = _string(raw, HEADER + 8)
    o = _align(o, 4)
    count = _U32.unpack_from(raw, o)[0]
    if count * (8 + 4 + 1 + POSE_BYTES) > len(raw):    # cheap bound before the walk
        raise ValueError(f'{count} poses cannot fit in {len(raw)} bytes')
    return frame_id, _pose_offsets(raw, o + 4, count)


def _pose_offsets(raw: bytes, o: int, count: int):
    for _ in range(count):
        o = _align(o, 4)
        length = _U32.unpack_from(raw, o + 8)[0]
        end = o + 12 + length
        if length == 0 or end > len(raw) or raw[end - 1] != 0:
            raise ValueError(f'bad CDR string at byte {o + 8}')
        position = _align(end, 8)
        if position + POSE_BYTES > len(raw):
            raise ValueError(f'pose at byte {o} is cut off')
        yield o, raw[o + 12:end - 1], position
        o = position + POSE_BYTES


def path_from_cdr(raw: bytes) -> Optional[PathView]:
    """Return a :class:`PathView` of serialized nav_msgs/Path bytes, or None (see module doc)."""
    try:
        frame_id, poses_at = _layout(raw)
        header = _Header(*_STAMP.unpack_from(raw, HEADER), frame_id)
        poses = []
        last_frame, last_text = None, ''
        for stamp_at, frame, position_at in poses_at:
            if frame != last_frame:                         # one str for a repeated frame
                last_frame, last_text = frame, frame.decode('utf-8')
            poses.append(PoseStampedView(_Header(*_STAMP.unpack_from(raw, stamp_at), last_text),
                                         _Pose(_Point(*_POINT.unpack_from(raw, position_at)))))
        return PathView(header, poses)
    except (struct.error, ValueError, UnicodeDecodeError):
        return None


def stamp_offsets(raw: bytes) -> Optional[List[int]]:
    """Byte offsets of the stamps (header first, then each pose's) of a serialized Path.

    For re-sending one Path with new stamps without building and serialising it again (X1,
    829 poses: 19 + 8 ms in rclpy; restamp 0.9 ms): write ``sec, nanosec`` (``<iI``) at each
    offset. None when not plain LE CDR.
    """
    try:
        _, poses_at = _layout(raw)
        return [HEADER] + [stamp_at for stamp_at, _, _ in poses_at]
    except (struct.error, ValueError, UnicodeDecodeError):
        return None


def restamp(raw: bytes, offsets: List[int], stamps_ns) -> bytes:
    """Return a copy of ``raw`` with stamp i set to ``stamps_ns[i]`` [ns] (see stamp_offsets)."""
    out = bytearray(raw)
    for o, ns in zip(offsets, stamps_ns):
        _STAMP.pack_into(out, o, *divmod(int(ns), 1_000_000_000))
    return bytes(out)
