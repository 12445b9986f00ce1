"""Where the preview aims against where the plan arrives: sigma_i of (19) against the plan's.

The plan's nominal time at tau_i is sigma0 + sum_j s_j (tau_j - tau_{j-1}) (the scalings it
solved for); the preview is sigma0 + tau_i ((19), tested here at r = 2), sigma0 + s tau_i (the
scaled preview, r = 3) or, shipped at r = 2, sigma0 + s^a_i tau_i (blended, the last test).
Measured (weighted, p = 3, the ticks with sigma < T_tot): spline1 at 4 s
(s_mean 1.000) 1.2e-4 s at most; X1 at 2 s with r = 3 1.1e-2 s at most, 4.4e-3 s mean; X1 at
0.5 s with r = 2 (s_mean 0.23) 9.2e-2 s at most: (19) aims where the plan would be at s = 1,
which is only right when s is near 1 (docs/motion_quality.md).
"""
import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.config import config_file
from predictive_ik.core import make_controller
from predictive_ik.evaluation.experiment import load_eval_path_file
from predictive_ik.paths import path_x1, Trajectory
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.robot.static_ik import static_ik

CFG = load_config()


def _preview_gaps(path, t_tot, order, preview='nominal', per_instant=False):
    """Per tick (sigma < T_tot): |preview - the plan's arrival| [s], largest or per instant."""
    kin = default_kinematics(CFG)
    cfg = CFG.with_ik(order=order, formulation='weighted', preview=preview)
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    ctl.start(Trajectory(path, t_tot), static_ik(kin, cfg.robot, path.start))
    dtau = np.diff(np.concatenate([[0.0], ctl.horizon.tau]))
    gaps = []
    for _ in range(int(1500 * t_tot)):
        ctl.step()
        if ctl.cmd.sigma >= t_tot:
            break
        plan = ctl._sig_all[0] + np.cumsum(ctl.x[ctl.qp.nu:] * dtau)
        gap = np.abs(ctl._sig_all[1:] - plan)
        gaps.append(gap if per_instant else gap.max())
    return np.array(gaps)


@pytest.mark.parametrize('name, t_tot, order, worst, mean', [
    ('spline1', 4.0, 2, 2.5e-3, 3e-4),   # s ~ 1: (19) is where the plan arrives (measured
    #                                      1.7e-3 / 1.9e-4 s; 1.2e-4 s at most before w4 damped
    #                                      the change of the plan's s, stop 25)
    ('X1', 2.0, 3, 2e-2, 6e-3),          # the scaled preview of r = 3
])
def test_preview_is_where_the_plan_arrives(name, t_tot, order, worst, mean):
    path = path_x1() if name == 'X1' else load_eval_path_file(
        config_file('path_set.yaml'))[name].path
    gaps = _preview_gaps(path, t_tot, order)
    assert gaps.size > 100
    assert gaps.max() <= worst and gaps.mean() <= mean, (gaps.max(), gaps.mean())


def test_nominal_preview_runs_ahead_of_a_slowed_plan():
    """X1 at 0.5 s, r = 2: s near 0.2, and (19) aims up to (1 - s) tau_p ahead of the plan."""
    gaps = _preview_gaps(path_x1(), 0.5, 2)
    assert gaps.mean() > 0.05


def test_blended_preview_aims_where_the_plan_goes_and_keeps_the_look_ahead():
    """X1 at 0.5 s, r = 2: the shipped preview's first instants are near the plan's arrival.

    Measured (mean gap per instant [s], instants at 1 / 7 / 26 / 57 / 100 ms): nominal (19)
    0.0008 / 0.0057 / 0.0215 / 0.0497 / 0.089; blended (a_i = 1 - tau_i / 15 ms, 0 from 15 ms
    on) 0.00002 / 0.0015 / 0.0217 / 0.0498 / 0.089: the later instants look as far as (19).
    """
    nominal = _preview_gaps(path_x1(), 0.5, 2, per_instant=True).mean(axis=0)
    blended = _preview_gaps(path_x1(), 0.5, 2, 'blended', per_instant=True).mean(axis=0)
    assert np.all(blended[:2] < 0.3 * nominal[:2]), (blended, nominal)
    np.testing.assert_allclose(blended[2:], nominal[2:], rtol=0.05)


def test_blended_exponents_are_those_of_the_15_ms_window_at_any_k():
    """a_i = max(0, 1 - tau_i / 15 ms) at p = 5 whatever K; the local method keeps (19)."""
    kin = default_kinematics(CFG)
    for gain in (100.0, 200.0, 400.0):
        cfg = CFG.with_ik(preview='blended', clik_gain=gain)
        ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
        np.testing.assert_allclose(ctl._blend, [1 - 1 / 15, 1 - 7.1875 / 15, 0, 0, 0],
                                   atol=1e-12)
    local = make_controller(kin, cfg.robot, cfg.with_ik(method='local').ik, cfg.solver)
    assert local._blend is None
