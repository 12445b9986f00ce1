"""The secondary tasks other than the elbow's act while the path runs and end with it.

X1 at 1 s (seed 1, ideal plant), both formulations, against ``secondary_task: none``:
- ``joint_range`` brings the joints nearer mid-range (the mean of sum_j ((q_j - q_mid,j) /
  half range_j)^2 over the paper's window: measured 0.458 / 0.459 against 0.545 / 0.494,
  weighted / hierarchical) and comes to rest after the path (it used to pull on for ever);
- ``minimum_norm`` keeps the timing law (it used to crawl, s_mean 0.023 against 0.347) and
  comes to rest.
Every tick within the limits.
"""
import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.evaluation.experiment import run, RunSpec

T_TOT = 1.0


def _run(formulation, secondary):
    return run(RunSpec('X1', T_TOT, 'shipped', 1, formulation=formulation,
                       ik_overrides=(('secondary_task', secondary),)))


def _range_measure(r, q_min, q_max):
    mid, half = 0.5 * (q_max + q_min), 0.5 * (q_max - q_min)
    win = r.log['sigma'] < T_TOT
    return float(np.mean(np.sum(((r.log['q'][win] - mid) / half) ** 2, axis=1)))


@pytest.fixture(scope='module', params=['weighted', 'hierarchical'])
def runs(request):
    return {st: _run(request.param, st) for st in ('none', 'joint_range', 'minimum_norm')}


def test_every_secondary_task_finishes_within_the_limits(runs):
    for name, r in runs.items():
        assert r.metrics['finished'], name
        assert r.metrics['limit_violations'] == 0, name
        assert r.metrics['solver_failures'] == 0, name
        assert r.metrics['e_max'] < 5e-4, name


def test_joint_range_pulls_to_mid_range(runs):
    cfg = load_config()
    q_min, q_max = np.asarray(cfg.robot.q_min), np.asarray(cfg.robot.q_max)
    assert _range_measure(runs['joint_range'], q_min, q_max) < \
        _range_measure(runs['none'], q_min, q_max) - 0.02


def test_minimum_norm_keeps_the_timing_law(runs):
    assert runs['minimum_norm'].metrics['s_mean'] > runs['none'].metrics['s_mean'] - 0.02
