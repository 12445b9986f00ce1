"""The demo (``./scripts/demo``, ``predictive-ik-demo``) in three parts.

1. The robot model: pinocchio frames at q = 0 and at home, and a MuJoCo picture of it.
2. A short offline evaluation (``predictive_ik.evaluation``, ideal plant, nominal paths):
   X1 at T_tot = 2 s and X2 at T_tot = 1.6 s, local vs predictive p = 3, with the paper's
   numbers beside ours (each run cut at ``--eval-t-max`` simulated seconds).
3. The ROS pipeline, each node its own process: ``sim_node`` (MuJoCo + P-PI, real-time
   paced) and ``ik_node`` (1 kHz predictive IK), ``record`` into a bag, ``send_path X1
   --t-tot 2``; once the IK node logs ``state done`` (or at ``--ros-timeout``) everything is
   stopped with SIGINT, then ``analyze`` computes the metrics of the recorded run.

Outputs in ``--out`` (default ``out/demo``): robot_home.png, robot_summary.json, eval/
(results.json, table.md, figures), frames/ (the robot following X1, p = 3), ros/ (bag, node
logs, metrics.json, figures) and
demo_summary.json.

This machine has two cores shared by everything: the IK node's joint-state timeout and drift
tolerance are relaxed for the demo (``--state-timeout``, ``--drift-tolerance``) so that a
scheduling hiccup does not stop the run; their defaults in the node are safety values.
"""
import argparse
import contextlib
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional, Sequence

import numpy as np

DEFAULT_OUT = 'out/demo'
IMAGE_NAME = 'robot_home.png'
HEADLESS_GL = 'egl'         # MuJoCo off-screen back end without a display (notes section 2)

#: Offline evaluation: (path, T_tot [s]) cases and methods (a short version of Table I).
EVAL_CASES = (('X1', 2.0), ('X2', 1.6))
EVAL_METHODS = ('local', 'predictive-p3')
#: Longest simulated time of one evaluation run [s] (X1 at 2 s with s ~ 0.5 needs ~4 s).
EVAL_T_MAX = 6.0
#: Frames rendered of the robot following X1 (part 2).
FRAMES = 12
#: The path the ROS pipeline runs and its nominal duration [s].
ROS_PATH, ROS_T_TOT = 'X1', 2.0
#: Waits [s]: DDS discovery between processes (0-3 s measured, more under load), the whole
#: run (approach ~2.5 s + the path + settling), and each process's exit after SIGINT.
DISCOVERY_TIMEOUT = 30.0
ROS_TIMEOUT = 60.0
EXIT_TIMEOUT = 10.0
#: Lines of a hung node's log printed with its stacks (NodeProcess.stop).
STACK_LINES = 60
#: Time recorded after the IK node reports the end [s] (the tail of the settling).
TAIL_TIME = 0.5
#: How often the node logs are polled [s].
POLL_PERIOD = 0.1
#: IK node parameters relaxed for the shared 2-core machine (node defaults: 0.02 s, 0.05 rad).
DEMO_STATE_TIMEOUT = 0.2    # [s]
DEMO_DRIFT_TOLERANCE = 0.3  # [rad]
#: Simulated seconds per wall second for the demo's sim_node (both nodes use sim time).
DEMO_REALTIME_FACTOR = 0.25
#: Topics whose subscription by the recorder is awaited before the path is sent.
RECORDED_STREAMS = ('/joint_states', '/predictive_ik/joint_command', '/predictive_ik/scaling',
                    '/mujoco_sim/tcp_pose', '/predictive_ik/status')
#: Log lines of the IK node that end the run.
DONE_MARK = 'state done'
FAILED_MARKS = ('rejected Path', 'drifted from the reference')
#: ROS_DOMAIN_ID when none is set: 100..199 from the process id (as scripts/env.sh).
DOMAIN_BASE, DOMAIN_SPAN = 100, 100
_ROOT = Path(__file__).resolve().parents[1]


def robot_summary(out_dir, config=None) -> dict:
    """TCP and elbow positions [m] at q = 0 and at ``q_home``, and a PNG of the home pose.

    Args:
        out_dir: folder of the picture (created).
        config: package configuration (default: ``load_config()``).

    Returns:
        ``{'joints', 'q_home', 'tcp_zero', 'elbow_zero', 'tcp_home', 'elbow_home', 'image'}``
        (lists of floats, the image path as a string, or None if rendering failed).
    """
    os.environ.setdefault('MUJOCO_GL', HEADLESS_GL)   # read when mujoco is first imported
    from predictive_ik.config import load_config
    from predictive_ik.robot import default_kinematics

    config = load_config() if config is None else config
    kin = default_kinematics(config)
    zero, home = np.zeros(kin.n), config.robot.q_home
    summary = {'joints': list(kin.joint_names), 'q_home': home.tolist(),
               'tcp_zero': kin.tcp(zero).tolist(), 'elbow_zero': kin.elbow(zero).tolist(),
               'tcp_home': kin.tcp(home).tolist(), 'elbow_home': kin.elbow(home).tolist()}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        from predictive_ik.sim.model import build_mj_model, render_png
        image = out / IMAGE_NAME
        render_png(build_mj_model(config), home, image, joint_names=config.robot.joints)
        summary['image'] = str(image)
    except Exception as exc:  # noqa: BLE001 - no GL here: the numbers are still useful
        print(f'robot picture not rendered: {exc}', file=sys.stderr)
        summary['image'] = None
    return summary


def _print_robot(summary: dict) -> None:
    fmt = '({:.4f}, {:.4f}, {:.4f})'.format
    print('robot: ' + ', '.join(summary['joints']))
    print(f"  q = 0:    tcp {fmt(*summary['tcp_zero'])} m, elbow {fmt(*summary['elbow_zero'])} m")
    print(f"  q_home:   tcp {fmt(*summary['tcp_home'])} m, elbow {fmt(*summary['elbow_home'])} m")
    print(f"  picture:  {summary['image']}")


# ------------------------------------------------------------------ offline evaluation
def offline_evaluation(out_dir, cases=EVAL_CASES, methods=EVAL_METHODS,
                       t_max: float = EVAL_T_MAX, jobs: Optional[int] = None) -> List[dict]:
    """Run the cases x methods on the ideal plant (nominal paths, seed 0).

    Args:
        out_dir: folder of results.json, runs/*.npz, table.md and the figures.
        cases: (path name, T_tot [s]) pairs.
        methods: keys of ``predictive_ik.evaluation.METHODS``.
        t_max: longest simulated time of one run [s].
        jobs: worker processes (default: min(2, cpu count)).

    Returns:
        The results.json records (one per run; ``error`` set when a run failed).
    """
    from predictive_ik.evaluation import run_specs, RunSpec
    from predictive_ik.evaluation.cli import report
    specs = [RunSpec(path, float(t_tot), method, 0, 'ideal', t_max=float(t_max))
             for path, t_tot in cases for method in methods]
    jobs = min(len(specs), 2, os.cpu_count() or 1) if jobs is None else jobs
    records = run_specs(specs, out_dir, jobs=jobs, progress=False)
    report(out_dir, records, figures=True)
    return records


def render_run_frames(eval_dir, records: Sequence[dict], out_dir, frames: int = FRAMES,
                      config=None) -> List[str]:
    """PNG frames of the robot along the first predictive X1 run of ``records``."""
    from predictive_ik import load_config
    from predictive_ik.sim.model import build_mj_model
    from predictive_ik.sim.render import render_frames
    config = config or load_config()
    rec = next((r for r in records if r.get('path') == 'X1' and 'predictive' in r['method']
                and not r.get('error')), None)
    if rec is None:
        return []
    with np.load(Path(eval_dir) / rec['file']) as run:
        q = run['q']
    every = max(1, q.shape[0] // frames)
    paths = render_frames(build_mj_model(config), config.robot.joints, q, out_dir, every=every)
    return [str(p) for p in paths]


def _paper_row(path: str, t_tot: float, method: str) -> Optional[list]:
    from predictive_ik.evaluation import paper_results
    table = paper_results().get('table_1', {}).get(path, {})
    key = next((k for k in table if abs(float(k) - t_tot) < 1e-9), None)
    return table.get(key, {}).get(method.replace('-', '_')) if key else None


def format_eval(records: Sequence[dict]) -> str:
    """One line per run: e_max, e_mean, s_mean, z_elb_mean ours / paper, and the time a tick."""
    head = (f'{"path":<5}{"T_tot":>6} {"method":<14}{"e_max [m]":>20}{"e_mean [m]":>20}'
            f'{"s_mean":>14}{"z_elb [m]":>12}{"step [ms]":>10}  done')
    lines = [head, '  (ours / paper, nominal path; the paper averages 10 perturbed paths)']
    for r in records:
        if r.get('error'):
            lines.append(f'{r["path"]:<5}{r["t_tot"]:>6g} {r["method"]:<14}  {r["error"]}')
            continue
        p = _paper_row(r['path'], r['t_tot'], r['method']) or [float('nan')] * 4
        lines.append(
            f'{r["path"]:<5}{r["t_tot"]:>6g} {r["method"]:<14}'
            f'{r["e_max"]:>10.2e}/{p[0]:<9.2e}{r["e_mean"]:>10.2e}/{p[1]:<9.2e}'
            f'{r["s_mean"]:>7.3f}/{p[2]:<6.3f}{r["z_elb_mean"]:>6.2f}/{p[3]:<5.2f}'
            f'{r["t_solve_mean"] * 1e3:>10.3f}  {r["completed"]}')
    return '\n'.join(lines)


# ------------------------------------------------------------------ ROS pipeline
def ros_environment(base: Optional[Dict[str, str]] = None, log_dir=None) -> Dict[str, str]:
    """Return the environment of the node processes: ``scripts/env.sh`` semantics.

    Loopback-only DDS (Fast DDS profile ``config/fastdds_localhost.xml``), a ROS_DOMAIN_ID
    (kept when set, else 100 + pid % 100) and a ROS_LOG_DIR (kept when set, else ``log_dir``
    or a new temporary folder).
    """
    env = dict(os.environ if base is None else base)
    profile = str(_ROOT / 'config' / 'fastdds_localhost.xml')
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', profile)
    env.setdefault('FASTDDS_DEFAULT_PROFILES_FILE', env['FASTRTPS_DEFAULT_PROFILES_FILE'])
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    env.setdefault('ROS_DOMAIN_ID', str(DOMAIN_BASE + os.getpid() % DOMAIN_SPAN))
    if not env.get('ROS_LOG_DIR'):
        env['ROS_LOG_DIR'] = str(log_dir) if log_dir else tempfile.mkdtemp(
            prefix='predictive_ik_roslog_')
    env.setdefault('MUJOCO_GL', HEADLESS_GL)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def executable(name: str) -> str:
    """Return the console script ``name`` next to this interpreter (the venv's bin folder)."""
    path = Path(sys.executable).parent / name
    return str(path) if path.exists() else name


class NodeProcess:
    """A node executable run as a child process, its output (stdout + stderr) in a log file."""

    def __init__(self, name: str, argv: Sequence[str], env: Dict[str, str], log_dir,
                 nice: int = 0):
        """Start ``argv`` as a child process logging to ``<log_dir>/<name>.log``.

        Args:
            name: label (and log file ``<log_dir>/<name>.log``).
            argv: command line.
            env: its environment (:func:`ros_environment`).
            log_dir: folder of the log.
            nice: niceness increment of the child (< 0 needs privileges; ignored if refused).
        """
        self.name = name
        self.log_path = Path(log_dir) / f'{name}.log'
        self._log = open(self.log_path, 'w', encoding='utf-8')
        self.proc = subprocess.Popen(list(argv), stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env, start_new_session=True,
                                     preexec_fn=(lambda: _renice(nice)) if nice else None)

    def text(self) -> str:
        """Return the log so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(encoding='utf-8', errors='replace')

    def alive(self) -> bool:
        """Return True while the process runs."""
        return self.proc.poll() is None

    def stop(self, timeout: float = EXIT_TIMEOUT) -> Optional[int]:
        """SIGINT, wait up to ``timeout`` [s], then SIGTERM, then SIGKILL; the exit code.

        A node that ignores SIGINT is asked for its threads' stacks first (SIGUSR1, see
        ``ros.runner.run``); the end of its log is printed to stderr.
        """
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                print(f'  {self.name} did not exit on {sig.name}', file=sys.stderr)
                if sig is signal.SIGINT:
                    self._print_stacks()
        self._log.close()
        return self.proc.poll()

    def _print_stacks(self, wait: float = 0.5) -> None:
        """Print its threads (:func:`thread_report`), ask for its stacks (SIGUSR1), log tail.

        A process whose main thread never runs cannot write its stacks; the report from /proc
        still names the thread that holds the CPU.
        """
        print(f'  {self.name} threads (CPU time over {wait:g} s):', file=sys.stderr)
        print('\n'.join(f'    {line}' for line in thread_report(self.proc.pid, wait)),
              file=sys.stderr)
        with contextlib.suppress(ProcessLookupError):
            self.proc.send_signal(signal.SIGUSR1)
        time.sleep(wait)
        tail = self.text().splitlines()[-STACK_LINES:]
        print('\n'.join(f'    {line}' for line in tail), file=sys.stderr)


def _thread_stats(pid: int) -> Dict[int, tuple]:
    """{tid: (name, state, policy, rt priority, CPU ticks, wchan)} from /proc/<pid>/task."""
    out = {}
    task = Path(f'/proc/{pid}/task')
    for entry in (task.iterdir() if task.exists() else ()):
        with contextlib.suppress(OSError, ValueError, IndexError):
            stat = (entry / 'stat').read_text()
            fields = stat[stat.rindex(')') + 2:].split()     # after "pid (comm) "
            name = (entry / 'comm').read_text().strip()
            wchan = (entry / 'wchan').read_text().strip() or '-'
            out[int(entry.name)] = (name, fields[0], int(fields[38]), int(fields[37]),
                                    int(fields[11]) + int(fields[12]), wchan)
    return out


def thread_report(pid: int, wait: float = 0.5) -> List[str]:
    """One line a thread of ``pid``: id, name, state, policy/priority, CPU share, wchan.

    Two samples of /proc ``wait`` [s] apart; a thread near 100 % in state R is one that
    keeps its CPU (e.g. spinning under a real-time policy).
    """
    first = _thread_stats(pid)
    time.sleep(wait)
    second = _thread_stats(pid)
    hz = os.sysconf('SC_CLK_TCK')
    policies = {0: 'OTHER', 1: 'FIFO', 2: 'RR', 3: 'BATCH', 5: 'IDLE'}
    lines = []
    for tid, (name, state, policy, prio, ticks, wchan) in sorted(second.items()):
        used = (ticks - first.get(tid, second[tid])[4]) / hz / wait
        lines.append(f'{tid} {name!r} state {state} {policies.get(policy, policy)} {prio} '
                     f'cpu {100 * used:.0f} % wchan {wchan}')
    return lines or [f'no threads of {pid} (gone)']


def _renice(increment: int) -> None:
    try:
        os.nice(increment)
    except OSError:
        pass


def wait_for(predicate, timeout: float, period: float = POLL_PERIOD) -> bool:
    """Poll ``predicate()`` until it is true or ``timeout`` [s] passes; its last value."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() >= deadline:
            return bool(predicate())
        time.sleep(period)
    return True


def recorder_ready(text: str, streams: Sequence[str] = RECORDED_STREAMS) -> bool:
    """Return True when the recorder's log says it subscribed every stream."""
    return all(f'subscribed {s} ' in text for s in streams)


def run_outcome(text: str) -> Optional[str]:
    """'done', 'failed: <line>' or None (still running) from the IK node's log.

    A stale-state stop is not final (the node resumes the path); a drift stop or a rejected
    path is.
    """
    for line in text.splitlines():
        if DONE_MARK in line:
            return 'done'
        if any(mark in line for mark in FAILED_MARKS):
            return f'failed: {line.split("]: ", 1)[-1].strip()}'
    return None


def ros_pipeline(out_dir, path: str = ROS_PATH, t_tot: float = ROS_T_TOT,
                 timeout: float = ROS_TIMEOUT, state_timeout: float = DEMO_STATE_TIMEOUT,
                 drift_tolerance: float = DEMO_DRIFT_TOLERANCE, nice: int = 0,
                 realtime_factor: float = DEMO_REALTIME_FACTOR) -> dict:
    """Run sim_node, ik_node, record and send_path as processes, then analyze the bag.

    Args:
        out_dir: folder of the bag, the node logs, metrics.json and the figures.
        path: ``X1``, ``X2`` or a path file for send_path.
        t_tot: nominal duration T_tot [s].
        timeout: longest wait for the IK node's end of the path [s].
        state_timeout, drift_tolerance: IK node parameters [s], [rad] (module doc).
        nice: niceness increment of sim_node and ik_node (e.g. -5 to favour them over
            other work on the machine; needs privileges).
        realtime_factor: pace of the simulated clock against the wall clock.

    Returns:
        ``{'outcome', 'bag', 'metrics', 'files', 'logs', 'exit_codes', 'ik_warnings',
        'wall_time'}``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    bag = out / 'bag'
    if bag.exists():
        import shutil
        shutil.rmtree(bag)
    env = ros_environment(log_dir=out / 'ros_log')
    t0 = time.monotonic()
    procs: List[NodeProcess] = []
    outcome = 'not started'
    try:
        # Both nodes on the simulation clock: the sim publishes /clock at its pace and the IK
        # node ticks on it, so a slow tick slows the simulated time instead of the robot
        # running ahead of its reference (on the wall clock, with the recorder as a third
        # Python process on the two cores, 1 kHz is not held reliably: README, Real time).
        # The recorder stamps on the same clock, so the bag's receive times match the stamps.
        procs.append(NodeProcess('sim_node', [
            executable('sim_node'), '--ros-args', '-p', 'publish_clock:=true',
            '-p', f'realtime_factor:={realtime_factor}'], env, out, nice))
        procs.append(NodeProcess('ik_node', [
            executable('ik_node'), '--ros-args', '-p', 'use_sim_time:=true',
            '-p', f'state_timeout:={state_timeout}',
            '-p', f'drift_tolerance:={drift_tolerance}'], env, out, nice))
        recorder = NodeProcess('record', [executable('record'), '-o', str(bag), '--ros-args',
                                          '-p', 'use_sim_time:=true'], env, out)
        procs.append(recorder)
        ik = procs[1]
        print(f'  started sim_node, ik_node, record (ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}); '
              f'waiting for discovery ...', flush=True)
        ready = wait_for(lambda: recorder_ready(recorder.text())
                         and 'first joint state' in ik.text()
                         or not all(p.alive() for p in procs), DISCOVERY_TIMEOUT)
        if not ready or not all(p.alive() for p in procs):
            dead = [p.name for p in procs if not p.alive()]
            outcome = f'failed: discovery (dead: {dead})'
        else:
            print(f'  discovery done after {time.monotonic() - t0:.1f} s; '
                  f'send_path {path} --t-tot {t_tot:g}', flush=True)
            procs.append(NodeProcess('send_path', [executable('send_path'), path, '--t-tot',
                                                   f'{t_tot:g}'], env, out))
            wait_for(lambda: run_outcome(ik.text()) is not None or not ik.alive(), timeout)
            outcome = run_outcome(ik.text()) or ('failed: ik_node exited' if not ik.alive()
                                                 else f'failed: timeout {timeout:g} s')
            if outcome == 'done':
                time.sleep(TAIL_TIME)
    finally:
        codes = {}
        for p in [q for q in procs if q.name == 'record'] + [
                q for q in reversed(procs) if q.name != 'record']:
            codes[p.name] = p.stop()
    ik_text = next((p.text() for p in procs if p.name == 'ik_node'), '')
    result = {'outcome': outcome, 'bag': str(bag), 'exit_codes': codes,
              'logs': {p.name: str(p.log_path) for p in procs},
              'ik_warnings': sum('[WARN]' in line for line in ik_text.splitlines()),
              'ik_events': [line.split(']: ', 1)[-1] for line in ik_text.splitlines()
                            if 'state ' in line][-6:],
              'wall_time': time.monotonic() - t0, 'metrics': None, 'files': []}
    if bag.exists():
        from predictive_ik.bags.analyze import analyze_bag, write_outputs
        try:
            analysis = analyze_bag(bag)
            result['metrics'] = analysis.metrics
            result['files'] = [str(f) for f in write_outputs(analysis, out)]
        except Exception as exc:  # noqa: BLE001 - report, the demo goes on
            result['analyze_error'] = f'{type(exc).__name__}: {exc}'
    return result


def _print_ros(result: dict) -> None:
    from predictive_ik.bags.analyze import format_table
    print(f'  outcome: {result["outcome"]} ({result["wall_time"]:.1f} s wall); exit codes '
          f'{result["exit_codes"]}; ik_node warnings: {result["ik_warnings"]}')
    for line in result['ik_events']:
        print(f'    ik_node: {line}')
    if result['metrics'] is not None:
        print('  analyze ' + result['bag'] + ':')
        print('\n'.join('    ' + line for line in format_table(result['metrics']).splitlines()))
        print('  wrote ' + ', '.join(result['files']))
    elif 'analyze_error' in result:
        print(f'  analyze failed: {result["analyze_error"]}')


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the demo."""
    p = argparse.ArgumentParser(prog='predictive-ik-demo', description=__doc__.split('\n')[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument('--out', default=DEFAULT_OUT, help='output folder')
    p.add_argument('--skip-eval', action='store_true', help='no offline evaluation')
    p.add_argument('--skip-ros', action='store_true', help='no ROS pipeline')
    p.add_argument('--eval-t-max', type=float, default=EVAL_T_MAX, metavar='S',
                   help='longest simulated time of one evaluation run [s]')
    p.add_argument('--ros-path', default=ROS_PATH, help='path sent to the IK node')
    p.add_argument('--ros-t-tot', type=float, default=ROS_T_TOT, metavar='T',
                   help='its nominal duration T_tot [s]')
    p.add_argument('--ros-timeout', type=float, default=ROS_TIMEOUT, metavar='S',
                   help='longest wait for the end of the path [s]')
    p.add_argument('--state-timeout', type=float, default=DEMO_STATE_TIMEOUT, metavar='S',
                   help='ik_node state_timeout [s] (relaxed: shared 2-core machine)')
    p.add_argument('--drift-tolerance', type=float, default=DEMO_DRIFT_TOLERANCE,
                   metavar='RAD', help='ik_node drift_tolerance [rad]')
    p.add_argument('--nice', type=int, default=0,
                   help='niceness increment of sim_node and ik_node (< 0 needs privileges)')
    p.add_argument('--realtime-factor', type=float, default=DEMO_REALTIME_FACTOR,
                   help='simulated seconds per wall second (both nodes run on sim time)')
    return p


def main(argv=None) -> int:
    """Entry point of predictive-ik-demo; 0 when every part that ran succeeded."""
    args = build_parser().parse_args(argv)
    out = Path(args.out)
    t0 = time.monotonic()
    print('== 1. robot model', flush=True)
    summary = robot_summary(out)
    _print_robot(summary)
    (out / 'robot_summary.json').write_text(json.dumps(summary, indent=2), encoding='utf-8')
    status = 0
    demo = {'robot': summary}
    if not args.skip_eval:
        print(f'== 2. offline evaluation (ideal plant, runs cut at {args.eval_t_max:g} s)',
              flush=True)
        t1 = time.monotonic()
        records = offline_evaluation(out / 'eval', t_max=args.eval_t_max)
        print(format_eval(records))
        print(f'  {len(records)} runs in {time.monotonic() - t1:.1f} s wall; '
              f'tables and figures in {out / "eval"}')
        demo['eval'] = records
        status |= any(r.get('error') for r in records)
        try:
            demo['frames'] = render_run_frames(out / 'eval', records, out / 'frames')
            print(f'  {len(demo["frames"])} frames of the robot on X1 in {out / "frames"}')
        except Exception as exc:  # noqa: BLE001 - rendering needs EGL; the demo goes on
            print(f'  frames not rendered: {exc}', file=sys.stderr)
    if not args.skip_ros:
        print('== 3. ROS pipeline: sim_node + ik_node + record, send_path '
              f'{args.ros_path} --t-tot {args.ros_t_tot:g}, analyze', flush=True)
        result = ros_pipeline(out / 'ros', args.ros_path, args.ros_t_tot, args.ros_timeout,
                              args.state_timeout, args.drift_tolerance, args.nice,
                              args.realtime_factor)
        _print_ros(result)
        demo['ros'] = result
        status |= result['outcome'] != 'done' or result['metrics'] is None
    (out / 'demo_summary.json').write_text(json.dumps(demo, indent=2, default=str),
                                           encoding='utf-8')
    print(f'demo finished in {time.monotonic() - t0:.1f} s; summary in '
          f'{out / "demo_summary.json"}')
    return int(bool(status))


if __name__ == '__main__':
    sys.exit(main())
