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

Real time by default (``ik_node``, ``sim_node``): ``--rt-priority`` (default
:data:`RT_PRIORITY`) puts the process under SCHED_RR (:data:`RT_POLICY`); refused (no
CAP_SYS_NICE, no rtprio limit), it warns once, naming what to grant, and runs at normal
priority; 0 turns it off.
``--cpus auto`` (default) pins a real-time node to one CPU of its own when the process may
use two or more (``ik_node`` the last, ``sim_node`` the first); under normal scheduling it
does not pin (the kernel's load balancing then serves better than a CPU shared with other
work); ``--cpus LIST`` pins as told, ``--cpus ''`` never. ``--lock-memory`` locks the
process's pages (``mlockall``; off by default, see docs/realtime.md); ``--idle-poll`` holds the
PM QoS CPU latency at 0 while the node runs (idle CPUs poll instead of halting; off by
default, docs/realtime.md *Idle states*). All of it is decided
before ``rclpy.init``; the start itself runs at normal priority, and every thread (DDS's
included) is put under SCHED_RR once the node and its executor exist. Threads doing long
background work (the IK node's path preparation) call :func:`normal_priority` first. The
kernel's real-time throttling (``sched_rt_runtime_us``, 95 % by default) keeps a busy
real-time process from starving the rest of the machine.
"""
import argparse
import contextlib
import faulthandler
import importlib
import os
import signal
import sys
import threading
import time
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from predictive_ik.errors import InputError

#: Native ids of the threads that asked to stay under SCHED_OTHER (:func:`normal_priority`).
_NORMAL_THREADS = set()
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


#: Real-time policy of the nodes: SCHED_RR, which is SCHED_FIFO with a time slice (100 ms)
#: among threads of equal priority. The nodes' threads all run at one priority on one CPU;
#: under FIFO a thread that spins waiting for another of them keeps the CPU for ever (a start
#: that hung, about 1 in 30: docs/realtime.md), under RR it gives way after its slice. A tick
#: (0.1-0.3 ms) never uses a slice up, so the ticks are scheduled as under FIFO.
RT_POLICY = os.SCHED_RR
#: Highest real-time priority accepted on the command line (Linux range 1..99).
RT_PRIORITY_MAX = 99
#: Default real-time priority of ik_node and sim_node: above every normal process, below the
#: kernel's own real-time threads (50) and ros2_control's controller_manager (50), as a
#: motion generator feeding a controller should be. The benchmark measured 99.92-99.96 % of
#: the IK ticks on time at 20 with pinning (docs/realtime.md).
RT_PRIORITY = 20
#: ``--cpus`` value that pins real-time nodes to a CPU of their own where there is one.
AUTO_CPUS = 'auto'
#: mlockall flags (sys/mman.h): MCL_CURRENT | MCL_FUTURE.
MCL_CURRENT, MCL_FUTURE = 1, 2
#: The PM QoS request of ``--idle-poll``: held while this file stays open with the value written.
CPU_LATENCY_QOS = '/dev/cpu_dma_latency'


def set_rt_priority(priority: int, prog: str = '') -> bool:
    """Put the calling thread (and the threads it creates later) under RT_POLICY.

    Args:
        priority: 1..RT_PRIORITY_MAX; 0 leaves the scheduling alone.
        prog: name of the executable in the warning.

    Returns:
        True when the policy was set; False when 0 or refused (one warning on stderr that
        names what to grant).

    Raises:
        InputError: a priority outside 0..RT_PRIORITY_MAX.
    """
    if not 0 <= priority <= RT_PRIORITY_MAX:
        raise InputError(f'--rt-priority must be in 0..{RT_PRIORITY_MAX}, got {priority}')
    if priority == 0:
        return False
    try:
        os.sched_setscheduler(0, RT_POLICY, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        print(f'[WARN] {prog or "node"}: SCHED_RR priority {priority} refused '
              f'({getattr(exc, "strerror", None) or exc}); running at normal priority. To '
              f'grant it: CAP_SYS_NICE (e.g. sudo setcap cap_sys_nice+ep '
              f'{os.path.realpath(sys.executable)}) or an rtprio limit (ulimit -r {priority}, '
              f'or "<user> - rtprio {priority}" in /etc/security/limits.conf); --rt-priority 0 '
              f'runs at normal priority without this warning.', file=sys.stderr, flush=True)
        return False
    return True


def promote_threads(priority: int) -> int:
    """Put every thread of this process under RT_POLICY ``priority``; the number promoted.

    Linux schedules threads, not processes: ``/proc/self/task`` lists them (the DDS threads
    rclpy.init and the node started, the executor's, the main thread). Threads that asked for
    :func:`normal_priority` and threads that ended meanwhile are skipped.
    """
    param, done = os.sched_param(priority), 0
    for tid in os.listdir('/proc/self/task'):
        if int(tid) in _NORMAL_THREADS:
            continue
        try:
            os.sched_setscheduler(int(tid), RT_POLICY, param)
            done += 1
        except ProcessLookupError:
            pass
    return done


def resolve_cpus(cpus, realtime: bool, role: str) -> List[int]:
    """Return the CPUs to pin to: ``cpus`` as given, or the node's own CPU for "auto".

    Auto pins only a real-time process (``realtime``) that may use two or more CPUs: to the
    last allowed CPU for ``role = 'last'`` (ik_node), the first for ``'first'`` (sim_node).
    """
    if cpus != AUTO_CPUS:
        return parse_cpus(cpus) if isinstance(cpus, str) else list(cpus)
    allowed = sorted(os.sched_getaffinity(0))
    if not realtime or len(allowed) < 2:
        return []
    return [allowed[-1] if role == 'last' else allowed[0]]


def lock_memory(prog: str = '') -> bool:
    """Lock the process's current and future pages in RAM (mlockall); False if refused."""
    import ctypes
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            return True
        err = os.strerror(ctypes.get_errno())
    except (OSError, AttributeError) as exc:
        err = str(exc)
    print(f'[WARN] {prog or "node"}: --lock-memory refused ({err}); memory not locked (needs '
          'CAP_IPC_LOCK or ulimit -l unlimited)', file=sys.stderr, flush=True)
    return False


def hold_cpu_latency(prog: str = '', path: str = CPU_LATENCY_QOS) -> Optional[int]:
    """Ask for a CPU wake-up latency of 0 us (idle CPUs poll); the open file that holds it.

    The kernel drops the request when the descriptor is closed, by :func:`run` or at the
    process's exit, whatever the way. Refused (no root, no such file): one warning, None.
    """
    fd = None
    try:
        fd = os.open(path, os.O_WRONLY)
        os.write(fd, (0).to_bytes(4, sys.byteorder, signed=True))
        return fd
    except OSError as exc:
        if fd is not None:
            os.close(fd)
        print(f'[WARN] {prog or "node"}: --idle-poll refused ({exc.strerror}); idle states left '
              f'as they are (needs write access to {path})', file=sys.stderr, flush=True)
        return None


def normal_priority() -> None:
    """Put the calling thread under SCHED_OTHER for good (a worker thread of a real-time process).

    :func:`promote_threads` leaves it there.
    """
    _NORMAL_THREADS.add(threading.get_native_id())
    _scheduling_other()


def _scheduling_other() -> None:
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def normal_priority_scope():
    """Run the block under SCHED_OTHER, then restore the calling thread's policy.

    Processes and threads started in the block inherit normal scheduling (a child process
    started by a real-time thread would otherwise import its modules at that priority, on the
    loop's CPU, before it can lower its own priority).
    """
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    except (OSError, AttributeError):
        policy = param = None
    _scheduling_other()
    try:
        yield
    finally:
        if policy is not None and policy != os.SCHED_OTHER:
            try:
                os.sched_setscheduler(0, policy, param)
            except OSError:
                pass


def add_runtime_arguments(parser: argparse.ArgumentParser, default_executor: str = EVENTS,
                          cpu_role: str = 'last') -> argparse.ArgumentParser:
    """Add ``--executor``, ``--cpus``, ``--rt-priority``, ``--lock-memory``; return it.

    ``cpu_role``: the CPU ``--cpus auto`` takes, 'last' (ik_node) or 'first' (sim_node).
    """
    parser.set_defaults(cpu_role=cpu_role)
    parser.add_argument('--executor', choices=EXECUTORS, default=default_executor,
                        help=f'rclpy executor (default {default_executor}): events = '
                             'rclpy.experimental.EventsExecutor (C++ loop, main thread), '
                             'single = SingleThreadedExecutor')
    parser.add_argument('--cpus', default=AUTO_CPUS, metavar='LIST',
                        help=f'pin the process to these CPUs, e.g. 1 or 0,1; "" = no pinning; '
                             f'default {AUTO_CPUS}: under real-time scheduling and with two '
                             f'or more CPUs, the {cpu_role} CPU')
    parser.add_argument('--rt-priority', type=int, default=RT_PRIORITY, metavar='N',
                        help=f'SCHED_RR priority 1..{RT_PRIORITY_MAX} (default %(default)s; '
                             'needs CAP_SYS_NICE or an rtprio limit, refused: one warning and '
                             'normal priority); 0 = normal scheduling')
    parser.add_argument('--lock-memory', action='store_true',
                        help='lock the process in RAM (mlockall; needs CAP_IPC_LOCK)')
    parser.add_argument('--idle-poll', action='store_true',
                        help='hold the CPU wake-up latency at 0 while running (idle CPUs poll '
                             f'instead of halting; {CPU_LATENCY_QOS}, needs root)')
    return parser


def runtime_options(opts) -> dict:
    """Keyword arguments of :func:`run` from the options of :func:`add_runtime_arguments`."""
    if opts.cpus != AUTO_CPUS:
        parse_cpus(opts.cpus)                 # a malformed list fails before anything starts
    return dict(executor=opts.executor, cpus=opts.cpus, rt_priority=opts.rt_priority,
                lock=opts.lock_memory, cpu_role=opts.cpu_role, idle_poll=opts.idle_poll)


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
        executor: str = SINGLE, cpus=(), rt_priority: int = 0, lock: bool = False,
        cpu_role: str = 'last', idle_poll: bool = False) -> int:
    """Init rclpy with ``args``, build the node with ``make_node()``, spin until shutdown.

    Args:
        make_node: called after ``rclpy.init``; returns the node (a ``done`` attribute set to
            True ends the spin normally).
        args: command-line arguments (``sys.argv[1:]`` when None), ROS arguments included.
        executor: executor name, see :func:`make_executor`.
        cpus: CPUs to pin the process to (empty: no pinning), a list as :func:`parse_cpus`
            reads, or :data:`AUTO_CPUS` (see :func:`resolve_cpus`).
        rt_priority: SCHED_RR priority (0: normal scheduling), see :func:`set_rt_priority`.
        lock: lock the process's memory (:func:`lock_memory`).
        cpu_role: the CPU of ``cpus = 'auto'``: 'last' or 'first'.
        idle_poll: hold the CPU wake-up latency at 0 while spinning (:func:`hold_cpu_latency`).

    Returns:
        Process exit code (0).
    """
    prog = os.path.basename(sys.argv[0])
    # SIGUSR1 writes every thread's Python stack to stderr, also while a C call holds the GIL
    # (demo.NodeProcess.stop asks for it when a node ignores SIGINT)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    realtime = set_rt_priority(rt_priority, prog)
    cpus = resolve_cpus(cpus, realtime, cpu_role)
    if cpus:
        os.sched_setaffinity(0, set(cpus))
    if lock:
        lock_memory(prog)
    latency_fd = hold_cpu_latency(prog) if idle_poll else None
    stop = StopFlag().install()
    # The start (DDS participant, node, controller, executor) runs under SCHED_OTHER, then
    # every thread is promoted: at FIFO on one pinned CPU a thread spinning during the start
    # kept the main thread from ever running (ik_node silent for 60 s and deaf to SIGINT,
    # SIGTERM and the SIGUSR1 dump, 1 start in about 30; docs/realtime.md). The hang was seen
    # once more after the promotion (sim_node), hence RR (RT_POLICY).
    if realtime:
        _scheduling_other()
    rclpy.init(args=sys.argv if args is None else ['prog'] + list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    node = spinner = None
    try:
        node = make_node()
        spinner = make_executor(executor)
        spinner.add_node(node)
        if realtime:
            promote_threads(rt_priority)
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
        if latency_fd is not None:
            os.close(latency_fd)
    return 0
