"""docs/experiments/elbow_feedback.py: the elbow request with feedback on the lost height.

c = 0 must give the shipped motion to the bit; c > 0 must multiply the request by
1 + c max(0, z_ref - z_e), z_ref the integral of the paper's request from the path's start.
"""
import numpy as np
import pytest
from script_loader import load_script

from predictive_ik import load_config
from predictive_ik.core import controller, make_controller
from predictive_ik.paths import path_x1, Trajectory
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.robot.static_ik import static_ik

CFG = load_config().with_ik(formulation='weighted')
KIN = default_kinematics(CFG)
T_TOT = 1.0
TICKS = 400


def _run(probe=None):
    """TICKS ticks of X1 at 1 s: the joint positions and probe(ctl, s_plan) a tick."""
    ctl = make_controller(KIN, CFG.robot, CFG.ik, CFG.solver)
    path = path_x1()
    ctl.start(Trajectory(path, T_TOT), static_ik(KIN, CFG.robot, path.start))
    q, probes = [], []
    for _ in range(TICKS):
        s_plan = ctl._s_plan.copy()        # the last plan's s_i, which scale the request
        ctl.step()
        q.append(ctl.cmd.q.copy())
        if probe is not None:
            probes.append(probe(ctl, s_plan))
    return np.array(q), probes


@pytest.fixture
def feedback():
    mod = load_script('docs/experiments/elbow_feedback.py')
    yield mod
    mod.unpatch()
    assert controller.PredictiveIK._task_terms is mod._TERMS


def test_no_gain_is_the_shipped_motion(feedback):
    q_shipped, _ = _run()
    feedback.patch(0.0)
    q_fb, _ = _run()
    np.testing.assert_array_equal(q_fb, q_shipped)


def test_the_request_grows_with_the_deficit(feedback):
    c = 5.0

    def probe(ctl, s_plan):
        deficit = max(0.0, ctl._fb_zref - float(ctl.kin.xe[0, 2]))
        speed = np.linalg.norm(ctl._xd_des[1:], axis=1) * ctl._inv_length
        return deficit, ctl._elbow_rate.copy(), speed * s_plan
    feedback.patch(c)
    _, probes = _run(probe)
    deficits = np.array([d for d, _, _ in probes])
    assert deficits.max() > 0.01            # the elbow falls behind the integrated request
    for deficit, rate, paper in probes:
        np.testing.assert_allclose(rate, paper * (1.0 + c * deficit), rtol=1e-12, atol=1e-15)


def test_bad_gain_is_refused(feedback):
    with pytest.raises(ValueError, match='gain c'):
        feedback.patch(-1.0)
