"""CDR byte-level helpers: the shared type store and the exact length of a CDR message.

Why this exists (measured on this stack, rclpy 7.1.6 + rmw_fastrtps_cpp, rosbags 0.11.9):

* ``rclpy.serialization.serialize_message`` returns a buffer 8-12 bytes longer than the CDR
  encoding of the message for types that end in a sequence (``sensor_msgs/JointState`` with
  0..5 names: 44 bytes for an exact length of 36, ..., 108 for 96). The extra bytes are not
  zero: they are uninitialised memory from the serializer's buffer.
* rosbags' ``Typestore.deserialize_cdr`` accepts at most 3 trailing bytes (CDR end padding) and
  rejects anything longer with ``SerdeError: CDR message size mismatch``.
* Raw bytes delivered by an rclpy subscription with ``raw=True`` were exact in every case
  measured (String, JointState, DiagnosticStatus), but other publishers (serialize_message
  users, other middlewares) can hand over padded buffers.

The fix chosen: every buffer written to a bag is trimmed to its exact CDR length, computed by
running rosbags' own deserializer on it (the position where it stops, plus the 4-byte
encapsulation header). Trimming never changes the message: rclpy's
``deserialize_message`` reads the trimmed buffer to the same values (checked in the tests),
and it costs one deserialisation per message (tens of microseconds for a JointState). The
alternative, rclpy deserialise + rosbags re-serialise, needs a field-by-field copy between the
two message classes and was not needed.
"""
import struct
from typing import Union

from rosbags.typesys import get_typestore, Stores

from predictive_ik.errors import InputError

#: CDR encapsulation header: 2 bytes representation id + 2 bytes options (OMG XTypes 7.4.3.4).
CDR_HEADER_BYTES = 4
#: Representation ids rosbags reads: CDR big endian, CDR little endian.
_CDR_IDS = (b'\x00\x00', b'\x00\x01')

#: The message definitions of ROS 2 Jazzy, the distribution this package runs on.
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

Buffer = Union[bytes, bytearray, memoryview]


def exact_cdr_length(raw: Buffer, msgtype: str, typestore=TYPESTORE) -> int:
    """Length [bytes] of the CDR message at the start of ``raw``, header included.

    Args:
        raw: serialized message (encapsulation header + CDR body), possibly padded.
        msgtype: ROS 2 type name, e.g. ``'sensor_msgs/msg/JointState'``.
        typestore: rosbags type store that knows ``msgtype``.

    Returns:
        ``4 + pos`` where ``pos`` is where rosbags' deserializer stops in the body.

    Raises:
        InputError: unknown type, bad encapsulation header, or a truncated/corrupt buffer.
    """
    view = memoryview(raw)
    if len(view) < CDR_HEADER_BYTES or bytes(view[:2]) not in _CDR_IDS:
        raise InputError(f'raw {msgtype} message has no CDR header: {bytes(view[:4])!r}')
    try:
        msgdef = typestore.get_msgdef(msgtype)
    except KeyError as exc:
        raise InputError(f'msgtype {msgtype!r} is not in the type store') from exc
    func = msgdef.deserialize_cdr_le if view[1] else msgdef.deserialize_cdr_be
    try:
        _, pos = func(view[CDR_HEADER_BYTES:], 0, msgdef.cls, typestore)
    except (IndexError, ValueError, UnicodeDecodeError, struct.error) as exc:
        raise InputError(f'raw {msgtype} message of {len(view)} bytes is corrupt: {exc}') from exc
    length = CDR_HEADER_BYTES + pos
    if length > len(view):
        raise InputError(f'raw {msgtype} message is truncated: {len(view)} < {length} bytes')
    return length


def normalize_cdr(raw: Buffer, msgtype: str, typestore=TYPESTORE) -> bytes:
    """``raw`` trimmed to its exact CDR length, so that rosbags can deserialize it.

    Args:
        raw: serialized message, possibly carrying trailing padding or garbage.
        msgtype: ROS 2 type name.
        typestore: rosbags type store.

    Returns:
        The exact message bytes (the input itself when it already is exact bytes).
    """
    length = exact_cdr_length(raw, msgtype, typestore)
    if length == len(raw) and isinstance(raw, bytes):
        return raw
    return bytes(memoryview(raw)[:length])
