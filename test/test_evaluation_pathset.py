"""Issue 13's acceptance driver: the runs it builds, its verdict, one short run end to end."""
import pytest
from script_loader import load_script

from predictive_ik.evaluation.pathset import (failed_levels, line, pathset_specs, report,
                                              select_cases, Selection, verdict)


def _rec(method='shipped', e_max=1e-4, chatter=0.001, finished=True, t_tot=1.2, seed=0,
         formulation='weighted', **kw):
    rec = {'path': 'square', 't_tot': t_tot, 'method': method, 'seed': seed, 'plant': 'ideal',
           'formulation': formulation, 'finished': finished, 's_mean': 0.8, 'e_max': e_max,
           'e_max_paper': e_max / 2, 'chatter': chatter, 'jerk_rms': 100.0, 'z_elb_mean': 1.3,
           'limit_violations': 0, 'solver_failures': 0, 'statuses': {'daqp:1': 10},
           'wall_time': 1.0}
    rec.update(kw)
    return rec


def test_verdict_names_each_failed_criterion():
    local = _rec('local', e_max=3e-2)
    assert verdict(_rec(), local, 4.0) == []
    assert verdict(_rec(finished=False), local, 4.0) == ['finish']
    assert verdict(_rec(limit_violations=3), local, 4.0) == ['limits']
    assert verdict(_rec(chatter=0.0051), local, 4.0) == ['chatter']
    assert verdict(_rec(chatter=0.005), local, 4.0) == []              # <= 0.5 % passes
    assert verdict(_rec(e_max=1.01e-2), local, 4.0) == ['vs local']    # > 3e-2 / 3
    # the local method at or below 1e-4 m: no ratio asked
    assert verdict(_rec(e_max=5e-4), _rec('local', e_max=1e-4), None) == []
    # the slow T_tot: e_max <= 1e-3 m
    assert verdict(_rec(e_max=1.1e-3, t_tot=4.0), _rec('local', e_max=1.0), 4.0) == ['slow']
    assert verdict(_rec(e_max=1.1e-3, t_tot=1.2), _rec('local', e_max=1.0), 4.0) == []
    assert verdict({'error': 'boom'}, None, None) == ['error']


def test_failed_levels_count_only_hierarchy_levels():
    rec = _rec(statuses={'ok': 5, 'smoothing:daqp:-1': 7, 'secondary:daqp:4': 2, 'daqp:1': 9})
    assert failed_levels(rec) == 9
    assert failed_levels(_rec()) == 0


def test_specs_cover_paths_t_tot_seeds_formulations_and_local(tmp_path):
    from predictive_ik.evaluation.pathset import path_set_file
    sel = Selection(paths=('square', 'X1'), n_perturbed=2)
    specs = pathset_specs(path_set_file(), sel, ik_overrides=(('smoothing', 2.0),))
    # 2 paths x 2 T_tot x 3 seeds x (2 formulations + local)
    assert len(specs) == 2 * 2 * 3 * 3
    assert {s.seed for s in specs} == {0, 1, 2}
    assert {(s.method, s.formulation) for s in specs} == {
        ('shipped', 'hierarchical'), ('shipped', 'weighted'), ('local', None)}
    assert all(s.ik_overrides == (('smoothing', 2.0),) for s in specs)
    assert len({s.run_id for s in specs}) == len(specs)        # one npz per run
    with pytest.raises(ValueError, match='nope'):
        select_cases(path_set_file(), ['nope'])


def test_report_lines_and_counts():
    from predictive_ik.evaluation.pathset import path_set_file
    cases = select_cases(path_set_file(), ['square'])
    recs = [_rec(), _rec(formulation='hierarchical', chatter=0.2),
            _rec('local', e_max=3e-2, formulation='hierarchical')]
    lines, n, ok = report(recs, cases)
    assert (n, ok) == (2, 1)
    assert any(ln.endswith('PASS') and 'shipped/weighted' in ln for ln in lines)
    assert any(ln.endswith('FAIL chatter') and 'shipped/hierarchical' in ln for ln in lines)
    assert '20.00' in line(recs[1], ['chatter'])                # chatter in percent


def test_script_end_to_end(tmp_path, capsys):
    mod = load_script('scripts/evaluate_pathset.py')
    out = tmp_path / 'ps'
    rc = mod.main(['--paths', 'line', '--ttot', '2', '--formulations', 'weighted',
                   '--t-max', '0.2', '--out', str(out), '--ik', 'clik_gain=150'])
    assert rc == 1                                   # cut at 0.2 s: not finished
    text = (out / 'pathset.txt').read_text()
    assert 'shipped/weighted' in text and 'FAIL finish' in text and '\nline ' in text
    assert '0/1 predictive runs pass' in text
    assert 'Whole run' in (out / 'table.md').read_text()
    assert mod.main(['--paths', 'nope', '--out', str(out)]) == 2
    assert mod.main(['--ik', 'no_field=1', '--out', str(out)]) == 2
    capsys.readouterr()
