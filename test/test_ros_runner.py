"""runner: executor and scheduling options, and both executables under the events executor.

The in-process tests of the other files keep the SingleThreadedExecutor; here sim_node and
ik_node run as processes with ``--executor events`` (their default), as ``ros2 run`` would
start them, and a probe in this process checks topics, the parameter service, the path worker
thread, the ``~/stop`` service and a clean exit on SIGINT.
"""
import contextlib
import os
import pathlib
import shutil
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectoryPoint

from predictive_ik.demo import (DEMO_DRIFT_TOLERANCE, DEMO_STATE_TIMEOUT, executable,
                                NodeProcess, ros_environment)
from predictive_ik.errors import InputError
from predictive_ik.ros.runner import (CPU_LATENCY_QOS, EXECUTORS, hold_cpu_latency,
                                      make_executor, parse_cpus, RT_POLICY, set_rt_priority)
from predictive_ik.ros.send_path import path_message, resolve_path, sample_path
from ros_harness import RosEnv

#: Deadlines [s] (bounds on waiting, nothing is timed): discovery and start-up of two
#: processes on two shared cores, a service answer, the exit after SIGINT.
START_TIMEOUT = 60.0
CALL_TIMEOUT = 20.0
EXIT_TIMEOUT = 15.0
#: Commands received before the checks start (0.2 s of the 1 kHz stream).
MIN_COMMANDS = 200
#: This test is about the executor, not real time: a loaded machine must not stop the motion
#: on a late joint state or the drift it causes (the demo's settings).
RELAXED = ['-p', f'state_timeout:={DEMO_STATE_TIMEOUT}',
           '-p', f'drift_tolerance:={DEMO_DRIFT_TOLERANCE}']


def test_parse_cpus():
    allowed = sorted(os.sched_getaffinity(0))
    assert parse_cpus('') == []
    assert parse_cpus(str(allowed[0])) == [allowed[0]]
    assert parse_cpus(f'{allowed[0]}-{allowed[-1]}') == allowed
    assert parse_cpus(','.join(map(str, allowed))) == allowed
    with pytest.raises(InputError, match='--cpus'):
        parse_cpus('one')
    with pytest.raises(InputError, match='not available'):
        parse_cpus(str(max(allowed) + 1000))


#: Run the snippet in a fresh interpreter: the real-time settings stay out of the test process.
_RT_SNIPPET = (
    'import os, sys; from predictive_ik.ros.runner import RT_POLICY, RT_PRIORITY, resolve_cpus, '
    'set_rt_priority; ok = set_rt_priority(RT_PRIORITY, "ik_node"); '
    'print(ok, os.sched_getscheduler(0) == RT_POLICY, resolve_cpus("auto", ok, "last"), '
    'resolve_cpus("auto", ok, "first"), resolve_cpus("", ok, "last"))')


def _rt_subprocess(prefix=()):
    result = subprocess.run([*prefix, sys.executable, '-c', _RT_SNIPPET], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip(), result.stderr


def test_real_time_by_default_where_permitted():
    # SCHED_RR at RT_PRIORITY (this test runs as root here); pinned to a CPU of its own
    out, err = _rt_subprocess()
    allowed = sorted(os.sched_getaffinity(0))
    if os.geteuid() != 0:
        pytest.skip('needs CAP_SYS_NICE (root) to see real-time granted')
    pins = ([allowed[-1]], [allowed[0]]) if len(allowed) > 1 else ([], [])
    assert out == f'True True {pins[0]} {pins[1]} []', (out, err)
    assert 'refused' not in err


_PROMOTE_SNIPPET = (
    'import os, threading; from predictive_ik.ros.runner import RT_POLICY, RT_PRIORITY, '
    'normal_priority, promote_threads; ev = threading.Event(); ids = {}\n'
    'def plain(): ids["plain"] = threading.get_native_id(); ev.wait()\n'
    'def worker(): normal_priority(); ids["worker"] = threading.get_native_id(); ev.wait()\n'
    'ts = [threading.Thread(target=f) for f in (plain, worker)]; [t.start() for t in ts]\n'
    'while len(ids) < 2: pass\n'
    'n = promote_threads(RT_PRIORITY); rt = lambda t: os.sched_getscheduler(t) == RT_POLICY\n'
    'print(n, rt(0), rt(ids["plain"]), rt(ids["worker"])); ev.set()')


def test_promote_threads_moves_every_thread_but_the_workers():
    """The node's start runs at normal priority; then all its threads go under SCHED_RR."""
    if os.geteuid() != 0:
        pytest.skip('needs CAP_SYS_NICE (root) to see real-time granted')
    result = subprocess.run([sys.executable, '-c', _PROMOTE_SNIPPET], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    n, main, plain, worker = result.stdout.split()
    assert (main, plain, worker) == ('True', 'True', 'False')
    assert int(n) >= 2


_START_SNIPPET = (
    'import os, rclpy.node; from predictive_ik.ros.runner import RT_POLICY, RT_PRIORITY, run\n'
    'seen = []\n'
    'def make():\n'
    '    seen.append(os.sched_getscheduler(0) == RT_POLICY)\n'
    '    node = rclpy.node.Node("start_probe"); node.done = True; return node\n'
    'run(make, args=[], rt_priority=RT_PRIORITY)\n'
    'print(seen[0], os.sched_getscheduler(0) == RT_POLICY)')


@pytest.mark.dds
def test_the_node_is_built_at_normal_priority_then_spun_real_time(tmp_path):
    if os.geteuid() != 0:
        pytest.skip('needs CAP_SYS_NICE (root) to see real-time granted')
    with RosEnv() as env:
        penv = ros_environment(dict(os.environ, ROS_DOMAIN_ID=str(env.domain_id)),
                               log_dir=tmp_path / 'ros_log')
        result = subprocess.run([sys.executable, '-c', _START_SNIPPET], capture_output=True,
                                text=True, timeout=60, env=penv)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['False', 'True']


def _policies(pid):
    """{thread id: scheduling policy} of a running process."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        with contextlib.suppress(ProcessLookupError, FileNotFoundError):
            out[int(tid)] = os.sched_getscheduler(int(tid))
    return out


@pytest.mark.skipif(shutil.which('setpriv') is None, reason='needs util-linux setpriv')
def test_refused_real_time_warns_once_and_runs_normally():
    # a process without CAP_SYS_NICE and with rtprio limit 0: real refusal by the kernel
    out, err = _rt_subprocess(['setpriv', '--inh-caps=-sys_nice', '--bounding-set=-sys_nice'])
    assert out == 'False False [] [] []', (out, err)
    lines = [line for line in err.splitlines() if 'refused' in line]
    assert len(lines) == 1, err
    assert 'ik_node' in lines[0] and 'CAP_SYS_NICE' in lines[0] and 'ulimit -r' in lines[0]
    assert '--rt-priority 0' in lines[0] and 'normal priority' in lines[0]


def test_idle_poll_holds_the_cpu_latency_while_open(tmp_path, capsys):
    qos = pathlib.Path(CPU_LATENCY_QOS)

    def latency():
        return int.from_bytes(qos.read_bytes()[:4], sys.byteorder, signed=True)

    if os.geteuid() != 0 or not qos.exists():
        pytest.skip(f'needs root and {qos} to see the request granted')
    before = latency()
    fd = hold_cpu_latency('ik_node')
    try:
        assert fd is not None and latency() == 0
    finally:
        os.close(fd)
    assert latency() == before != 0                        # dropped with the descriptor
    # refused (here: a path that cannot be opened): one warning naming the flag, no request
    assert hold_cpu_latency('ik_node', str(tmp_path / 'none' / 'latency')) is None
    err = capsys.readouterr().err
    assert err.count('--idle-poll refused') == 1 and 'ik_node' in err


def test_bad_executor_and_priority():
    assert EXECUTORS == ('events', 'single')
    with pytest.raises(InputError, match='executor must be one of'):
        make_executor('multi')
    with pytest.raises(InputError, match='--rt-priority'):
        set_rt_priority(100)
    assert set_rt_priority(0) is False


def _state(statuses):
    if not statuses or not statuses[-1].status:
        return None
    return {kv.key: kv.value for kv in statuses[-1].status[0].values}.get('state')


def _call(env, client, request):
    assert client.wait_for_service(timeout_sec=CALL_TIMEOUT)
    future = client.call_async(request)
    assert env.spin_until(future.done, CALL_TIMEOUT)
    return future.result()


@pytest.mark.dds
def test_nodes_under_the_events_executor(tmp_path):
    with RosEnv() as env:
        ns = env.namespace
        penv = ros_environment(dict(os.environ, ROS_DOMAIN_ID=str(env.domain_id)),
                               log_dir=tmp_path / 'ros_log')
        remap = ['--ros-args', '-r', f'__ns:={ns}']
        procs = [NodeProcess('sim_node', [executable('sim_node'), '--executor', 'events']
                             + remap, penv, tmp_path),
                 NodeProcess('ik_node', [executable('ik_node'), '--executor', 'events']
                             + remap + RELAXED, penv, tmp_path)]
        codes = None
        try:
            probe = env.probe()
            cmds = probe.listen('predictive_ik/joint_command', JointTrajectoryPoint)
            statuses = probe.listen('predictive_ik/status', DiagnosticArray)
            assert env.spin_until(lambda: len(cmds) >= MIN_COMMANDS and _state(statuses)
                                  == 'idle', START_TIMEOUT), (procs[1].text(), len(cmds))
            assert len(cmds[-1].positions) == 9
            if os.geteuid() == 0:        # real time granted: every thread of both nodes
                for proc in procs:
                    policies = _policies(proc.proc.pid)
                    assert set(policies.values()) == {RT_POLICY}, (proc.name, policies)

            client = env.node('client')
            params = client.create_client(SetParameters, f'{ns}/predictive_ik/set_parameters')
            result = _call(env, params, SetParameters.Request(parameters=[
                Parameter('approach_speed', value=0.05).to_parameter_msg(),
                Parameter('max_start_distance', value=1.0).to_parameter_msg()]))
            assert [r.successful for r in result.results] == [True, True]
            refused = _call(env, params, SetParameters.Request(parameters=[
                Parameter('approach_speed', value=50.0).to_parameter_msg()]))
            assert not refused.results[0].successful

            geometric, t_tot = resolve_path('X1', None, 2.0)
            path_pub = client.create_publisher(Path, 'predictive_ik/path', 10)
            assert env.spin_until(lambda: path_pub.get_subscription_count() > 0, CALL_TIMEOUT)
            path_pub.publish(path_message(sample_path(geometric, t_tot), stamp_ns=0))
            assert env.spin_until(lambda: _state(statuses) in ('approach', 'tracking'),
                                  START_TIMEOUT), procs[1].text()

            stop = client.create_client(Trigger, f'{ns}/predictive_ik/stop')
            answer = _call(env, stop, Trigger.Request())
            assert answer.success, answer.message
            assert env.spin_until(lambda: _state(statuses) in ('stopping', 'idle'),
                                  CALL_TIMEOUT)
        finally:
            codes = [proc.stop(EXIT_TIMEOUT) for proc in reversed(procs)]
        assert codes == [0, 0], [proc.text() for proc in procs]
        for proc in procs:
            text = proc.text()
            assert 'Traceback' not in text and 'FATAL' not in text, text
