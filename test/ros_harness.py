"""In-process ROS 2 test harness: a fresh Context per test, one SingleThreadedExecutor.

Usage::

    with RosEnv() as env:
        node = env.add(MyNode(context=env.context, namespace=env.namespace))
        probe = env.probe()
        msgs = probe.listen('topic', Float64)
        assert env.spin_until(lambda: len(msgs) >= 3, timeout=5.0)

Each environment gets its own DDS domain id and a namespace unique to this process, so tests
running in parallel (or other engineers' tests on the same machine) never see each other's
traffic. Deadlines only bound how long a failing test waits; no assertion is timed.
"""
import itertools
import os
import time
from typing import Callable, Dict, List, Optional

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

#: Domain ids handed out: 1..DOMAIN_SPAN (Fast DDS accepts 0..232; the conftest default is
#: 100..199, so tests of other modules in the same run stay apart).
DOMAIN_SPAN = 99
#: Longest single wait inside spin_until [s]: short, so predicates are re-checked often.
SPIN_SLICE = 0.01
_COUNTER = itertools.count()


def unique_domain_id() -> int:
    """Pick a domain id in 1..DOMAIN_SPAN, different between consecutive calls and processes."""
    return 1 + (os.getpid() * 7 + next(_COUNTER)) % DOMAIN_SPAN


def spin_until(executor, predicate: Callable[[], bool], timeout: float) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` [s] passes.

    Returns:
        The final value of the predicate.
    """
    deadline = time.monotonic() + timeout
    while not predicate():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return bool(predicate())
        executor.spin_once(timeout_sec=min(SPIN_SLICE, remaining))
    return True


class Probe(Node):
    """A node that records what it receives: ``messages[topic]`` = list of messages."""

    def __init__(self, context: Context, namespace: str, name: str = 'probe'):
        super().__init__(name, namespace=namespace, context=context)
        self.messages: Dict[str, List] = {}
        self.stamps_ns: Dict[str, List[int]] = {}
        self._subs = []

    def listen(self, topic: str, msg_type, qos=10, raw: bool = False) -> List:
        """Subscribe ``topic`` and return the (live) list its messages are appended to."""
        name = self.resolve_topic_name(topic)
        received = self.messages.setdefault(name, [])
        stamps = self.stamps_ns.setdefault(name, [])

        def callback(msg, received=received, stamps=stamps):
            received.append(msg)
            stamps.append(self.get_clock().now().nanoseconds)

        self._subs.append(self.create_subscription(msg_type, topic, callback, qos, raw=raw))
        return received


class RosEnv:
    """A self-contained rclpy world: context, executor, namespace and the nodes added to it."""

    def __init__(self, domain_id: Optional[int] = None):
        self.domain_id = unique_domain_id() if domain_id is None else domain_id
        self.namespace = f'/t{os.getpid()}_{next(_COUNTER)}'
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: List[Node] = []

    def add(self, node: Node) -> Node:
        """Add a node (created with ``context=env.context``) to the executor; returns it."""
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def node(self, name: str) -> Node:
        """Create a plain helper node in the test namespace and add it."""
        return self.add(Node(name, namespace=self.namespace, context=self.context))

    def probe(self, name: str = 'probe') -> Probe:
        """Create a message-collecting probe node in the test namespace and add it."""
        return self.add(Probe(self.context, self.namespace, name))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """See :func:`spin_until`."""
        return spin_until(self.executor, predicate, timeout)

    def spin_for(self, duration: float) -> None:
        """Spin for ``duration`` [s] regardless of events."""
        spin_until(self.executor, lambda: False, duration)

    def close(self) -> None:
        """Destroy every node, shut the executor and the context down."""
        self.executor.shutdown(timeout_sec=1.0)
        for node in reversed(self.nodes):
            node.destroy_node()
        self.nodes.clear()
        self.context.try_shutdown()

    def __enter__(self) -> 'RosEnv':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
