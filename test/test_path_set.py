"""The evaluation's path set config/path_set.yaml: it parses, holds its shapes, is reachable."""
import numpy as np
import pytest
from script_loader import load_script
import yaml

from predictive_ik import load_config
from predictive_ik.config import config_file
from predictive_ik.evaluation.experiment import (load_eval_path_file, PERTURBATIONS,
                                                 perturbed_case)
from predictive_ik.evaluation.pathset import path_set_file
from predictive_ik.evaluation.reachability import path_configurations
from predictive_ik.paths import load_path_file, paper_path, SplinePath
from predictive_ik.robot.kinematics import default_kinematics

#: The region of X1 and X2 the set stays in [m] (x, y, z), widened by the 5 cm perturbation.
LOW, HIGH = np.array([0.0, -0.6, 1.0]), np.array([0.6, 0.2, 1.6])
SHAPES = ('square', 'slot', 'figure8', 'helix', 'spline1', 'spline2', 'line', 'top', 'X1',
          'X2')
SAMPLES = 20


@pytest.fixture(scope='module')
def cases():
    return load_eval_path_file(path_set_file())


def _generator():
    return load_script('scripts/make_path_set.py')


def test_file_is_the_generators_output():
    assert _generator().render() == path_set_file().read_text()


@pytest.mark.parametrize('which', ['holdout', 'holdout2', 'holdout3'])
def test_holdout_files_are_the_generators_output_and_parse(which):
    """The held-out sets (never run by the tests, so never tuned on) are well formed."""
    holdout = config_file(f'path_set_{which}.yaml')
    assert _generator().render(which) == holdout.read_text()
    cases = load_eval_path_file(holdout)
    assert not set(cases) & set(SHAPES)
    for name, case in cases.items():
        assert len(case.t_tot) == 2 and case.t_tot[0] < case.t_tot[1], name
        pts = case.path.points(np.linspace(0.0, case.path.length, 200))
        assert np.all(pts >= LOW - 1e-9) and np.all(pts <= HIGH + 1e-9), name


@pytest.mark.parametrize('which, before', [('holdout2', ['holdout']),
                                           ('holdout3', ['holdout', 'holdout2'])])
def test_later_holdouts_t_tot_follows_the_speed_rule(which, before):
    """T_tot = L / v at the two mean speeds, to 0.1 s: fixed by the path, not by runs."""
    gen = _generator()
    cases = load_eval_path_file(config_file(f'path_set_{which}.yaml'))
    assert len(cases) == 10
    for other in before:
        assert not set(cases) & set(load_eval_path_file(config_file(f'path_set_{other}.yaml')))
    for name, case in cases.items():
        want = [round(case.path.length / v, 1) for v in gen.HOLDOUT2_SPEEDS]
        assert list(case.t_tot) == pytest.approx(want, abs=1e-9), name


def test_every_entry_parses_with_a_fast_and_a_slow_t_tot(cases, tmp_path):
    assert tuple(cases) == SHAPES
    # the evaluation's keys aside, it is a plain path file
    data = yaml.safe_load(path_set_file().read_text())
    for entry in data['paths']:
        assert entry.pop('perturbation', 'default') in PERTURBATIONS
    plain = tmp_path / 'plain.yaml'
    plain.write_text(yaml.safe_dump(data))
    assert [s.name for s in load_path_file(plain)] == list(SHAPES)
    for name, case in cases.items():
        assert len(case.t_tot) == 2 and case.t_tot[0] < case.t_tot[1], name
        pts = case.path.points(np.linspace(0.0, case.path.length, 200))
        assert np.all(pts >= LOW - 1e-9) and np.all(pts <= HIGH + 1e-9), name
        assert case.path.length > 0.9, name
    assert cases['X1'].path.parameters() == paper_path('X1').parameters()
    assert cases['X2'].path.parameters() == paper_path('X2').parameters()
    line = cases['line'].path
    mid = line.points(np.array([0.5 * line.length]))[0]
    np.testing.assert_allclose(mid, 0.5 * (line.start + line.end), atol=1e-9)   # straight


def test_shift_perturbation_keeps_the_shape(cases):
    sq = cases['square']
    assert sq.perturbation == 'shift'
    moved = perturbed_case(sq, 2).path
    d = moved.control_points - sq.path.control_points
    assert np.ptp(d, axis=0).max() < 1e-12 and 0.0 < np.abs(d[0]).max() <= 0.05
    assert moved.length == pytest.approx(sq.path.length, rel=1e-9)
    assert perturbed_case(sq, 2).path.parameters() == moved.parameters()   # seeded
    jittered = perturbed_case(cases['spline1'], 1).path
    assert isinstance(jittered, SplinePath)
    assert np.ptp(jittered.control_points - cases['spline1'].path.control_points,
                  axis=0).max() > 1e-3


@pytest.mark.parametrize('seed', [0, 1])
def test_every_entry_is_reachable_by_the_static_ik(cases, seed):
    """Static IK (the runs' start solver) at SAMPLES points of each path, within the limits."""
    config = load_config()
    kin = default_kinematics(config)
    robot = config.robot
    for name, case in cases.items():
        path = perturbed_case(case, seed).path
        qs = path_configurations(kin, robot, path, SAMPLES)
        pts = path.points(np.linspace(0.0, path.length, SAMPLES))
        err = np.array([np.linalg.norm(kin.tcp(q) - p) for q, p in zip(qs, pts)])
        assert err.max() < 1e-5, (name, seed, err.max())
        assert np.all(qs >= robot.q_min) and np.all(qs <= robot.q_max), (name, seed)
