"""The preview experiments of docs/experiments: they patch the core, so they must track it.

``preview_rate.py`` previews at sigma0 + s^a_i tau_i: a = 1 must give the scaled preview's
motion to the bit, a = 0 that of (19), window:0.015 the shipped blended preview's, and the other
rates the previews the formula says.
``linearised_preview.py`` patches ``PredictiveQP.update``; it broke silently when that
signature grew (stop 29), so a few ticks of it run here.
"""
import numpy as np
import pytest
from script_loader import load_script

from predictive_ik import load_config
from predictive_ik.core import controller, make_controller
from predictive_ik.core.formulation import PredictiveQP
from predictive_ik.paths import path_x1, Trajectory
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.robot.static_ik import static_ik

CFG = load_config()
KIN = default_kinematics(CFG)
T_TOT = 0.5            # X1 at 0.5 s: s falls to about 0.1, where the previews differ most
TICKS = 300


def _run(preview=None, probe=None):
    """TICKS ticks of X1 (weighted; ik.preview shipped or given): q, s and probe(ctl) a tick."""
    cfg = CFG.with_ik(formulation='weighted', preview=preview or CFG.ik.preview)
    ctl = make_controller(KIN, cfg.robot, cfg.ik, cfg.solver)
    path = path_x1()
    ctl.start(Trajectory(path, T_TOT), static_ik(KIN, cfg.robot, path.start))
    q, s, probes = [], [], []
    for _ in range(TICKS):
        s_before = ctl.cmd.s
        ctl.step()
        q.append(ctl.cmd.q.copy())
        s.append(ctl.cmd.s)
        if probe is not None:
            probes.append(probe(ctl, s_before))
    return np.array(q), np.array(s), probes


@pytest.fixture
def preview_rate():
    mod = load_script('docs/experiments/preview_rate.py')
    yield mod
    mod.unpatch()
    assert controller.PredictiveIK.__init__ is mod._INIT


def test_rate_one_is_the_scaled_preview(preview_rate):
    q_scaled, s_scaled, _ = _run('scaled')
    preview_rate.patch(1.0)
    q_rate, s_rate, _ = _run()
    np.testing.assert_array_equal(q_rate, q_scaled)
    np.testing.assert_array_equal(s_rate, s_scaled)
    preview_rate.unpatch()
    assert np.abs(_run()[0] - q_scaled).max() > 1e-6     # and it is not the shipped motion


def test_rate_zero_is_the_papers_preview(preview_rate):
    q_nominal, s_nominal, _ = _run('nominal')
    preview_rate.patch(0.0)
    q_rate, _, _ = _run()                   # the shipped (blended) configuration, patched
    np.testing.assert_array_equal(q_rate, q_nominal)
    assert s_nominal.min() < 0.5            # the case slows down: the previews differ
    preview_rate.unpatch()
    assert np.abs(_run()[0] - q_nominal).max() > 1e-6


def test_half_rate_previews_at_the_square_root(preview_rate):
    preview_rate.patch(0.5)

    def gap(ctl, s_before):
        rate = np.sqrt(max(s_before, controller.PREVIEW_MIN_S))
        return np.abs(ctl._sig_all[1:] - ctl._sig_all[0] - rate * ctl.horizon.tau).max()

    _, s, gaps = _run(probe=gap)
    assert max(gaps) < 1e-12
    assert s.min() < 0.6


def test_linear_rates_run_from_the_plan_to_19(preview_rate):
    preview_rate.patch('linear')

    def gap(ctl, s_before):
        tau = ctl.horizon.tau
        rate = max(s_before, controller.PREVIEW_MIN_S) ** (1.0 - tau / tau[-1])
        return np.abs(ctl._sig_all[1:] - ctl._sig_all[0] - rate * tau).max(), rate

    _, s, probes = _run(probe=gap)
    assert max(g for g, _ in probes) < 1e-12
    slowest = min(probes, key=lambda p: p[1][0])[1]
    assert slowest[0] < 0.5 and slowest[-1] == 1.0     # the plan's own rate, then (19)'s


def test_the_window_of_15_ms_is_the_blended_preview(preview_rate):
    q_blended, s_blended, _ = _run('blended')
    preview_rate.patch(f'window:{controller.PREVIEW_WINDOW!r}')
    q_rate, s_rate, _ = _run('nominal')
    np.testing.assert_array_equal(q_rate, q_blended)
    np.testing.assert_array_equal(s_rate, s_blended)


def test_rate_out_of_range_is_refused(preview_rate):
    with pytest.raises(ValueError, match='1.5'):
        preview_rate.patch(1.5)
    with pytest.raises(ValueError, match='window:-1'):
        preview_rate.patch('window:-1')


def test_linearised_preview_runs_on_the_core():
    mod = load_script('docs/experiments/linearised_preview.py')
    controller.PredictiveIK._task_terms = mod._linearised_task_terms
    PredictiveQP.update = mod._linearised_update
    try:
        q, s, _ = _run()
    finally:
        controller.PredictiveIK._task_terms = mod._TASK_TERMS
        PredictiveQP.update = mod._UPDATE
    assert np.all(np.isfinite(q)) and s[-1] > 0.0
