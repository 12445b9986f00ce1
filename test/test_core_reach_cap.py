"""The caps on s_i from the bends ahead (REACH_CAP, core/controller.py).

The bend of instant i's interval allows s <= sqrt(a_i / |x''_n|): |x''_n| is the path's
largest normal acceleration on that interval of the preview (SampledTrajectory.normal_peaks,
a range-maximum table over the knots), a_i the TCP acceleration along it that the
pseudo-inverse move gives within the joints' bounds (kernels.pinv_reach); the caps are then
braked back from the later instants (kernels.reach_caps). Checked against brute force, then
on a case of the path set whose bends are shorter than the instants' spacing.
"""
import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.config import config_file
from predictive_ik.core import controller, kernels, make_controller, run_closed_loop
from predictive_ik.evaluation.experiment import load_eval_path_file
from predictive_ik.paths import distance_to_path, path_x1, SplinePath, Trajectory
from predictive_ik.paths.sampled import SampledTrajectory
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.robot.static_ik import static_ik

CFG = load_config()
RNG = np.random.default_rng(7)


def _normals(tr):
    """Brute force: the knots' normal accelerations x'' - (x'' . x') x' / |x'|^2."""
    _, xd, xdd = tr.exact.sample(np.arange(tr.intervals + 1) * tr.h)
    speed2 = np.sum(xd * xd, axis=1)
    along = np.sum(xdd * xd, axis=1) / np.where(speed2 > 0.0, speed2, 1.0)
    normal = xdd - along[:, None] * xd
    normal[speed2 <= 0.0] = 0.0
    return normal


@pytest.mark.parametrize('trajectory', [
    Trajectory(path_x1(), 1.0),
    Trajectory(SplinePath(RNG.uniform(-0.3, 0.3, (9, 3))), 2.3),
])
def test_normal_peaks_are_the_largest_on_each_interval(trajectory):
    tr = SampledTrajectory(trajectory)
    normal = _normals(tr)
    mag = np.linalg.norm(normal, axis=1)
    sigmas = np.sort(RNG.uniform(-0.1, trajectory.duration + 0.1, 41))
    sigmas[5] = sigmas[6]                      # an empty interval
    out = np.zeros((40, 3))
    tr.normal_peaks(sigmas, out)
    for i in range(40):
        j0 = int(np.floor(np.clip(sigmas[i] / tr.h, 0, tr.intervals)))
        j1 = int(np.ceil(np.clip(sigmas[i + 1] / tr.h, 0, tr.intervals)))
        best = j0 + int(np.argmax(mag[j0:j1 + 1]))
        np.testing.assert_allclose(out[i], normal[best], rtol=0, atol=1e-12)


def test_a_circle_bends_by_v2_over_r():
    """X1 (R = 0.25 m): the largest |x''_n| over the whole path is v_max^2 / R."""
    traj = Trajectory(path_x1(), 1.0)
    tr = SampledTrajectory(traj)
    out = np.zeros((1, 3))
    tr.normal_peaks(np.array([0.0, 1.0]), out)
    v_max = traj.length * traj.timing.max_deta
    assert np.linalg.norm(out[0]) == pytest.approx(v_max ** 2 / 0.25, rel=1e-6)


def _reach(J, v, qdd_max):
    """Return the TCP acceleration along v of the pseudo-inverse move at the bounds."""
    w = np.linalg.pinv(J[:3]) @ (v / np.linalg.norm(v))
    return np.min(qdd_max / np.abs(w))


@pytest.mark.parametrize('s_now', [1.0, 0.6, 0.2])
def test_reach_caps_against_brute_force(s_now):
    p, n = 5, 9
    J = RNG.normal(size=(p, 6, n))
    a_n = RNG.normal(size=(p, 3)) * np.array([[1.0], [30.0], [300.0], [0.0], [60.0]])
    xd = RNG.normal(size=(p, 3))
    tau = np.array([0.001, 0.00719, 0.02575, 0.05669, 0.1])
    qdd_max = RNG.uniform(5.0, 15.0, n)
    caps, brake = np.zeros(p), np.zeros(p)
    kernels.reach_caps(J, a_n, xd, tau, s_now, qdd_max, brake, caps)
    c, b = np.ones(p), np.zeros(p)
    for i in range(p):
        b[i] = _reach(J[i], xd[i], qdd_max) / np.linalg.norm(xd[i])
        norm = np.linalg.norm(a_n[i])
        if norm > 0.0:
            reach = _reach(J[i], a_n[i], qdd_max)
            c[i] = min(1.0, np.sqrt(reach / norm))
            b[i] *= max(0.0, 1.0 - s_now ** 2 * norm / reach)
    for i in range(p - 2, -1, -1):        # the bends ahead, braked back
        c[i] = min(c[i], c[i + 1] + b[i] * (tau[i + 1] - tau[i]))
    want = np.minimum(1.0, np.maximum(c, s_now - b * tau))
    np.testing.assert_allclose(caps, want, rtol=1e-9)
    assert np.any(want < 1.0)                         # a bend binds
    assert s_now < 1.0 or np.any(c < want)           # and at s = 1 the floor acts


@pytest.mark.parametrize('formulation', ['weighted', 'hierarchical'])
def test_the_caps_bound_every_planned_s(formulation):
    """On X1 at 1 s every planned s_i stays within its cap, and some cap binds."""
    cfg = CFG.with_ik(formulation=formulation)
    kin = default_kinematics(cfg)
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    path = path_x1()
    ctl.start(Trajectory(path, 1.0), static_ik(kin, cfg.robot, path.start))
    lowest = 1.0
    for _ in range(600):
        ctl.step()
        assert np.all(ctl._s_plan <= ctl._s_reach + 1e-6)
        lowest = min(lowest, float(ctl._s_reach.min()))
    assert lowest < 0.9


def test_the_local_method_has_no_cap():
    cfg = CFG.with_ik(method='local')
    ctl = make_controller(default_kinematics(cfg), cfg.robot, cfg.ik, cfg.solver)
    assert ctl._caps is None


@pytest.mark.parametrize('formulation, without', [('weighted', 3.4e-4),
                                                  ('hierarchical', 5.7e-5)])
def test_a_slow_path_slows_for_its_crests_in_time(formulation, without, monkeypatch):
    """X2 at 4 s (the path set's slow X2): the crests are shorter than the instants' spacing.

    Measured, nominal path: e_max 9.7e-5 / 2.6e-5 m (weighted / hierarchical) with the caps,
    3.4e-4 / 5.7e-5 m without (s_1 = 1 until the crest reached the first instants).
    """
    cfg = CFG.with_ik(formulation=formulation)
    kin = default_kinematics(cfg)
    path = load_eval_path_file(config_file('path_set.yaml'))['X2'].path
    q0 = static_ik(kin, cfg.robot, path.start)

    def e_max():
        ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
        log = run_closed_loop(ctl, Trajectory(path, 4.0), q0, t_max=10.0)
        assert ctl.done
        return distance_to_path(path, log.tcp).max()

    capped = e_max()
    monkeypatch.setattr(controller, 'REACH_CAP', False)
    uncapped = e_max()
    assert uncapped == pytest.approx(without, rel=0.1)
    assert capped < 0.5 * uncapped
