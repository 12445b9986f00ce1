"""Reading rosbag2 bags (mcap or sqlite3) with rosbags: raw or deserialized messages."""
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional

from rosbags.rosbag2 import Reader, ReaderError

from predictive_ik.bags.cdr import TYPESTORE
from predictive_ik.errors import InputError


class BagMessage(NamedTuple):
    """One message of a bag: topic, ROS 2 type, receive time [ns], payload."""

    topic: str
    msgtype: str
    t_ns: int
    msg: object  #: rosbags message object (read_bag) or raw CDR bytes (read_raw)


class TopicInfo(NamedTuple):
    """What a bag holds on one topic."""

    msgtype: str
    count: int
    qos: List  #: offered QoS profiles (rosbags ``Qos``) of the recorded publishers


def _open(path) -> Reader:
    path = Path(path)
    if not path.exists():
        raise InputError(f'bag path {str(path)!r} does not exist')
    try:
        reader = Reader(path)
        reader.open()
    except ReaderError as exc:
        raise InputError(f'bag path {str(path)!r} cannot be read: {exc}') from exc
    return reader


def _select(reader: Reader, topics: Optional[Iterable[str]]):
    if topics is None:
        return reader.connections
    wanted = set(topics)
    missing = sorted(wanted - {c.topic for c in reader.connections})
    if missing:
        raise InputError(f'topics {missing} are not in the bag')
    return [c for c in reader.connections if c.topic in wanted]


def bag_topics(path) -> Dict[str, TopicInfo]:
    """Topics of a bag with their type, message count and offered QoS profiles."""
    reader = _open(path)
    try:
        out = {}
        for c in reader.connections:
            qos = list(getattr(c.ext, 'offered_qos_profiles', []) or [])
            prev = out.get(c.topic)
            count = c.msgcount + (prev.count if prev else 0)
            out[c.topic] = TopicInfo(c.msgtype, count, (prev.qos if prev else []) + qos)
        return out
    finally:
        reader.close()


def read_raw(path, topics: Optional[Iterable[str]] = None) -> Iterator[BagMessage]:
    """Iterate the messages of a bag in time order with their raw CDR bytes.

    Args:
        path: bag directory.
        topics: topics to keep (all when None); unknown topics raise ``InputError``.
    """
    reader = _open(path)
    try:
        for conn, t_ns, raw in reader.messages(connections=_select(reader, topics)):
            yield BagMessage(conn.topic, conn.msgtype, int(t_ns), bytes(raw))
    finally:
        reader.close()


def read_bag(path, topics: Optional[Iterable[str]] = None,
             typestore=TYPESTORE) -> Iterator[BagMessage]:
    """Iterate the messages of a bag in time order, deserialized by rosbags.

    Args:
        path: bag directory.
        topics: topics to keep (all when None).
        typestore: rosbags type store (ROS 2 Jazzy by default).

    Yields:
        ``BagMessage(topic, msgtype, t_ns, msg)`` with ``msg`` a rosbags message object.
    """
    for m in read_raw(path, topics):
        yield m._replace(msg=typestore.deserialize_cdr(m.msg, m.msgtype))
