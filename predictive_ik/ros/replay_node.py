"""``replay``: republish a rosbag2 bag with its original timing, scaled by ``--rate``.

Message i (bag time t_i) is published once ``rate * (now - start) >= t_i - t_0`` on the wall
clock (monotonic), checked every ``REPLAY_PERIOD``; the raw CDR bytes are published unchanged.
Publishers use the QoS recorded in the bag: TRANSIENT_LOCAL topics (the path) stay latched.
"""
import argparse
import time
from typing import Dict, Optional, Sequence

import numpy as np
from rclpy.node import Node

from predictive_ik.bags import bag_topics, is_best_effort, is_transient_local, read_raw
from predictive_ik.errors import InputError
from predictive_ik.ros.runner import message_class, parse_cli, qos_profile, run

NODE_NAME = 'predictive_ik_replay'
#: Replay timer period [s]: messages are released with at most this much delay.
REPLAY_PERIOD = 0.001
#: Publisher history depth [messages] of volatile topics.
REPLAY_DEPTH = 100
#: Publisher history depth of latched topics: keep the last message only.
LATCHED_DEPTH = 1
#: Default wait before the first message [s]: discovery between two processes with the
#: loopback-only DDS profile took 0-2.9 s here (periodic participant announcements, ~3 s).
DISCOVERY_DELAY = 3.0


class ReplayNode(Node):
    """Publishes the messages of a bag; sets ``done`` after the last one."""

    def __init__(self, bag_path, rate: float = 1.0, topics: Optional[Sequence[str]] = None,
                 start_delay: float = 0.0, autostart: bool = True, **node_kwargs):
        """Create the replay node.

        Args:
            bag_path: bag directory.
            rate: playback speed factor [-] (2 = twice as fast), > 0.
            topics: topics to replay (all when None).
            start_delay: wait this long [s] after start before the first message (discovery).
            autostart: start the clock now (True) or wait for :meth:`start`.
            node_kwargs: passed to ``rclpy.node.Node``.

        Raises:
            InputError: rate <= 0, unknown bag or topics.
        """
        if not (np.isfinite(rate) and rate > 0.0):
            raise InputError(f'rate must be > 0, got {rate!r}')
        super().__init__(NODE_NAME, **node_kwargs)
        self.rate = float(rate)
        self.start_delay = float(start_delay)
        info = bag_topics(bag_path)
        self._messages = list(read_raw(bag_path, topics))
        self._offsets = (np.array([m.t_ns for m in self._messages], dtype=np.int64)
                         - (self._messages[0].t_ns if self._messages else 0)) * 1e-9
        self.publishers_by_topic: Dict[str, object] = {}
        for topic in sorted({m.topic for m in self._messages}):
            latched = is_transient_local(info[topic].qos)
            qos = qos_profile(LATCHED_DEPTH if latched else REPLAY_DEPTH,
                              reliable=not is_best_effort(info[topic].qos),
                              transient_local=latched)
            self.publishers_by_topic[topic] = self.create_publisher(
                message_class(info[topic].msgtype), topic, qos)
        self.published = 0
        self.done = not self._messages
        self._t_start = None
        self._timer = self.create_timer(REPLAY_PERIOD, self._tick)
        if autostart:
            self.start()

    @property
    def total(self) -> int:
        """Number of messages to replay."""
        return len(self._messages)

    def start(self) -> None:
        """Start (or restart from the first message) the playback clock."""
        self._t_start = time.monotonic() + self.start_delay
        self.published = 0
        self.done = not self._messages

    def _tick(self) -> None:
        if self._t_start is None or self.done:
            return
        elapsed = (time.monotonic() - self._t_start) * self.rate
        if elapsed < 0.0:
            return
        end = int(np.searchsorted(self._offsets, elapsed, side='right'))
        for m in self._messages[self.published:end]:
            self.publishers_by_topic[m.topic].publish(m.msg)
        self.published = max(self.published, end)
        if self.published >= len(self._messages):
            self.done = True
            self.get_logger().info(f'replayed {self.published} messages')


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of ``replay``."""
    p = argparse.ArgumentParser(prog='replay', description=__doc__.split('\n')[0])
    p.add_argument('bag', help='bag directory')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    p.add_argument('--topics', nargs='+', default=None, help='topics to replay (default all)')
    p.add_argument('--delay', type=float, default=DISCOVERY_DELAY,
                   help='seconds to wait for subscribers before the first message')
    return p


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``replay`` executable."""
    opts = parse_cli(build_parser(), args)
    return run(lambda: ReplayNode(opts.bag, rate=opts.rate, topics=opts.topics,
                                  start_delay=opts.delay), args)


if __name__ == '__main__':
    raise SystemExit(main())
