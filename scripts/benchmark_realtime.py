#!/usr/bin/env python3
"""Real-time benchmark of the ROS pipeline: sim_node + ik_node as two processes, X1 at 2 s.

Usage (from the repository root)::

    source scripts/env.sh
    .venv/bin/python scripts/benchmark_realtime.py [--duration 30] [--t-tot 2] [--no-stamped]
        [--executor events|single] [--probe-executor events|single] [--probe-nice N]
        [--cpus-sim LIST] [--cpus-ik LIST] [--cpus-probe LIST] [--rt-priority N]
        [--probe-rt-priority N] [--node-defaults] [--lock-memory] [--idle-poll]

Run it under ``flock /tmp/bench.lock`` on a shared machine so that benchmarks never overlap.

Default scheduling (the best measured): both nodes under SCHED_RR priority 20 (refused
without CAP_SYS_NICE: normal scheduling, a warning), ik_node pinned alone to the last CPU,
sim_node and the probe to the first, the probe under SCHED_RR 30 (above the nodes: its
short callbacks preempt sim_node, so that its arrival times are not its own queueing; see
PROBE_RT_PRIORITY). The nodes' own defaults are the same (SCHED_RR 20, ik_node on the last
CPU, sim_node on the first); ``--node-defaults`` passes them no scheduling flag at all, and
``--rt-priority 0 --cpus-sim '' --cpus-ik ''`` measures normal scheduling. The IK tick
stamps are the node's own timing, and the goal is judged on them.
A resent Path is serialised once and restamped in its bytes (``path_cdr.restamp``).

``sim_node`` (real-time paced) and ``ik_node`` run as child processes; this process is the
probe (a third process). It sends X1 (``send_path``'s sampling) and sends it
again, with fresh stamps, whenever the IK node's status says ``done`` or ``idle``, so that the
robot moves during the whole window. Over ``--duration`` seconds it records the arrival times
(system clock, ``time.time_ns()`` in the subscription callbacks, raw CDR: no deserialisation)
of ``predictive_ik/joint_command`` and ``joint_states``, and, with the stamped option (default),
of ``predictive_ik/joint_trajectory``, which the IK node publishes in the same tick as the
command with the tick's start time in its header (parameter ``publish_joint_trajectory``).

Figures printed:

* command rate [Hz] = (N - 1) / (last - first arrival); intervals p50 / p99 / max [ms];
  **on time** = share of intervals <= 1.5 T = 1.5 ms (the IK node's own ``late`` test,
  ``LATE_PERIOD_FACTOR``; goal >= 99.9 %, judged on the IK tick stamps when stamped);
  missing ticks = window / T - intervals;
* the same for the IK node's tick stamps (its timer as seen at the source, without the
  probe's own scheduling jitter) and for the joint states (the sim's pacing);
* end-to-end latency JointState -> command, two methods:
  (a) arrival order: for every JointState arriving at the probe, the next command arriving
      after it: ``a_cmd - a_js`` (both at the probe, same clock; transport legs partly cancel);
  (b) stamps: for every JointState (header stamp = the sim's publication time ``s_js``), the
      first IK tick that started after the state reached the probe (a proxy of its arrival at
      the IK node), ``a_cmd(tick) - s_js``: sim -> IK transport + wait for the tick + step +
      IK -> probe transport.
  The IK node does not echo the state it used, so both are estimates of the loop delay;
* the IK node's own counters from its last status (late periods, slow steps, step times) and
  its mean step time over the window (status windows weighted by their ticks);
* CPU use of each process over the window [% of one core] (``/proc/<pid>/stat`` utime + stime)
  and of every other process alive at the end (work of other engineers on the shared cores
  shows up there; processes that ended within the window are missed).
"""
import argparse
import os
from pathlib import Path
import struct
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: Control period T [s] and the on-time threshold (ik_node.LATE_PERIOD_FACTOR * T).
PERIOD = 1e-3
LATE_FACTOR = 1.5
#: Goal of the on-time share [%].
ON_TIME_GOAL = 99.9
#: Waits [s]: discovery + first joint states, the first path accepted, process exits.
DISCOVERY_TIMEOUT = 30.0
START_TIMEOUT = 20.0
#: A path is sent again at most this often [s] (the IK node needs ~0.3 s to prepare one).
RESEND_MIN_INTERVAL = 1.0
#: ik_node max_start_distance in the benchmark [m]: the workspace is ~2 m across (its range
#: maximum), so that a stopped robot is always brought back by an approach.
MAX_START_DISTANCE = 2.0
#: Default scheduling, the best measured here (30 s runs, IK ticks on time by their stamps:
#: no pinning, normal priority 90.7-97.7 %; FIFO 20 98.3 %; FIFO 20 and this layout 99.0-99.3 %).
RT_PRIORITY = 20
#: Real-time priority of the probe: above the nodes, so that its arrival times are the
#: nodes' output and not its own queueing (its callbacks only read a clock and append). Measured
#: (30 s runs): commands on time at the probe 99.77-99.94 % at 30, 98.42-99.90 % at 10 (below
#: sim_node, which then preempts it), 99.31 % at normal priority; the sim's own stamps were
#: late 27-59 times a run at 30, 4-19 at 10.
PROBE_RT_PRIORITY = 30
AUTO = 'auto'
#: States of the IK node in which a new path is sent.
RESEND_STATES = ('done', 'idle')
#: Offset of the header stamp in a CDR message with a Header first: 4-byte encapsulation.
STAMP = struct.Struct('<iI')
STAMP_OFFSET = 4
NS_PER_S = 1_000_000_000
PERCENTILES = (50.0, 99.0)
#: Kernel clock ticks per second (units of utime / stime in /proc/<pid>/stat).
CLK_TCK = os.sysconf('SC_CLK_TCK')


def all_cpu_seconds() -> dict:
    """CPU time [s] (user + system) of every process now visible in /proc, by pid."""
    out = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                out[int(entry)] = cpu_seconds(int(entry))
            except (OSError, IndexError, ValueError):
                pass
    return out


def cpu_steal() -> dict:
    """Steal time [s] of each CPU so far (/proc/stat: time the hypervisor ran something else)."""
    out = {}
    with open('/proc/stat', encoding='ascii') as f:
        for line in f:
            name, *fields = line.split()
            if name.startswith('cpu') and name != 'cpu' and len(fields) >= 8:
                out[name] = int(fields[7]) / CLK_TCK
    return out


def shared_gaps(a_ns: np.ndarray, b_ns: np.ndarray, limit_ns: float) -> int:
    """Count the gaps (> limit_ns) of sorted stamps ``a_ns`` that overlap a gap of ``b_ns``.

    Two processes on different CPUs both silent at the same time: a stall of the machine (or
    of the host), not of either process.
    """
    da, db = np.diff(a_ns), np.diff(b_ns)
    ia, ib = np.nonzero(da > limit_ns)[0], np.nonzero(db > limit_ns)[0]
    if not ia.size or not ib.size:
        return 0
    a0, a1, b0, b1 = a_ns[ia], a_ns[ia + 1], b_ns[ib], b_ns[ib + 1]
    k = np.searchsorted(b1, a0, side='right')        # first b gap ending after a starts
    ok = k < ib.size
    return int(np.count_nonzero(ok & (b0[np.minimum(k, ib.size - 1)] < a1)))


def page_faults(pid: int) -> tuple:
    """(minor, major) page faults of process ``pid`` so far (/proc/<pid>/stat fields 10, 12)."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return int(fields[7]), int(fields[9])


def cpu_seconds(pid: int) -> float:
    """CPU time [s] (user + system) of process ``pid`` so far, all its threads."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK      # utime, stime (fields 14, 15)


def stamp_ns(raw: bytes) -> int:
    """Header stamp [ns] of a raw CDR message whose first field is a std_msgs/Header."""
    sec, nsec = STAMP.unpack_from(raw, STAMP_OFFSET)
    return sec * NS_PER_S + nsec


def interval_stats(arrivals_ns: np.ndarray, period: float = PERIOD) -> dict:
    """Rate [Hz], intervals p50/p99/max [s], on-time share [%] and missing ticks."""
    t = np.asarray(arrivals_ns, dtype=np.int64)
    if t.size < 2:
        return {'n': int(t.size)}
    dt = np.diff(t) / NS_PER_S
    span = (t[-1] - t[0]) / NS_PER_S
    return {'n': int(t.size), 'rate': (t.size - 1) / span, 'p50': float(np.percentile(dt, 50)),
            'p99': float(np.percentile(dt, 99)), 'max': float(dt.max()),
            'on_time': 100.0 * float(np.mean(dt <= LATE_FACTOR * period)),
            'late': int(np.count_nonzero(dt > LATE_FACTOR * period)),
            'missing': int(round(span / period)) - dt.size}


def latency_arrival_order(js_arr: np.ndarray, cmd_arr: np.ndarray) -> np.ndarray:
    """Return latency (a): for each state arrival, the next command arrival minus it [s]."""
    k = np.searchsorted(cmd_arr, js_arr, side='right')
    ok = k < cmd_arr.size
    return (cmd_arr[k[ok]] - js_arr[ok]) / NS_PER_S


def latency_stamped(js_stamp: np.ndarray, js_arr: np.ndarray, tick_stamp: np.ndarray,
                    tick_arr: np.ndarray) -> np.ndarray:
    """Return latency (b) [s] of each state.

    For each state, arrival of the first tick started after its arrival, minus its stamp
    (ticks sorted by stamp).
    """
    order = np.argsort(tick_stamp, kind='stable')
    ts, ta = tick_stamp[order], tick_arr[order]
    k = np.searchsorted(ts, js_arr, side='left')
    ok = k < ts.size
    return (ta[k[ok]] - js_stamp[ok]) / NS_PER_S


#: Rows of ik_node's tick trace with --trace (two minutes of ticks and callbacks).
TRACE_SIZE = 400_000
#: A callback in the gap before a late tick counts as its cause above this duration [s].
CAUSE_MIN = 0.3e-3


def print_trace_report(path, t0_ns: int, t1_ns: int) -> None:
    """Classify the late ticks of ik_node's trace within [t0_ns, t1_ns] (monotonic).

    A late tick (period > LATE_FACTOR T) is charged to, in this order: the previous tick when
    its own step exceeded T (with its flags: adopt, poll, event, config), a callback that ran in
    the gap since the previous tick and lasted more than CAUSE_MIN (status, gc, path, state,
    service, parameters), the path worker's job when it overlapped the gap (the GIL), else
    'idle gap' (the loop's thread neither ran a callback nor was handed the timer: preemption
    or the executor).
    """
    from predictive_ik.ros import tick_trace as tt
    rows = tt.load_trace(str(path))
    rows = rows[(rows[:, 1] >= t0_ns) & (rows[:, 1] <= t1_ns)]
    ticks = rows[rows[:, 0] == tt.TICK]
    others = rows[rows[:, 0] != tt.TICK]
    worker = others[others[:, 0] == tt.WORKER]
    limit = LATE_FACTOR * PERIOD * NS_PER_S
    causes = {}
    gaps = {}
    for i in np.nonzero(ticks[:, 4] > limit)[0]:
        if i == 0:
            continue
        prev, cur = ticks[i - 1], ticks[i]
        g0, g1 = prev[1], cur[1]
        if prev[2] > PERIOD * NS_PER_S:
            names = [n for b, n in enumerate(tt.FLAG_NAMES) if prev[3] >> b & 1
                     and n != 'worker_busy']
            cause = 'slow previous tick (' + (','.join(names) or 'step') + ')'
        else:
            inside = others[(others[:, 1] >= g0) & (others[:, 1] < g1)
                            & (others[:, 0] != tt.WORKER)]
            big = inside[inside[:, 2] > CAUSE_MIN * NS_PER_S]
            busy_worker = ((worker[:, 1] < g1) & (worker[:, 1] + worker[:, 2] > g0)).any() \
                or prev[3] & tt.F_WORKER_BUSY
            if big.size:
                cause = tt.KINDS[int(big[np.argmax(big[:, 2]), 0])] + ' callback'
            elif busy_worker:
                cause = 'path worker running (GIL)'
            else:
                cause = 'idle gap'
        causes[cause] = causes.get(cause, 0) + 1
        gaps.setdefault(cause, []).append(cur[4] / 1e6)
    print(f'tick trace: {len(ticks)} ticks in the window, {sum(causes.values())} late; by cause:')
    for cause, n in sorted(causes.items(), key=lambda kv: -kv[1]):
        g = np.array(gaps[cause])
        print(f'  {cause:<44} {n:5d}  period mean {g.mean():6.2f}  max {g.max():6.2f} ms')
    for kind in range(1, len(tt.KINDS)):
        d = others[others[:, 0] == kind, 2] / 1e6
        if d.size:
            print(f'  callbacks {tt.KINDS[kind]:<10} n {d.size:6d}  mean {d.mean():7.3f}  p99 '
                  f'{np.percentile(d, 99):7.3f}  max {d.max():7.3f} ms')
    steps = ticks[:, 2] / 1e6
    if steps.size:
        slow = ticks[ticks[:, 2] > PERIOD * NS_PER_S]
        print(f'  tick steps n {steps.size}  mean {steps.mean():.3f}  p99 '
              f'{np.percentile(steps, 99):.3f}  max {steps.max():.3f} ms; {len(slow)} slow, '
              'with flag: ' + ', '.join(f'{n} {int((slow[:, 3] >> b & 1).sum())}'
                                        for b, n in enumerate(tt.FLAG_NAMES)))


def _ms(x) -> str:
    return f'{x * 1e3:7.3f}'


def print_intervals(label: str, st: dict) -> None:
    """One line of interval figures."""
    if 'rate' not in st:
        print(f'{label:<34} {st["n"]} messages: too few')
        return
    print(f'{label:<34} n {st["n"]:6d}  rate {st["rate"]:7.1f} Hz  interval p50 {_ms(st["p50"])}'
          f'  p99 {_ms(st["p99"])}  max {_ms(st["max"])} ms  on time {st["on_time"]:7.3f} %'
          f'  (late {st["late"]}, missing ticks {st["missing"]})')


def print_latency(label: str, lat: np.ndarray) -> None:
    """One line of latency figures [ms]."""
    if lat.size == 0:
        print(f'{label:<34} no samples')
        return
    p50, p99 = np.percentile(lat, PERCENTILES)
    print(f'{label:<34} n {lat.size:6d}  p50 {_ms(p50)}  p99 {_ms(p99)}  max {_ms(lat.max())}'
          f'  mean {_ms(lat.mean())} ms')


def main(argv=None) -> int:
    """Run the benchmark (module doc); 0 when the window was measured."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--duration', type=float, default=30.0, help='measurement window [s]')
    p.add_argument('--path', default='X1', help='path sent (X1, X2 or a path file)')
    p.add_argument('--t-tot', type=float, default=2.0, help='its nominal duration [s]')
    p.add_argument('--no-stamped', action='store_true',
                   help='do not enable the stamped predictive_ik/joint_trajectory')
    p.add_argument('--relaxed', action='store_true',
                   help='ik_node state_timeout 0.2 s, drift_tolerance 0.3 rad (as the demo)')
    p.add_argument('--max-start-distance', type=float, default=MAX_START_DISTANCE,
                   help='ik_node max_start_distance [m] (default %(default)s: a path resent '
                        'after a stop is approached, not rejected)')
    p.add_argument('--nice', type=int, default=0,
                   help='niceness increment of sim_node, ik_node and the probe (< 0: root)')
    p.add_argument('--trace', action='store_true',
                   help='ik_node keeps a tick trace (parameters trace_size, trace_file); the '
                        'late ticks of the window are classified by what ran before them')
    p.add_argument('--log-dir', default=None, help='node logs (default: a temporary folder)')
    p.add_argument('--executor', choices=('events', 'single'), default='events',
                   help='executor of sim_node and ik_node (their --executor)')
    p.add_argument('--probe-executor', choices=('events', 'single'), default=None,
                   help='executor of the probe (default: --executor)')
    p.add_argument('--probe-nice', type=int, default=0,
                   help='extra niceness increment of the probe only')
    p.add_argument('--probe-rt-priority', type=int, default=PROBE_RT_PRIORITY, metavar='N',
                   help='SCHED_RR priority of the probe (0 = normal scheduling; default '
                        '%(default)s, above the nodes: a measuring instrument that is not '
                        'kept waiting)')
    p.add_argument('--rt-priority', type=int, default=RT_PRIORITY, metavar='N',
                   help='SCHED_RR priority of sim_node and ik_node (their --rt-priority; '
                        '0 = normal scheduling; default '
                        '%(default)s)')
    p.add_argument('--node-defaults', action='store_true',
                   help='pass no scheduling flags to the nodes (their own defaults: '
                        'SCHED_RR 20, pinned where there are spare CPUs); the probe keeps '
                        'its settings')
    p.add_argument('--lock-memory', action='store_true', help='the nodes lock their memory')
    p.add_argument('--idle-poll', action='store_true',
                   help='the nodes hold the CPU wake-up latency at 0 (their --idle-poll)')
    p.add_argument('--ik-param', action='append', default=[], metavar='NAME:=VALUE',
                   help='extra ik_node parameter, e.g. ik.torque_limits:=false (repeatable)')
    for name in ('sim', 'ik', 'probe'):
        p.add_argument(f'--cpus-{name}', default=AUTO, metavar='LIST',
                       help=f'pin the {name} process to these CPUs (e.g. 1), "" = no pinning; '
                            f'default {AUTO}: ik_node alone on the last CPU, sim_node and the '
                            'probe on the first (no pinning on one CPU)')
    args = p.parse_args(argv)
    allowed = sorted(os.sched_getaffinity(0))
    layout = {'ik': str(allowed[-1]), 'sim': str(allowed[0]), 'probe': str(allowed[0])} \
        if len(allowed) > 1 else {}
    for name in ('sim', 'ik', 'probe'):
        if getattr(args, f'cpus_{name}') == AUTO:
            setattr(args, f'cpus_{name}', layout.get(name, ''))

    from predictive_ik.demo import (DEMO_DRIFT_TOLERANCE, DEMO_STATE_TIMEOUT, executable,
                                    NodeProcess, ros_environment)
    import tempfile
    log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix='pik_benchmark_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = ros_environment(log_dir=log_dir / 'ros_log')
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID',
                                           'RMW_IMPLEMENTATION', 'ROS_LOG_DIR',
                                           'FASTRTPS_DEFAULT_PROFILES_FILE',
                                           'FASTDDS_DEFAULT_PROFILES_FILE')})
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Path as PathMsg
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from rclpy.serialization import serialize_message

    from predictive_ik.ros.path_cdr import restamp, stamp_offsets
    from predictive_ik.ros.runner import make_executor, qos_profile, set_rt_priority
    from predictive_ik.ros.send_path import path_message, resolve_path, sample_path

    def node_argv(name, cpus):
        # the nodes default to SCHED_RR and auto pinning: pass every value, '' and 0 too
        return [executable(name), '--executor', args.executor] + ([] if args.node_defaults else [
            '--cpus', cpus, '--rt-priority', str(args.rt_priority)]) + (
            ['--lock-memory'] if args.lock_memory else []) + (
            ['--idle-poll'] if args.idle_poll else [])

    ik_args = node_argv('ik_node', args.cpus_ik) + ['--ros-args']
    if not args.no_stamped:
        ik_args += ['-p', 'publish_joint_trajectory:=true']
    # a path resent after a stop (drift, stale state) starts where the robot stopped: it gets an
    # approach instead of a rejection, so the IK keeps stepping on a trajectory all the window
    ik_args += ['-p', f'max_start_distance:={args.max_start_distance}']
    for param in args.ik_param:
        ik_args += ['-p', param]
    if args.relaxed:
        ik_args += ['-p', f'state_timeout:={DEMO_STATE_TIMEOUT}',
                    '-p', f'drift_tolerance:={DEMO_DRIFT_TOLERANCE}']
    trace_file = log_dir / 'ik_trace.npz'
    if args.trace:
        ik_args += ['-p', f'trace_size:={TRACE_SIZE}', '-p', f'trace_file:={trace_file}']
    sim_args = node_argv('sim_node', args.cpus_sim)
    probe_executor = args.probe_executor or args.executor
    print(f'benchmark: sim_node ({" ".join(sim_args[1:])}) + ik_node ({" ".join(ik_args[1:])}), '
          f'probe here (executor {probe_executor}, cpus {args.cpus_probe or "any"}, nice '
          f'+{args.probe_nice}); ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}, cpus {os.cpu_count()}, '
          f'load {os.getloadavg()[0]:.2f}, nice {args.nice}; logs in {log_dir}', flush=True)
    procs = [NodeProcess('sim_node', sim_args, env, log_dir, args.nice),
             NodeProcess('ik_node', ik_args, env, log_dir, args.nice)]
    if args.nice or args.probe_nice:
        try:
            os.nice(args.nice + args.probe_nice)
        except OSError:
            print(f'niceness +{args.nice + args.probe_nice} refused for the probe',
                  file=sys.stderr)
    if args.cpus_probe:
        from predictive_ik.ros.runner import parse_cpus
        os.sched_setaffinity(0, set(parse_cpus(args.cpus_probe)))
    if args.probe_rt_priority:
        set_rt_priority(args.probe_rt_priority)
    geometric, t_tot = resolve_path(args.path, None, args.t_tot)
    sampled = sample_path(geometric, t_tot)

    rclpy.init()
    node = Node('realtime_probe')
    rec = {'js': [], 'js_stamp': [], 'cmd': [], 'tick': [], 'tick_stamp': []}
    recording = [False]
    status = {'state': None, 'values': {}}
    windows = []          # (ticks counter, window mean / max tick, mean / max IK step [s])

    def on_js(raw, r=rec):
        t = time.time_ns()
        if recording[0]:
            r['js'].append(t)
            r['js_stamp'].append(stamp_ns(raw))

    def on_cmd(raw, r=rec):
        t = time.time_ns()
        if recording[0]:
            r['cmd'].append(t)

    def on_tick(raw, r=rec):
        t = time.time_ns()
        if recording[0]:
            r['tick'].append(t)
            r['tick_stamp'].append(stamp_ns(raw))

    def on_status(msg):
        if msg.status:
            values = {kv.key: kv.value for kv in msg.status[0].values}
            status['state'] = values.get('state')
            status['values'] = values
            if recording[0]:
                try:
                    windows.append((int(values['ticks']), float(values['solve_time_mean']),
                                    float(values['solve_time_max']),
                                    float(values.get('ik_step_time_mean', 'nan')),
                                    float(values.get('ik_step_time_max', 'nan'))))
                except (KeyError, ValueError):
                    pass

    depth = 1000
    subs = [node.create_subscription(JointState, 'joint_states', on_js, depth, raw=True),
            node.create_subscription(JointTrajectoryPoint, 'predictive_ik/joint_command',
                                     on_cmd, depth, raw=True),
            node.create_subscription(DiagnosticArray, 'predictive_ik/status', on_status, 10)]
    if not args.no_stamped:
        subs.append(node.create_subscription(JointTrajectory, 'predictive_ik/joint_trajectory',
                                             on_tick, depth, raw=True))
    path_pub = node.create_publisher(PathMsg, 'predictive_ik/path',
                                     qos_profile(1, transient_local=True))
    executor = make_executor(probe_executor)
    executor.add_node(node)
    sends = []

    def spin_until(pred, timeout):
        deadline = time.monotonic() + timeout
        while not pred() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        return pred()

    # the Path is serialised once; a resend writes fresh stamps into the bytes: 0.9 ms, where
    # building and serialising the 829-pose message took 19 + 8 ms in the probe's thread
    raw_path = serialize_message(path_message(sampled))
    stamp_at = stamp_offsets(raw_path)
    pose_ns = np.concatenate([[0], sampled.t_ns]).astype(np.int64)

    def send():
        now = node.get_clock().now().nanoseconds
        path_pub.publish(restamp(raw_path, stamp_at, now + pose_ns))
        sends.append(time.monotonic())

    code = 1
    try:
        t0 = time.monotonic()
        if not spin_until(lambda: status['state'] is not None
                          and path_pub.get_subscription_count() > 0, DISCOVERY_TIMEOUT):
            print('discovery failed: no IK status within '
                  f'{DISCOVERY_TIMEOUT:g} s', file=sys.stderr)
            return 1
        print(f'discovery after {time.monotonic() - t0:.1f} s; sending {args.path} '
              f'(T_tot {t_tot:g} s, {len(sampled.t_ns)} poses)', flush=True)
        send()
        if not spin_until(lambda: status['state'] in ('approach', 'tracking'), START_TIMEOUT):
            print(f'the IK node did not start the path (state {status["state"]})',
                  file=sys.stderr)
            return 1
        counters0 = dict(status['values'])
        pids = {'sim_node': procs[0].proc.pid, 'ik_node': procs[1].proc.pid,
                'probe': os.getpid()}
        cpu0 = {k: cpu_seconds(pid) for k, pid in pids.items()}
        steal0 = cpu_steal()
        faults0 = {k: page_faults(pid) for k, pid in pids.items()}
        all0 = all_cpu_seconds()
        recording[0] = True
        t_start = time.monotonic()
        t_mono0 = time.monotonic_ns()
        t_wall0 = time.time_ns()
        while time.monotonic() - t_start < args.duration:
            executor.spin_once(timeout_sec=0.01)
            if status['state'] in RESEND_STATES and time.monotonic() - sends[-1] \
                    > RESEND_MIN_INTERVAL:
                send()
        recording[0] = False
        t_wall1 = time.time_ns()
        t_mono1 = time.monotonic_ns()
        cpu1 = {k: cpu_seconds(pid) for k, pid in pids.items()}
        steal1 = cpu_steal()
        faults1 = {k: page_faults(pid) for k, pid in pids.items()}
        all1 = all_cpu_seconds()
        spin_until(lambda: False, 0.2)      # one more status
        counters1 = dict(status['values'])
        code = 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        for proc in reversed(procs):
            proc.stop()

    window = (t_wall1 - t_wall0) / NS_PER_S
    js, js_stamp = np.array(rec['js'], np.int64), np.array(rec['js_stamp'], np.int64)
    cmd = np.array(rec['cmd'], np.int64)
    tick, tick_stamp = np.array(rec['tick'], np.int64), np.array(rec['tick_stamp'], np.int64)
    print(f'\nwindow {window:.1f} s, paths sent {len(sends)}, load average '
          f'{os.getloadavg()[0]:.2f} (2 cores shared with other work)')
    print(f'on time: interval <= {LATE_FACTOR:g} T = {LATE_FACTOR * PERIOD * 1e3:g} ms '
          f'(goal >= {ON_TIME_GOAL} %)')
    cmd_st = interval_stats(cmd)
    ticks_sorted, js_sorted = np.sort(tick_stamp), np.sort(js_stamp)
    tick_st = interval_stats(ticks_sorted)
    print_intervals('joint_command arrivals (probe)', cmd_st)
    if tick_stamp.size:
        print_intervals('IK tick stamps (source)', tick_st)
    print_intervals('joint_states arrivals (probe)', interval_stats(js))
    print_intervals('joint_states stamps (sim)', interval_stats(js_sorted))
    if tick_stamp.size:
        print("late IK tick intervals that overlap a gap of the sim's stamps (both CPUs "
              'silent: a machine stall): {} of {}'.format(
                  shared_gaps(ticks_sorted, js_sorted, LATE_FACTOR * PERIOD * NS_PER_S),
                  tick_st.get('late', 0)))
    print('steal time over the window [ms] (hypervisor): ' + ', '.join(
        f'{c} {1e3 * (steal1[c] - steal0.get(c, 0.0)):.0f}' for c in sorted(steal1)))
    print_latency('latency (a) arrival order', latency_arrival_order(js, cmd))
    if tick_stamp.size:
        print_latency('latency (b) stamps', latency_stamped(js_stamp, js, tick_stamp, tick))
        print_latency('IK tick start -> probe arrival', (tick - tick_stamp) / NS_PER_S)
    print_latency('sim publish -> probe arrival', (js - js_stamp) / NS_PER_S)

    def delta(key):
        try:
            return int(counters1[key]) - int(counters0.get(key, 0))
        except (KeyError, ValueError):
            return 'n/a'

    ticks = delta('ticks')
    if isinstance(ticks, int):
        print(f'ik_node own tick rate (status counter / window): {ticks / window:.1f} Hz')
    print('ik_node status over the window: ticks {}, late periods {}, slow steps {}, '
          'deadline misses {}, solver failures {}; step time max (whole run) {} s, '
          'last window mean {} s, state {}'.format(
              delta('ticks'), delta('late_periods'), delta('slow_steps'),
              delta('deadline_misses'), delta('solver_failures'),
              counters1.get('solve_time_max_total'), counters1.get('solve_time_mean'),
              counters1.get('state')))
    if len(windows) > 1:
        w = np.array(windows)
        dticks = np.diff(w[:, 0])
        mean = float(np.sum(w[1:, 1] * dticks) / max(np.sum(dticks), 1.0))
        ik_mean = float(np.sum(w[1:, 3] * dticks) / max(np.sum(dticks), 1.0))
        print(f'ik_node step time over the window (status windows): mean {mean * 1e3:.3f} ms, '
              f'max {w[1:, 2].max() * 1e3:.3f} ms (tick); IK step alone mean '
              f'{ik_mean * 1e3:.3f} ms, max {w[1:, 4].max() * 1e3:.3f} ms')
    print('CPU use over the window [% of one core]: ' + ', '.join(
        f'{k} {100.0 * (cpu1[k] - cpu0[k]) / window:.0f}' for k in cpu0)
        + ', other processes {:.0f} (2 cores = 200 %)'.format(100.0 * sum(
            t - all0.get(pid, 0.0) for pid, t in all1.items()
            if pid not in pids.values()) / window))
    print('page faults over the window (minor / major): ' + ', '.join(
        f'{k} {faults1[k][0] - faults0[k][0]} / {faults1[k][1] - faults0[k][1]}' for k in pids))
    log = procs[1].log_path.read_text(encoding='utf-8', errors='replace')
    print('ik_node log (whole run): {} stops on stale joint_states, {} on drift, {} paths '
          'started, {} rejected inputs'.format(
              log.count('state stopping: stale'), log.count('state stopping: measured state '
                                                            'drifted'),
              log.count('started a path') + log.count('preempted by a path'),
              log.count('rejected ')))
    if args.trace:
        if trace_file.exists():
            print_trace_report(trace_file, t_mono0, t_mono1)
        else:
            print(f'no tick trace in {trace_file}')
    # the goal is the node's: its ticks by their own stamps; the probe's arrivals add the
    # transport and the probe's own scheduling (printed above)
    judged, st = (('IK ticks by their stamps', tick_st)
                  if tick_stamp.size else ('commands at the probe', cmd_st))
    verdict = st.get('on_time', 0.0) >= ON_TIME_GOAL
    print(f'goal on time >= {ON_TIME_GOAL} % ({judged}: {st.get("on_time", 0.0):.4f} %): '
          f'{"met" if verdict else "NOT met"}')
    return code


if __name__ == '__main__':
    sys.exit(main())
