#!/usr/bin/env python3
"""An outside rclpy client: default-QoS Path publisher, follow runs on the sim, figures.

Usage (from the repository root)::

    source scripts/env.sh
    .venv/bin/python scripts/outside_client.py --launch [--runs 20] [--path X1] [--t-tot 2]
        [--node-args '--rt-priority 0'] [--load 1] [--ik-args '-p state_timeout:=0.02']

The client is written as a user would write one: ``create_publisher(Path, topic, 10)``
(RELIABLE, VOLATILE, depth 10) and default-QoS subscriptions of ``predictive_ik/joint_command``,
``predictive_ik/status`` and ``mujoco_sim/tcp_pose``; nothing of the package's QoS helpers.
With ``--launch`` it starts ``sim_node`` and ``ik_node`` as processes with their own defaults
(plus ``--node-args`` for both, ``--ik-args`` ROS arguments for the IK node); without it, it
talks to nodes already running in its ROS domain. ``--load N`` runs N CPU-bound processes
(a busy loop each, normal priority) for the whole session.

A warm-up run brings the robot to the path's start; then each run publishes the path with
fresh stamps and waits for the IK node's status to say ``done``. Per run it prints:

* outcome: ``done``; ``resumed`` (done, after a stop on stale joint states and the resume of
  the rest of the path); ``lost`` (the node went idle and stayed so for ``LOST_IDLE`` s
  without resuming, or no done within the timeout);
* commands/s at the client: (N - 1) / (last - first arrival) of the joint commands received
  between the publication and ``done``;
* e_max [mm]: largest distance of the simulated TCP (``mujoco_sim/tcp_pose``, 100 Hz) to the
  geometric path, over the poses from the first ``tracking`` status to ``done``;
* the IK node's status counters that changed during the run (brakes, state gaps, drift...).
"""
import argparse
import os
from pathlib import Path as FilePath
import shlex
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402,I100
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402

from predictive_ik.demo import executable, NodeProcess, ros_environment  # noqa: E402
from predictive_ik.paths import distance_to_path  # noqa: E402
from predictive_ik.ros.send_path import path_message, resolve_path, sample_path  # noqa: E402

#: Waits [s]: nodes up and matched; one run beyond its nominal time; pause between runs.
START_TIMEOUT = 60.0
RUN_SLACK = 20.0
PAUSE = 0.5
#: Idle this long after moving, without a resume: the path is lost [s].
LOST_IDLE = 2.0
#: Status counters reported when they change during a run.
COUNTERS = ('brakes', 'solver_failures', 'guard_trips', 'joint_states_rejected',
            'rejected_inputs', 'state_gaps', 'state_stops', 'drift_excess', 'drift_stops',
            'tick_gaps', 'late_periods')
NS_PER_S = 1_000_000_000


class Client(Node):
    """The user's node: publishes paths, records commands, status and the simulated TCP."""

    def __init__(self):
        """Create the default-QoS publisher and subscriptions."""
        super().__init__('outside_client')
        self.path_pub = self.create_publisher(Path, 'predictive_ik/path', 10)
        self.cmd_ns = []
        self.tcp = []                      # (arrival ns, x, y, z)
        self.status = None
        self.status_ns = 0
        self.states = []                   # (arrival ns, state)
        self.create_subscription(JointTrajectoryPoint, 'predictive_ik/joint_command',
                                 self._on_cmd, 10, raw=True)
        self.create_subscription(DiagnosticArray, 'predictive_ik/status', self._on_status, 10)
        self.create_subscription(PoseStamped, 'mujoco_sim/tcp_pose', self._on_tcp, 10)

    def _on_cmd(self, raw):
        self.cmd_ns.append(time.monotonic_ns())

    def _on_tcp(self, msg):
        p = msg.pose.position
        self.tcp.append((time.monotonic_ns(), p.x, p.y, p.z))

    def _on_status(self, msg):
        if msg.status:
            self.status = {kv.key: kv.value for kv in msg.status[0].values}
            self.status_ns = time.monotonic_ns()
            self.states.append((self.status_ns, self.status.get('state')))


def spin_until(executor, predicate, timeout):
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return predicate()


def run_once(client, executor, geometric, sampled, timeout):
    """Publish the path, wait for done; return a dict of the run's figures."""
    before = dict(client.status)
    n_states = len(client.states)
    t_pub = time.monotonic_ns()
    msg = path_message(sampled, 'world', client.get_clock().now().nanoseconds)
    client.path_pub.publish(msg)

    def finished():
        seen = [(t, s) for t, s in client.states[n_states:]]
        if not any(s in ('approach', 'tracking', 'stopping') for _, s in seen):
            return False
        if seen[-1][1] == 'done':
            return True
        idle = [t for t, s in seen if s == 'idle']
        return seen[-1][1] == 'idle' and (time.monotonic_ns() - idle[-1]) / NS_PER_S > LOST_IDLE
    spin_until(executor, finished, timeout)
    t_end = time.monotonic_ns()
    seen = client.states[n_states:]
    states = [s for _, s in seen]
    outcome = 'lost'
    if states and states[-1] == 'done':
        outcome = 'resumed' if 'idle' in states else 'done'
    track = [t for t, s in seen if s == 'tracking']
    t_track = track[0] if track else t_end
    done = [t for t, s in seen if s == 'done']
    t_done = done[-1] if done else t_end
    cmds = np.array([t for t in client.cmd_ns if t_pub <= t <= t_done], dtype=np.int64)
    rate = (len(cmds) - 1) / ((cmds[-1] - cmds[0]) / NS_PER_S) if len(cmds) > 1 else 0.0
    tcp = np.array([r[1:] for r in client.tcp if t_track <= r[0] <= t_done])
    e_max = float(distance_to_path(geometric, tcp).max()) if len(tcp) else float('nan')
    after = client.status
    changed = {k: f'{before.get(k)}->{after.get(k)}' for k in COUNTERS
               if k in after and after.get(k) != before.get(k)}
    return dict(outcome=outcome, rate=rate, n_cmds=len(cmds), e_max=e_max,
                duration=(t_done - t_pub) / NS_PER_S, changed=changed,
                states=' '.join(s for _, s in seen[::3])[:60])


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--runs', type=int, default=5)
    p.add_argument('--path', default='X1')
    p.add_argument('--t-tot', type=float, default=2.0)
    p.add_argument('--launch', action='store_true', help='start sim_node and ik_node')
    p.add_argument('--node-args', default='', help='arguments of both nodes (before --ros-args)')
    p.add_argument('--ik-args', default='', help='ROS arguments of ik_node (after --ros-args)')
    p.add_argument('--load', type=int, default=0, help='CPU-bound processes run meanwhile')
    p.add_argument('--executor', choices=('events', 'single'), default='events')
    opts = p.parse_args()

    procs, loads = [], []
    log_dir = tempfile.mkdtemp(prefix='pik_outside_')
    env = ros_environment(log_dir=log_dir)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_LOG_DIR',
                                           'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'FASTRTPS_DEFAULT_PROFILES_FILE',
                                           'FASTDDS_DEFAULT_PROFILES_FILE',
                                           'RMW_IMPLEMENTATION')})
    geometric, t_tot = resolve_path(opts.path, None, opts.t_tot)
    sampled = sample_path(geometric, t_tot)
    rclpy.init()
    client = Client()
    if opts.executor == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    else:
        executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(client)
    results = []
    try:
        for _ in range(opts.load):
            loads.append(subprocess.Popen([sys.executable, '-c', 'while True: pass']))
        if opts.launch:
            node_args = shlex.split(opts.node_args)
            procs.append(NodeProcess('sim_node', [executable('sim_node'), *node_args], env,
                                     log_dir))
            procs.append(NodeProcess('ik_node', [executable('ik_node'), *node_args,
                                                 '--ros-args', *shlex.split(opts.ik_args)],
                                     env, log_dir))
        ok = spin_until(executor, lambda: client.status is not None
                        and client.path_pub.get_subscription_count() > 0
                        and client.status.get('state') == 'idle', START_TIMEOUT)
        if not ok:
            raise SystemExit(f'no idle IK node matched within {START_TIMEOUT} s; logs in '
                             f'{log_dir}')
        print(f'domain {env["ROS_DOMAIN_ID"]}, logs {log_dir}; nodes: {opts.node_args!r}, '
              f'ik: {opts.ik_args!r}, load {opts.load}; path {opts.path} at {t_tot} s, '
              f'{len(sampled.points)} poses; uptime: {os.getloadavg()}')
        warm = run_once(client, executor, geometric, sampled, t_tot * 5 + RUN_SLACK)
        print(f'warm-up: {warm["outcome"]} in {warm["duration"]:.2f} s')
        for k in range(opts.runs):
            spin_until(executor, lambda: False, PAUSE)
            r = run_once(client, executor, geometric, sampled, t_tot * 5 + RUN_SLACK)
            results.append(r)
            print(f'run {k + 1:2d}: {r["outcome"]:7s}  {r["rate"]:7.1f} commands/s  e_max '
                  f'{r["e_max"] * 1e3:6.3f} mm  {r["duration"]:5.2f} s  {r["changed"]}',
                  flush=True)
    finally:
        executor.shutdown()
        client.destroy_node()
        rclpy.try_shutdown()
        for proc in reversed(procs):
            proc.stop()
        for load in loads:
            load.kill()
            load.wait()
    if results:
        lost = sum(r['outcome'] == 'lost' for r in results)
        resumed = sum(r['outcome'] == 'resumed' for r in results)
        rates = [r['rate'] for r in results]
        e = [r['e_max'] for r in results]
        print(f'{len(results)} runs: {lost} lost, {resumed} resumed after a stop; commands/s '
              f'min {min(rates):.1f} mean {np.mean(rates):.1f}; e_max max '
              f'{np.nanmax(e) * 1e3:.3f} mm, mean {np.nanmean(e) * 1e3:.3f} mm; load average '
              f'{os.getloadavg()}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
