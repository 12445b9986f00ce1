"""The common ``main()`` of every executable: init, spin, clean shutdown.

Pattern of ros2/examples (Jazzy): ``rclpy.init``; build the node; spin a
``SingleThreadedExecutor`` (MultiThreadedExecutor is too slow in this rclpy) until shutdown or
until the node sets ``done``; ``KeyboardInterrupt`` and ``ExternalShutdownException`` end the
spin quietly, and so does an error raised by a callback that ran after the signal handler had
already shut the context down (e.g. "publisher's context is invalid"); ``finally`` destroys
the node and calls ``rclpy.try_shutdown``.
"""
import argparse
import importlib
import sys
import time
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from predictive_ik.errors import InputError

#: Longest wait of one spin_once in main [s]: how quickly ``done`` is noticed.
SPIN_SLICE = 0.1


def message_class(msgtype: str):
    """Return the rclpy message class of a type name like ``'sensor_msgs/msg/JointState'``.

    Raises:
        InputError: the name is malformed or its package is not installed.
    """
    parts = msgtype.split('/')
    if len(parts) != 3:
        raise InputError(f'msgtype must look like pkg/msg/Type, got {msgtype!r}')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError) as exc:
        raise InputError(f'msgtype {msgtype!r} cannot be imported: {exc}') from exc


def qos_profile(depth: int, reliable: bool = True, transient_local: bool = False) -> QoSProfile:
    """Return a KEEP_LAST QoS profile of ``depth`` messages."""
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                    else DurabilityPolicy.VOLATILE))


def parse_cli(parser: argparse.ArgumentParser, args: Optional[List[str]]):
    """Parse the non-ROS part of ``args`` (``--ros-args ...`` is left to rclpy)."""
    argv = sys.argv if args is None else ['prog'] + list(args)
    return parser.parse_args(remove_ros_args(argv)[1:])


#: Time given to a shutdown in progress before an exception from spin counts as a crash [s].
SHUTDOWN_GRACE = 0.2


def run(make_node: Callable[[], object], args: Optional[List[str]] = None) -> int:
    """Init rclpy with ``args``, build the node with ``make_node()``, spin until shutdown.

    Args:
        make_node: called after ``rclpy.init``; returns the node (a ``done`` attribute set to
            True ends the spin normally).
        args: command-line arguments (``sys.argv[1:]`` when None), ROS arguments included.

    Returns:
        Process exit code (0).
    """
    rclpy.init(args=sys.argv if args is None else ['prog'] + list(args))
    node = None
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not getattr(node, 'done', False):
            executor.spin_once(timeout_sec=SPIN_SLICE)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 - a callback racing the SIGINT/SIGTERM shutdown
        # rclpy's signal handler shuts the context down while a take may be in flight; the
        # failed take can surface just before rclpy.ok() turns False (seen at SIGINT).
        time.sleep(SHUTDOWN_GRACE)
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
