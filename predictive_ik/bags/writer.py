"""Writing rosbag2 bags (mcap or sqlite3) from raw CDR bytes or rosbags messages."""
from pathlib import Path
from typing import Dict, Optional, Sequence

from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from predictive_ik.bags.cdr import Buffer, normalize_cdr, TYPESTORE
from predictive_ik.errors import InputError

#: rosbag2 metadata version written (Jazzy's rosbag2 writes version 9).
BAG_VERSION = 9
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


class BagWriter:
    """A rosbag2 bag opened for writing; one connection per topic.

    Raw buffers are trimmed to their exact CDR length before they are stored (see
    :mod:`predictive_ik.bags.cdr` for why), so every message can be read back both by rosbags
    and by ``rclpy.serialization.deserialize_message``.

    Use as a context manager, or call :meth:`close` (idempotent)::

        with BagWriter('run1', storage='mcap') as bag:
            bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
            bag.write('/joint_states', t_ns, raw)
    """

    def __init__(self, path, storage: str = 'mcap', typestore=TYPESTORE, normalize: bool = True):
        """Create the bag folder ``path`` (it must not exist yet).

        Args:
            path: bag directory to create.
            storage: ``'mcap'`` or ``'sqlite3'``.
            typestore: rosbags type store used for message definitions and trimming.
            normalize: trim raw buffers to their exact CDR length (True) or store them as given.

        Raises:
            InputError: unknown storage, or ``path`` already exists.
        """
        if storage not in STORAGES:
            raise InputError(f'storage must be one of {sorted(STORAGES)}, got {storage!r}')
        self.path = Path(path)
        self.storage = storage
        self.typestore = typestore
        self.normalize = normalize
        try:
            self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
            self._writer.open()
        except WriterError as exc:
            raise InputError(f'bag path {str(self.path)!r}: {exc}') from exc
        self._connections: Dict[str, object] = {}
        self._types: Dict[str, str] = {}
        self._counts: Dict[str, int] = {}
        self._open = True

    def add_topic(self, topic: str, msgtype: str, qos: Sequence = ()) -> None:
        """Register ``topic`` with ROS 2 type ``msgtype`` (e.g. ``'std_msgs/msg/Float64'``).

        Args:
            topic: fully qualified topic name.
            msgtype: type name known to the type store.
            qos: offered QoS profiles (``predictive_ik.bags.qos.make_qos``) stored in metadata.

        Raises:
            InputError: the topic is already registered with another type, or unknown type.
        """
        if topic in self._connections:
            if self._types[topic] != msgtype:
                raise InputError(f'topic {topic!r} is registered as {self._types[topic]}, '
                                 f'got msgtype {msgtype!r}')
            return
        if msgtype not in self.typestore.fielddefs:
            raise InputError(f'msgtype {msgtype!r} of topic {topic!r} is not in the type store')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(qos))
        self._types[topic] = msgtype
        self._counts[topic] = 0

    def write(self, topic: str, t_ns: int, data: Buffer, msgtype: Optional[str] = None) -> None:
        """Store one serialized message.

        Args:
            topic: a registered topic (or any topic when ``msgtype`` is given).
            t_ns: receive time stamp [ns].
            data: CDR buffer (encapsulation header + body), possibly padded.
            msgtype: registers the topic on first use when given.

        Raises:
            InputError: unregistered topic, closed bag or a corrupt buffer.
        """
        if not self._open:
            raise InputError(f'bag {str(self.path)!r} is closed')
        if topic not in self._connections:
            if msgtype is None:
                raise InputError(f'topic {topic!r} is not registered in bag {str(self.path)!r}')
            self.add_topic(topic, msgtype)
        if self.normalize:
            data = normalize_cdr(data, self._types[topic], self.typestore)
        self._writer.write(self._connections[topic], int(t_ns), data)
        self._counts[topic] += 1

    def write_message(self, topic: str, t_ns: int, msg) -> None:
        """Serialize a rosbags message object (its ``__msgtype__``) and store it."""
        msgtype = msg.__msgtype__
        raw = self.typestore.serialize_cdr(msg, msgtype)
        self.write(topic, t_ns, raw, msgtype=msgtype)

    def count(self, topic: str) -> int:
        """Messages written so far on ``topic``."""
        return self._counts.get(topic, 0)

    @property
    def topics(self) -> Dict[str, str]:
        """Registered topics and their types."""
        return dict(self._types)

    def close(self) -> None:
        """Write the metadata and close the storage (safe to call twice)."""
        if self._open:
            self._open = False
            self._writer.close()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
