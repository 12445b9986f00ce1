"""Short real runs: the ideal and MuJoCo plants, the CLI end to end, the figures."""
import json
import os

import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.errors import ConfigError, InputError
from predictive_ik.evaluation.cli import main
from predictive_ik.evaluation.experiment import (load_eval_path_file, resolve_path, run,
                                                 RunSpec)
from predictive_ik.evaluation.metrics import METRIC_KEYS
from predictive_ik.paths import paper_path

RESULT_KEYS = ('path', 't_tot', 'method', 'seed', 'plant', 'e_max', 'e_mean', 's_mean',
               'z_elb_mean', 't_solve_mean', 't_solve_p99', 't_solve_max', 'deadline_misses',
               'limit_violations', 'solver_failures', 'duration', 'file')
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'
#: A PNG with real content (axes, lines, labels) is far larger than an empty canvas.
MIN_PNG_BYTES = 10_000
MAX_PNG_BYTES = 300_000


def test_runspec_validation_and_path_resolution():
    with pytest.raises(InputError, match='method'):
        RunSpec('X1', 2.0, 'nope', 0)
    with pytest.raises(InputError, match='plant'):
        RunSpec('X1', 2.0, 'local', 0, 'gazebo')
    with pytest.raises(InputError, match='seed'):
        RunSpec('X1', 2.0, 'local', -1)
    nominal = resolve_path(RunSpec('X1', 2.0, 'local', 0))
    assert nominal.formulation == 'hierarchical'
    np.testing.assert_allclose(nominal.path.start, paper_path('X1').start)
    pert = resolve_path(RunSpec('X2', 1.6, 'local', 3))
    assert pert.formulation == 'weighted'
    np.testing.assert_allclose(pert.path.start, paper_path('X2', seed=3).start)
    assert not np.allclose(pert.path.start, paper_path('X2').start)
    assert resolve_path(RunSpec('X2', 1.6, 'local', 0, formulation='hierarchical')) \
        .formulation == 'hierarchical'
    with pytest.raises(InputError, match='formulation'):
        RunSpec('X1', 2.0, 'local', 0, formulation='mixed')


def test_path_file_with_formulation(tmp_path):
    f = tmp_path / 'paths.yaml'
    f.write_text('paths:\n'
                 '  - {name: C, kind: circle, center: [0.35, -0.3, 1.3], radius: 0.1,\n'
                 '     normal: [1, 0, 0], formulation: weighted, t_tot: [3.0]}\n'
                 '  - {name: X1, kind: circle, center: [0.35, -0.3, 1.3], radius: 0.25,\n'
                 '     normal: [1, 0, 0]}\n')
    cases = load_eval_path_file(f)
    assert cases['C'].formulation == 'weighted' and cases['C'].t_tot == (3.0,)
    assert cases['X1'].formulation == 'hierarchical'
    bad = tmp_path / 'bad.yaml'
    bad.write_text('paths:\n  - {name: C, kind: circle, center: [0, 0, 1], radius: 0.1,\n'
                   '     normal: [1, 0, 0], formulation: fancy}\n')
    with pytest.raises(ConfigError, match='formulation'):
        load_eval_path_file(bad)


def test_ideal_run_on_the_path_within_limits():
    res = run(RunSpec('X1', 4.0, 'predictive-p3', 0, 'ideal', t_max=0.3))
    m = res.metrics
    assert set(METRIC_KEYS) <= set(m)
    assert m['ticks'] == 300 and m['completed'] is False
    assert m['e_max'] < 1e-5                    # slow start of a feasible path
    assert m['s_mean'] > 0.99
    assert m['limit_violations'] == 0 and m['solver_failures'] == 0
    assert 1.0 < m['z_elb_mean'] < 2.5
    # the executed TCP is x(q_ref) and starts at the path's first point
    assert np.linalg.norm(res.log['tcp'][0] - paper_path('X1').start) < 1e-4


def test_mujoco_run_tracks_within_limits():
    res = run(RunSpec('X1', 2.0, 'local', 0, 'mujoco', t_max=0.3))
    log, m = res.log, res.metrics
    assert log['tau'].shape == (300, 9) and log['q_meas'].shape == (300, 9)
    assert np.all(np.abs(log['tau']) <= log['tau_max'] + 1e-9)
    assert m['limit_violations'] == 0
    # the measured robot lags the reference but stays close to the path at this speed
    assert 0.0 < m['e_max'] < 5e-3
    assert np.max(np.abs(log['q_meas'] - log['q'])) < 0.05
    fb = run(RunSpec('X1', 2.0, 'local', 0, 'mujoco', t_max=0.3, clik_feedback='measured'))
    assert fb.metrics['limit_violations'] == 0
    assert not np.allclose(fb.log['q'], log['q'])   # the CLIK saw the measured TCP


def test_a_run_ends_settle_after_rest_and_finishes():
    """end='done' (default): the log stops settle after the first tick at rest after T_tot."""
    from predictive_ik.evaluation.metrics import rest_tick
    from predictive_ik.evaluation.pathset import path_set_file
    res = run(RunSpec('line', 2.0, 'local', 0, path_file=str(path_set_file()), settle=0.1))
    log, m = res.log, res.metrics
    k_rest = rest_tick(log['sigma'], log['qd'], 2.0)
    assert m['finished'] is True and k_rest is not None
    assert m['ticks'] == k_rest + 1 + 100                 # rest, then 0.1 s of settling
    assert m['t_finish'] == pytest.approx(log['t'][k_rest])
    assert m['t_finish'] >= m['duration'] >= 2.0
    assert m['e_max'] >= m['e_max_paper'] and m['limit_violations'] == 0
    cut = run(RunSpec('line', 2.0, 'local', 0, path_file=str(path_set_file()), end='task',
                      settle=0.0))
    assert cut.metrics['finished'] is False and cut.metrics['completed'] is True


def test_mujoco_run_rows_are_one_instant():
    """Row k of a MuJoCo run: tcp[k] and elbow_z[k] are FK(q_meas[k]) (issue 13: was k - 1)."""
    from predictive_ik.robot.kinematics import default_kinematics
    res = run(RunSpec('X1', 0.5, 'local', 0, 'mujoco', t_max=0.1))
    log = res.log
    kin = default_kinematics(load_config())
    fk = np.array([kin.tcp(q) for q in log['q_meas']])
    elbow = np.array([kin.elbow(q)[2] for q in log['q_meas']])
    assert np.max(np.abs(log['tcp'] - fk)) < 1e-9
    assert np.max(np.abs(log['elbow_z'] - elbow)) < 1e-9
    # the robot moves enough in a tick for a one-row offset to be seen
    assert np.max(np.abs(log['tcp'][1:] - fk[:-1])) > 1e-5


def _check_results(out, n_runs):
    records = json.loads((out / 'results.json').read_text())
    assert len(records) == n_runs
    for r in records:
        assert set(RESULT_KEYS) <= set(r), set(RESULT_KEYS) - set(r)
        assert 'error' not in r
        with np.load(out / r['file']) as z:
            for key in ('t', 'q', 'qd', 'qdd', 's', 'sigma', 'tcp', 'tcp_des', 'elbow_z',
                        'solve_time'):
                assert key in z.files
            assert z['q'].shape[0] == r['ticks']
            assert ('tau' in z.files) == (r['plant'] == 'mujoco')
    return records


def test_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / 'ev'
    rc = main(['--seeds', '0', '--paths', 'X1', '--ttot', '4', '--methods', 'local',
               'predictive-p3', '--t-max', '0.3', '--jobs', '2', '--out', str(out)])
    assert rc == 0
    records = _check_results(out, 2)
    assert {r['method'] for r in records} == {'local', 'predictive-p3'}
    assert all(r['seed'] == 0 and r['t_tot'] == 4.0 for r in records)
    md = (out / 'table.md').read_text()
    row = [ln for ln in md.splitlines() if ln.startswith('| 4 |')][0]
    assert '(2.56e-05)' in row and '(2.40e-05)' in row     # paper e_max local, p = 3
    assert row.count('(') >= 8 and 'n/a (' not in row.split('|')[2]
    assert 'Table III' in md and 'Table II:' not in md
    err = capsys.readouterr().err
    assert '2/2 runs' in err and 'predictive-ik-eval: 2 runs (0 errors' in err


def test_cli_rejects_bad_path(tmp_path, capsys):
    assert main(['--paths', 'X9', '--seeds', '0', '--out', str(tmp_path)]) == 2
    assert 'X9' in capsys.readouterr().err


def test_figures_from_short_runs(tmp_path):
    out = tmp_path / 'fig'
    rc = main(['--seeds', '0', '--paths', 'X1', '--ttot', '2', '--methods', 'local',
               'predictive-p3', 'predictive-p3-r3', '--t-max', '0.4', '--jobs', '1',
               '--out', str(out), '--quiet'])
    assert rc == 0
    for name in ('fig2_X1_T2_ideal.png', 'fig3_X1_T2_ideal.png', 'fig4_X1_T2_ideal.png',
                 'scaling_X1_T2_ideal.png'):
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC, name
        assert MIN_PNG_BYTES < len(data) < MAX_PNG_BYTES, (name, len(data))
    assert not (out / 'fig2_X1_T0.5_ideal.png').exists()   # no run: no figure
    assert 'r = 3' in (out / 'table.md').read_text()
    # report-only redraws from results.json
    (out / 'fig3_X1_T2_ideal.png').unlink()
    assert main(['--report-only', '--out', str(out), '--quiet']) == 0
    assert (out / 'fig3_X1_T2_ideal.png').stat().st_size > MIN_PNG_BYTES


def test_table2_mode_on_the_mujoco_plant(tmp_path):
    out = tmp_path / 't2'
    rc = main(['--table2', '--t-max', '0.15', '--jobs', '2', '--out', str(out),
               '--no-figures', '--quiet'])
    assert rc == 0
    records = _check_results(out, 8)
    assert all(r['plant'] == 'mujoco' and r['seed'] == 0 for r in records)
    assert all(r['limit_violations'] == 0 for r in records)
    md = (out / 'table.md').read_text()
    for label, paper in (('2a', '(1.66e-02)'), ('2b', '(1.01e-01)'), ('2c', '(3.09e-02)'),
                         ('2d', '(1.53e-01)')):
        row = [ln for ln in md.splitlines() if ln.startswith(f'| {label} |')][0]
        assert paper in row and 'n/a (' not in row


def test_table3_mode_times_one_run_at_a_time(tmp_path, capsys):
    out = tmp_path / 't3'
    rc = main(['--table3', '--seeds', '0', '--ttot', '4', '--t-max', '0.2', '--jobs', '2',
               '--out', str(out), '--quiet'])
    assert rc == 0
    records = _check_results(out, 3)
    assert {r['method'] for r in records} == {'local', 'predictive-p3', 'predictive-p5'}
    assert all(r['path'] == 'X1' and r['plant'] == 'ideal' for r in records)
    assert all(r['timing'].endswith(', 1 job, paced at T') for r in records)   # not 2 jobs
    assert all(r['wall_time'] >= (r['ticks'] - 1) * 1e-3 for r in records)    # a tick a period
    md = (out / 'table.md').read_text()
    row = [ln for ln in md.splitlines() if ln.startswith('| p = 5 |')][0]
    assert '(2.30e-03)' in row and row.rstrip(' |').endswith('paced at T')   # paper's t_max
    assert not list(out.glob('*.png'))
    err = capsys.readouterr().err
    assert os.sched_getscheduler(0) != os.SCHED_OTHER or 'normal priority' in err


@pytest.mark.parametrize('method, e_bound', [('predictive-p3', 1e-3), ('predictive-p5', 1e-3)])
def test_mujoco_x1_2s_predictive_keeps_the_path(method, e_bound):
    """Issue 5: X1 at 2 s on the MuJoCo plant, errors include the tracking error.

    Measured (nominal path, hierarchical, the torque rows of ik.torque_limits): p = 3
    5.29e-4 m, p = 5 P5MEASURED m (paper, p = 3: 8.69e-4). Without the rows 2.49e-3 / 1.47e-3 m:
    planar_1 saturated at its torque limit (docs/motion_quality.md).
    """
    res = run(RunSpec('X1', 2.0, method, 0, 'mujoco'))
    log, m = res.log, res.metrics
    assert m['e_max'] <= e_bound, m['e_max']
    assert m['limit_violations'] == 0
    q_max = np.asarray(load_config().robot.q_max)
    assert np.all(np.abs(log['q_meas']) <= q_max)
    assert np.all(np.abs(log['tau']) <= log['tau_max'] + 1e-9)
    assert log['sigma'][-1] >= 2.0                   # the path was finished
    # ik.torque_limits (shipped): the reference never asks more than the URDF's torque (the
    # inverse dynamics of each move from the state it starts at); without the rows it asked
    # planar_1 for 1.13 / 1.09 times its 800 N m on 51 / 50 ticks, and the torque loop
    # clamped it on 55 / 54 (e_max 2.49e-3 / 1.47e-3 m). With them the loop's feedback still
    # saturates planar_1 now and then (p = 3: 21 ticks, measured)
    assert m['torque_demand'] <= 1.0 + 1e-6 and m['torque_over_ticks'] == 0
    assert m['torque_saturated_ticks'] <= 60, m['torque_saturated_ticks']
