"""The common ``main()`` of every executable: init, spin, clean shutdown.

Pattern of ros2/examples (Jazzy): ``rclpy.init``; build the node; spin an executor until
a signal, an external shutdown or until the node sets ``done``; ``finally`` shuts the executor
down, destroys the node and calls ``rclpy.try_shutdown``.

SIGINT and SIGTERM are handled here, not by rclpy's handler (``SignalHandlerOptions.NO``): the
handler only sets a flag that the spin loop reads between two ``spin_once`` calls (at most
:data:`SPIN_SLICE` later), so the context is never shut down under a running callback (rclpy's
handler did that: the callback's next publish failed with "publisher's context is invalid",
which the events executor logs as FATAL). A second signal raises ``KeyboardInterrupt``.
``ExternalShutdownException`` (another party shut the context down) also ends the spin quietly,
and so does an error raised by a callback once the context is no longer ok.

Executors (``--executor``, :func:`add_runtime_arguments`):

* ``single``: rclpy's ``SingleThreadedExecutor`` (pure Python wait-set loop);
* ``events``: ``rclpy.experimental.EventsExecutor`` (C++ event queue and timer manager). It is
  spun in the main thread only (spun in a background thread it hung at 100 % CPU, notes
  section 2).

``MultiThreadedExecutor`` is not offered: it runs at 2-14 Hz in this rclpy (notes section 2).
``--cpus`` pins the process to a set of CPUs (``os.sched_setaffinity``) and ``--rt-priority``
puts it under SCHED_FIFO at that priority (needs CAP_SYS_NICE; refused -> a warning), both
before ``rclpy.init`` so that the DDS threads inherit them. Threads doing long background work
(the IK node's path preparation) call :func:`normal_priority` first. The kernel's real-time
throttling (``sched_rt_runtime_us``, 95 % by default) keeps a busy FIFO process from starving
the rest of the machine.
"""
import argparse
import contextlib
import importlib
import os
import signal
import sys
import time
from typing import Callable, List, Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from predictive_ik.errors import InputError

#: Longest wait of one spin_once in main [s]: how quickly ``done`` is noticed.
SPIN_SLICE = 0.1
#: Executors offered on the command line (``--executor``).
SINGLE, EVENTS = 'single', 'events'
EXECUTORS = (EVENTS, SINGLE)


def make_executor(name: str, context=None):
    """Return a new executor: ``'single'`` (SingleThreadedExecutor) or ``'events'``.

    Args:
        name: one of :data:`EXECUTORS`.
        context: rclpy Context (the default context when None).

    Raises:
        InputError: an unknown name.
    """
    if name == SINGLE:
        return SingleThreadedExecutor(context=context)
    if name == EVENTS:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    raise InputError(f'executor must be one of {list(EXECUTORS)}, got {name!r}')


def parse_cpus(text: str) -> List[int]:
    """CPU numbers of a list like ``'0'``, ``'0,1'`` or ``'0-1'`` (``''`` = no pinning).

    Raises:
        InputError: malformed text, or CPUs this process may not use.
    """
    cpus = set()
    try:
        for part in filter(None, (p.strip() for p in text.split(','))):
            lo, _, hi = part.partition('-')
            cpus.update(range(int(lo), int(hi or lo) + 1))
    except ValueError as exc:
        raise InputError(f'--cpus must look like 0 or 0,1 or 0-1, got {text!r}') from exc
    allowed = os.sched_getaffinity(0)
    if not cpus <= allowed:
        raise InputError(f'--cpus {text!r}: CPUs {sorted(cpus - allowed)} not available '
                         f'(allowed {sorted(allowed)})')
    return sorted(cpus)


#: Highest SCHED_FIFO priority accepted on the command line (Linux range 1..99).
RT_PRIORITY_MAX = 99


def set_rt_priority(priority: int) -> bool:
    """Put the calling thread (and the threads it creates later) under SCHED_FIFO.

    Args:
        priority: 1..RT_PRIORITY_MAX; 0 leaves the scheduling alone.

    Returns:
        True when the policy was set; False when 0 or refused (a warning on stderr).

    Raises:
        InputError: a priority outside 0..RT_PRIORITY_MAX.
    """
    if not 0 <= priority <= RT_PRIORITY_MAX:
        raise InputError(f'--rt-priority must be in 0..{RT_PRIORITY_MAX}, got {priority}')
    if priority == 0:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        print(f'--rt-priority {priority} refused ({exc}); normal scheduling', file=sys.stderr)
        return False
    return True


def normal_priority() -> None:
    """Put the calling thread back under SCHED_OTHER (a worker thread of a FIFO process)."""
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def normal_priority_scope():
    """Run the block under SCHED_OTHER, then restore the calling thread's policy.

    Processes and threads started in the block inherit normal scheduling (a child process
    started by a SCHED_FIFO thread would otherwise import its modules at that priority, on the
    loop's CPU, before it can lower its own priority).
    """
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    except (OSError, AttributeError):
        policy = param = None
    normal_priority()
    try:
        yield
    finally:
        if policy is not None and policy != os.SCHED_OTHER:
            try:
                os.sched_setscheduler(0, policy, param)
            except OSError:
                pass


def add_runtime_arguments(parser: argparse.ArgumentParser,
                          default_executor: str = EVENTS) -> argparse.ArgumentParser:
    """Add ``--executor {events,single}``, ``--cpus LIST``, ``--rt-priority N``; return it."""
    parser.add_argument('--executor', choices=EXECUTORS, default=default_executor,
                        help=f'rclpy executor (default {default_executor}): events = '
                             'rclpy.experimental.EventsExecutor (C++ loop, main thread), '
                             'single = SingleThreadedExecutor')
    parser.add_argument('--cpus', default='', metavar='LIST',
                        help='pin the process to these CPUs, e.g. 1 or 0,1 (default: no '
                             'pinning, the kernel schedules)')
    parser.add_argument('--rt-priority', type=int, default=0, metavar='N',
                        help=f'SCHED_FIFO priority 1..{RT_PRIORITY_MAX} (needs CAP_SYS_NICE; '
                             'default 0: normal scheduling)')
    return parser


def runtime_options(opts) -> dict:
    """Keyword arguments of :func:`run` from the options of :func:`add_runtime_arguments`."""
    return dict(executor=opts.executor, cpus=parse_cpus(opts.cpus),
                rt_priority=opts.rt_priority)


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
#: Signals that end the spin.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """SIGINT/SIGTERM handler for the spin loop: the first signal sets :attr:`requested`.

    A second signal raises ``KeyboardInterrupt`` (a callback that never returns). Installed by
    :meth:`install` (main thread only), the previous handlers put back by :meth:`restore`.
    """

    def __init__(self):
        """Create the flag (not yet installed)."""
        self.requested = False
        self._previous = {}

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def install(self) -> 'StopFlag':
        """Install the handler for :data:`STOP_SIGNALS`; return self."""
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def restore(self) -> None:
        """Put the previous handlers back."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


def run(make_node: Callable[[], object], args: Optional[List[str]] = None,
        executor: str = SINGLE, cpus: Sequence[int] = (), rt_priority: int = 0) -> int:
    """Init rclpy with ``args``, build the node with ``make_node()``, spin until shutdown.

    Args:
        make_node: called after ``rclpy.init``; returns the node (a ``done`` attribute set to
            True ends the spin normally).
        args: command-line arguments (``sys.argv[1:]`` when None), ROS arguments included.
        executor: executor name, see :func:`make_executor`.
        cpus: CPUs to pin the process to (empty: no pinning), see :func:`parse_cpus`.
        rt_priority: SCHED_FIFO priority (0: normal scheduling), see :func:`set_rt_priority`.

    Returns:
        Process exit code (0).
    """
    if cpus:
        os.sched_setaffinity(0, set(cpus))
    set_rt_priority(rt_priority)
    stop = StopFlag().install()
    rclpy.init(args=sys.argv if args is None else ['prog'] + list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    node = spinner = None
    try:
        node = make_node()
        spinner = make_executor(executor)
        spinner.add_node(node)
        while not stop.requested and rclpy.ok() and not getattr(node, 'done', False):
            spinner.spin_once(timeout_sec=SPIN_SLICE)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 - a callback racing an external shutdown
        # a context shut down by another party while a take was in flight: the failed take
        # can surface just before rclpy.ok() turns False.
        time.sleep(SHUTDOWN_GRACE)
        if rclpy.ok():
            raise
    finally:
        stop.restore()
        if spinner is not None:     # the events executor must let go of the node first
            spinner.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
