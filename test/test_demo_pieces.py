"""The demo's pieces: the short offline evaluation and the ROS pipeline helpers.

The evaluation runs on a tiny budget; the helpers are the environment, log parsing and a
real node process stopped by SIGINT.
"""
import json
import os
import sys
import threading
import time

import numpy as np
import pytest

from predictive_ik import demo


def test_demo_skip_ros_tiny_budget(tmp_path, capsys):
    out = tmp_path / 'demo'
    assert demo.main(['--out', str(out), '--skip-ros', '--eval-t-max', '0.05']) == 0
    text = capsys.readouterr().out
    records = json.loads((out / 'eval' / 'results.json').read_text())
    assert len(records) == len(demo.EVAL_CASES) * len(demo.EVAL_METHODS)
    assert {(r['path'], r['t_tot'], r['method']) for r in records} == {
        (p, t, m) for p, t in demo.EVAL_CASES for m in demo.EVAL_METHODS}
    for r in records:
        assert 'error' not in r, r
        assert r['ticks'] == 50                  # 0.05 s of 1 ms ticks, cut by t_max
        assert r['completed'] is False
        assert 0.0 <= r['e_max'] < 1e-2          # the first 50 ms start on the path
        assert 0.0 < r['s_mean'] <= 1.0
        assert r['limit_violations'] == 0
    summary = json.loads((out / 'demo_summary.json').read_text())
    assert summary['robot']['tcp_home'] == pytest.approx([0.5227, -0.0222, 1.4940], abs=1e-3)
    assert 'ros' not in summary
    for r in records:                            # one table line per run, ours / paper
        assert f'{r["e_max"]:.2e}/' in text
    assert (out / 'eval' / 'table.md').exists()


def test_format_eval_shows_paper_values():
    rec = {'path': 'X1', 't_tot': 2.0, 'method': 'predictive-p3', 'e_max': 1e-4,
           'e_mean': 1e-5, 's_mean': 0.95, 'z_elb_mean': 1.4, 't_solve_mean': 4.5e-4,
           'completed': True}
    line = demo.format_eval([rec]).splitlines()[-1]
    assert '1.00e-04/2.59e-04' in line          # paper Table I, X1 T_tot = 2 s, p = 3
    assert '0.950/0.964' in line and '0.450' in line


def test_ros_environment_is_loopback_only(tmp_path):
    env = demo.ros_environment({'PATH': '/bin'}, log_dir=tmp_path)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'
    assert env['FASTDDS_DEFAULT_PROFILES_FILE'].endswith('config/fastdds_localhost.xml')
    assert os.path.exists(env['FASTDDS_DEFAULT_PROFILES_FILE'])
    assert 100 <= int(env['ROS_DOMAIN_ID']) < 200
    assert env['ROS_LOG_DIR'] == str(tmp_path)
    kept = demo.ros_environment({'ROS_DOMAIN_ID': '7', 'ROS_LOG_DIR': '/x'})
    assert kept['ROS_DOMAIN_ID'] == '7' and kept['ROS_LOG_DIR'] == '/x'


def test_log_parsing():
    rec = ''.join(f'[INFO] [1.0] [predictive_ik_record]: subscribed {t} [some/msg/Type]\n'
                  for t in demo.RECORDED_STREAMS)
    assert demo.recorder_ready(rec)
    assert not demo.recorder_ready(rec.replace('/mujoco_sim/tcp_pose ', '/other '))
    ik = ('[INFO] [1.0] [predictive_ik]: state approach: started a path\n'
          '[WARN] [2.0] [predictive_ik]: state stopping: stale joint_states: braking\n'
          '[INFO] [2.1] [predictive_ik]: state idle: at rest, holding\n')
    assert demo.run_outcome(ik) is None          # a stale stop resumes: not final
    assert demo.run_outcome(ik + '[INFO] [3.0] [predictive_ik]: state done: end\n') == 'done'
    failed = demo.run_outcome(ik + '[WARN] [3.0] [predictive_ik]: state stopping: measured '
                                   'state drifted from the reference\n')
    assert failed.startswith('failed: state stopping')


@pytest.mark.dds
def test_node_process_stops_on_sigint(tmp_path):
    env = demo.ros_environment(log_dir=tmp_path / 'log')
    proc = demo.NodeProcess('send_path', [demo.executable('send_path'), 'X1', '--t-tot', '2'],
                            env, tmp_path)
    assert demo.wait_for(lambda: 'published' in proc.text() or not proc.alive(), 30.0)
    assert proc.alive()
    t0 = time.monotonic()
    assert proc.stop() == 0                      # SIGINT: clean exit code
    assert time.monotonic() - t0 < demo.EXIT_TIMEOUT
    assert 'poses on /predictive_ik/path' in proc.text()


def test_frames_of_a_run_are_rendered(tmp_path):
    """Part 2 of the demo renders the robot along the predictive X1 run (off-screen EGL)."""
    from predictive_ik.demo import render_run_frames
    (tmp_path / 'runs').mkdir()
    q = np.linspace([0, 0, 0, -0.85, 0, 0.3, 0, -0.1, 0], [0.3, 0.2, 0, -0.6, 0, 0.5, 0, 0, 0],
                    40)
    np.savez(tmp_path / 'runs' / 'x1.npz', q=q)
    records = [{'path': 'X1', 'method': 'local', 'file': 'runs/none.npz'},
               {'path': 'X1', 'method': 'predictive-p3', 'file': 'runs/x1.npz'}]
    frames = render_run_frames(tmp_path, records, tmp_path / 'frames', frames=4)
    assert len(frames) == 4
    sizes = [os.path.getsize(f) for f in frames]
    assert min(sizes) > 2000
    assert len(set(sizes)) > 1                      # the robot moved between frames


def test_a_node_that_ignores_sigint_leaves_its_stacks(tmp_path, capsys):
    """NodeProcess.stop escalates past SIGINT and prints the hung process's Python stack."""
    code = ('import faulthandler, signal, time\n'
            'faulthandler.register(signal.SIGUSR1, all_threads=True)\n'
            'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
            'print("ready", flush=True)\n'
            'def stuck_here():\n'
            '    while True:\n'
            '        time.sleep(0.05)\n'
            'stuck_here()\n')
    proc = demo.NodeProcess('hung', [sys.executable, '-c', code], dict(os.environ), tmp_path)
    deadline = time.monotonic() + 10.0
    while 'ready' not in proc.text() and time.monotonic() < deadline:
        time.sleep(0.05)
    code_out = proc.stop(timeout=1.0)
    err = capsys.readouterr().err
    assert 'hung did not exit on SIGINT' in err
    assert 'stuck_here' in err
    assert code_out is not None and not proc.alive()


def test_thread_report_names_the_thread_that_holds_the_cpu():
    """The diagnosis of a hung node: its threads from /proc, with their CPU share."""
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [None for _ in iter(stop.is_set, True)])
    spinner.start()
    try:
        lines = demo.thread_report(os.getpid(), 0.3)
    finally:
        stop.set()
        spinner.join()
    assert len(lines) >= 2 and all(' state ' in ln and ' cpu ' in ln for ln in lines), lines
    shares = [int(ln.split(' cpu ')[1].split(' %')[0]) for ln in lines]
    assert max(shares) > 0 and lines[0].startswith(str(os.getpid()))
    assert demo.thread_report(2 ** 22 + 12345, 0.01) == [f'no threads of {2 ** 22 + 12345} (gone)']
