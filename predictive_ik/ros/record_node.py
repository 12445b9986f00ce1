"""``record``: write topics to a rosbag2 bag (mcap or sqlite3) from raw CDR subscriptions.

Topic types are discovered from the ROS graph (topics that appear later are picked up by a
discovery timer). Each subscription adapts its QoS to the publishers, like ``ros2 bag record``:
TRANSIENT_LOCAL when every publisher is latched (so ``predictive_ik/path`` is caught even when
it was sent before the recorder started), BEST_EFFORT when any publisher is best effort.
Messages are stamped with the node clock on receipt (sim time when ``use_sim_time`` is set).
``--duration`` counts from the recorder's start; note that discovering a publisher in another
process took up to ~3 s with the loopback-only DDS profile (measured), so start the recorder
before the run it should capture.
"""
import argparse
from datetime import datetime
from typing import Dict, Optional, Sequence

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from predictive_ik.bags import BagWriter, make_qos, STORAGES, TYPESTORE
from predictive_ik.ros.runner import message_class, parse_cli, qos_profile, run
from predictive_ik.ros.topics import RECORD_DEFAULT

NODE_NAME = 'predictive_ik_record'
#: How often the graph is searched for topics not yet subscribed [s].
DISCOVERY_PERIOD = 0.1
#: History depth of the recording subscriptions [messages] (1 kHz topics, slow disk bursts).
RECORD_DEPTH = 1000


class RecordNode(Node):
    """Subscribes ``topics`` with ``raw=True`` and writes every message to a bag."""

    def __init__(self, bag_path, topics: Sequence[str] = RECORD_DEFAULT, storage: str = 'mcap',
                 duration: float = 0.0, **node_kwargs):
        """Create the recorder node.

        Args:
            bag_path: bag directory to create (must not exist).
            topics: topic names (relative names resolve in the node's namespace).
            storage: ``'mcap'`` or ``'sqlite3'``.
            duration: stop after this long [s] of node-clock time (0 = until shut down).
            node_kwargs: passed to ``rclpy.node.Node`` (context, namespace, ...).
        """
        super().__init__(NODE_NAME, **node_kwargs)
        self.bag = BagWriter(bag_path, storage=storage)
        self._pending = {self.resolve_topic_name(t) for t in topics}
        self._recorders: Dict[str, object] = {}
        self.done = False
        self._stop_timer = None
        self._discovery = self.create_timer(DISCOVERY_PERIOD, self._discover)
        if duration > 0.0:
            self._stop_timer = self.create_timer(duration, self._stop)
        self._discover()
        self.get_logger().info(f'recording {sorted(self._pending)} to {bag_path} ({storage})')

    @property
    def recorded_topics(self):
        """Topics subscribed so far."""
        return sorted(self._recorders)

    def _discover(self) -> None:
        if not self._pending or self.done:
            return
        for name, types in self.get_topic_names_and_types():
            if name not in self._pending or not types:
                continue
            msgtype = types[0]
            if msgtype not in TYPESTORE.fielddefs:
                self.get_logger().warn(f'{name}: type {msgtype} unknown to rosbags, skipped')
                self._pending.discard(name)
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            self._subscribe(name, msgtype, infos)

    def _subscribe(self, name: str, msgtype: str, infos) -> None:
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                      for i in infos)
        best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                          for i in infos)
        offered = [make_qos(reliable=i.qos_profile.reliability != ReliabilityPolicy.BEST_EFFORT,
                            transient_local=(i.qos_profile.durability
                                             == DurabilityPolicy.TRANSIENT_LOCAL),
                            depth=max(1, i.qos_profile.depth)) for i in infos]
        self.bag.add_topic(name, msgtype, qos=offered)
        clock = self.get_clock()

        def callback(raw: bytes, topic=name) -> None:
            if not self.done:
                self.bag.write(topic, clock.now().nanoseconds, raw)

        self._recorders[name] = self.create_subscription(
            message_class(msgtype), name, callback,
            qos_profile(RECORD_DEPTH, reliable=not best_effort, transient_local=latched),
            raw=True)
        self._pending.discard(name)
        self.get_logger().info(f'subscribed {name} [{msgtype}]'
                               + (' (transient local)' if latched else ''))

    def _stop(self) -> None:
        self.done = True
        self.bag.close()

    def destroy_node(self) -> None:
        """Close the bag (writing its metadata), then destroy the node."""
        self.done = True
        self.bag.close()
        super().destroy_node()


def _default_bag_name() -> str:
    return datetime.now().strftime('predictive_ik_%Y%m%d_%H%M%S')


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of ``record``."""
    p = argparse.ArgumentParser(prog='record', description=__doc__.split('\n')[0])
    p.add_argument('-o', '--output', default=None, help='bag directory (default: timestamped)')
    p.add_argument('--topics', nargs='+', default=list(RECORD_DEFAULT), help='topics to record')
    p.add_argument('--storage', choices=sorted(STORAGES), default='mcap')
    p.add_argument('--duration', type=float, default=0.0,
                   help='stop after this many seconds (0: until Ctrl-C)')
    return p


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``record`` executable."""
    opts = parse_cli(build_parser(), args)
    return run(lambda: RecordNode(opts.output or _default_bag_name(), opts.topics,
                                  storage=opts.storage, duration=opts.duration), args)


if __name__ == '__main__':
    raise SystemExit(main())
