"""Zero-copy reading of serialized sensor_msgs/JointState (raw subscription, 1 kHz).

rclpy's deserialisation of a 9-joint JointState builds a message, nine ``str`` and three
``array('d')`` (about 40 us here). A raw subscription hands over the CDR bytes instead;
:class:`JointStateCdr` finds the fields in them and returns numpy views of the three double
sequences, and the name list parsed once. The list is reused while the serialized names stay
the same: each string is compared in place, the padding between strings (uninitialised in
Fast CDR's output) skipped.

Layout (plain CDR, little endian: encapsulation 0x0001; alignment relative to the byte after
the 4-byte encapsulation header)::

    header.stamp.sec int32, header.stamp.nanosec uint32, header.frame_id string,
    name sequence<string>, position / velocity / effort sequence<float64>

a string being ``uint32 length`` (NUL included) + bytes, a sequence ``uint32 count`` +
elements, each primitive aligned to its size. Anything else (big endian, XCDR2, truncated or
inconsistent bytes) is left to ``rclpy.serialization.deserialize_message`` by the caller
(:meth:`JointStateCdr.parse` returns None).
"""
import struct
from typing import List, Optional

import numpy as np

#: Encapsulation header of plain CDR, little endian (what rmw_fastrtps writes).
CDR_LE = b'\x00\x01'
#: Encapsulation header size [bytes]; CDR alignment counts from its end.
HEADER = 4
_U32 = struct.Struct('<I')
_DOUBLE = np.dtype('<f8')
_EMPTY = np.zeros(0, dtype=_DOUBLE)
NS_PER_S = 1_000_000_000


class JointStateView:
    """The JointState fields that the IK node reads: ``name``, ``position``, ``velocity``.

    ``position``, ``velocity`` and ``effort`` are read-only float64 views into the serialized
    bytes (valid until the next :meth:`JointStateCdr.parse`); ``stamp_ns`` is the header stamp
    [ns].
    """

    __slots__ = ('name', 'position', 'velocity', 'effort', 'stamp_ns')

    def __init__(self):
        """Create an empty view."""
        self.name: List[str] = []
        self.position = self.velocity = self.effort = _EMPTY
        self.stamp_ns = 0


class JointStateCdr:
    """Parser of serialized JointState messages into one reused :class:`JointStateView`."""

    def __init__(self):
        """Create the parser (no names cached yet)."""
        self.view = JointStateView()
        # the names last parsed: (offset from the first string, length prefix + bytes) each,
        # the padding between strings left out (Fast CDR leaves it uninitialised)
        self._segments = ()
        self._names_size = 0
        self._names_count = -1

    def parse(self, raw: bytes) -> Optional[JointStateView]:
        """Return the view of ``raw``, or None when it is not plain little-endian CDR.

        Costs a few microseconds when the names are the same as in the previous message.
        """
        try:
            return self._parse(raw)
        except (struct.error, ValueError, UnicodeDecodeError):
            return None

    def _same_names(self, raw: bytes, start: int) -> bool:
        for offset, segment in self._segments:
            if not raw.startswith(segment, start + offset):
                return False
        return True

    def _parse(self, raw: bytes) -> Optional[JointStateView]:
        if raw[:2] != CDR_LE:
            return None
        size = len(raw)
        sec, nsec = struct.unpack_from('<iI', raw, HEADER)
        o = HEADER + 8
        o += 4 + _U32.unpack_from(raw, o)[0]            # frame_id
        o += -(o - HEADER) % 4
        count = _U32.unpack_from(raw, o)[0]
        o += 4
        if count == self._names_count and self._same_names(raw, o):
            o += self._names_size
        else:
            start, names, segments = o, [], []
            for _ in range(count):
                o += -(o - HEADER) % 4
                length = _U32.unpack_from(raw, o)[0]
                if length == 0 or o + 4 + length > size or raw[o + 3 + length] != 0:
                    return None
                names.append(raw[o + 4:o + 3 + length].decode('utf-8'))
                segments.append((o - start, raw[o:o + 4 + length]))
                o += 4 + length
            self._segments, self._names_size, self._names_count = tuple(segments), o - start, count
            self.view.name = names
        view = self.view
        arrays = []
        # one float64 view of the body (doubles are 8-aligned from its start), sliced below
        doubles = np.frombuffer(raw, dtype=_DOUBLE, count=(size - HEADER) // 8, offset=HEADER)
        for _ in range(3):
            o += -(o - HEADER) % 4
            n = _U32.unpack_from(raw, o)[0]
            o += 4
            if n == 0:
                arrays.append(_EMPTY)
                continue
            o += -(o - HEADER) % 8
            if o + 8 * n > size:
                return None
            k = (o - HEADER) // 8
            arrays.append(doubles[k:k + n])
            o += 8 * n
        view.position, view.velocity, view.effort = arrays
        view.stamp_ns = sec * NS_PER_S + nsec
        return view


class JointStateReader:
    """q [rad], qd [rad/s] in a wanted joint order from a JointState, one combined bound test.

    The accepting fast path of :class:`predictive_ik.ros.path_input.JointStateCheck`: it
    accepts exactly when ``lo <= q <= hi`` and ``|qd| <= qd_max`` hold for every joint (NaN
    fails both), written as ``max(|x - c| * w) <= 1`` over ``x = (q, qd)``, ``c`` the centre
    and ``1 / w`` the half width of the bounds. When it declines (False), the caller runs the
    detailed check, which raises with the field and the value.

    Args:
        joint_names: wanted order (URDF order).
        lo, hi: accepted positions [rad], (n,), slack included.
        qd_max: accepted speed [rad/s], (n,), slack included.
    """

    def __init__(self, joint_names, lo, hi, qd_max):
        """Set up the index map cache and the bounds."""
        self.joint_names = tuple(joint_names)
        n = len(self.joint_names)
        self._x = np.zeros(2 * n)
        self.q, self.qd = self._x[:n], self._x[n:]
        lo2 = np.concatenate([lo, -np.asarray(qd_max, dtype=float)])
        hi2 = np.concatenate([hi, qd_max])
        self._centre = 0.5 * (lo2 + hi2)
        self._weight = 2.0 / (hi2 - lo2)
        self._tmp = np.zeros(2 * n)
        self._names = None          # the name list object the index belongs to
        self._index = np.zeros(n, dtype=np.intp)
        self._identity = False

    def _map(self, names) -> bool:
        lookup = {name: k for k, name in enumerate(names)}
        if len(lookup) != len(names) or any(j not in lookup for j in self.joint_names):
            return False
        self._index[:] = [lookup[j] for j in self.joint_names]
        # names in the wanted order (what sim_node sends): a plain copy instead of a take
        self._identity = len(names) == len(self.joint_names) and bool(
            np.all(self._index == np.arange(len(self.joint_names))))
        self._names = names
        return True

    def read(self, msg) -> bool:
        """Fill :attr:`q`, :attr:`qd` (0 when absent) from ``msg``; False: not accepted."""
        names = msg.name
        # the parser hands over a new list when the names change, so the identity of a view's
        # list is a valid cache key; other messages are mapped every time
        if (names is not self._names or type(msg) is not JointStateView) \
                and not self._map(names):
            return False
        m = len(names)
        position, velocity = msg.position, msg.velocity
        if len(position) != m:
            return False
        if self._identity:
            np.copyto(self.q, position)
        else:
            np.take(position, self._index, out=self.q)
        if len(velocity) == m:
            if self._identity:
                np.copyto(self.qd, velocity)
            else:
                np.take(velocity, self._index, out=self.qd)
        elif len(velocity) == 0:
            self.qd.fill(0.0)
        else:
            return False
        t = self._tmp
        np.subtract(self._x, self._centre, out=t)
        np.abs(t, out=t)
        t *= self._weight
        return bool(t.max() <= 1.0)
