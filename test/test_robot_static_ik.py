"""Static IK: elbow-up starts of X1 / X2 and reachability along the (perturbed) paths."""
import numpy as np
import pytest

from predictive_ik.config import load_config
from predictive_ik.errors import InputError, UnreachableError
from predictive_ik.robot import default_kinematics, static_ik
from predictive_ik.robot.static_ik import DEFAULT_MARGIN, DEFAULT_TOL

CONFIG = load_config()
ROBOT = CONFIG.robot
N_POINTS = 50
PERTURBATION = 0.05          # paper: each path parameter +- 0.05 m
N_PERTURBED = 3              # perturbed paths per reference path in the sweep
ELBOW_UP = (1.08, 1.2)       # elbow-up start heights [m] (docs/robot.md: 1.11-1.17 m)
IIWA_4 = 5                   # index of iiwa_4 (the elbow joint) in q
BENT = 0.4                   # |iiwa_4| at the starts, away from the straight arm [rad]

# Paper section IV. X1: circle in the plane x = 0.35 (centre, radius); X2: z = z0 + a sin(4 pi
# - 8 pi x) in the plane y = 0.1, x from 0.5 to 0.
X1 = {'cx': 0.35, 'cy': -0.3, 'cz': 1.3, 'radius': 0.25}
X2 = {'y': 0.1, 'z0': 1.2, 'amplitude': 0.2, 'x_start': 0.5, 'x_end': 0.0}


def circle_points(cx, cy, cz, radius, n=N_POINTS):
    angle = np.linspace(0.0, 2.0 * np.pi, n)
    return np.column_stack([np.full(n, cx), cy + radius * np.cos(angle),
                            cz + radius * np.sin(angle)])


def sine_points(y, z0, amplitude, x_start, x_end, n=N_POINTS):
    s = np.linspace(0.0, 1.0, n)
    x = x_start + s * (x_end - x_start)
    # Perturbing the end points keeps the nominal phase: the sine is taken along s.
    return np.column_stack([x, np.full(n, y),
                            z0 + amplitude * np.sin(4 * np.pi - 8 * np.pi * (0.5 - 0.5 * s))])


def perturbed(params, rng):
    return {k: v + rng.uniform(-PERTURBATION, PERTURBATION) for k, v in params.items()}


def corners(params):
    """All parameters at +0.05 and at -0.05 m."""
    return [{k: v + sign * PERTURBATION for k, v in params.items()} for sign in (1.0, -1.0)]


@pytest.fixture(scope='module')
def kin():
    return default_kinematics(CONFIG)


def _assert_solution(kin, q, target):
    lower = ROBOT.q_min + DEFAULT_MARGIN * (ROBOT.q_max - ROBOT.q_min)
    upper = ROBOT.q_max - DEFAULT_MARGIN * (ROBOT.q_max - ROBOT.q_min)
    assert np.all(q >= lower - 1e-12) and np.all(q <= upper + 1e-12), q
    assert np.linalg.norm(kin.tcp(q) - target) <= DEFAULT_TOL


def test_sine_sampler_is_the_papers_x2():
    pts = sine_points(**X2)
    np.testing.assert_allclose(pts[0], [0.5, 0.1, 1.2], atol=1e-12)
    np.testing.assert_allclose(pts[-1], [0.0, 0.1, 1.2], atol=1e-12)
    x = pts[:, 0]
    np.testing.assert_allclose(pts[:, 2], 1.2 + 0.2 * np.sin(4 * np.pi - 8 * np.pi * x),
                               atol=1e-12)
    np.testing.assert_allclose(circle_points(**X1)[0], [0.35, -0.05, 1.3], atol=1e-12)


@pytest.mark.parametrize('path', ['X1', 'X2'])
def test_elbow_up_starts_of_nominal_and_perturbed_paths(kin, path):
    sampler, params = (circle_points, X1) if path == 'X1' else (sine_points, X2)
    rng = np.random.default_rng(11)
    variants = [params] + corners(params) + [perturbed(params, rng) for _ in range(4)]
    heights = []
    for p in variants:
        target = sampler(**p, n=2)[0]
        q = static_ik(kin, ROBOT, target)
        _assert_solution(kin, q, target)
        heights.append(kin.elbow(q)[2])
        assert abs(q[IIWA_4]) >= BENT, q          # measured 0.56-0.63 rad
    assert ELBOW_UP[0] <= min(heights) and max(heights) <= ELBOW_UP[1], heights


@pytest.mark.parametrize('path', ['X1', 'X2'])
def test_points_all_along_the_paths_are_reachable(kin, path):
    sampler, params = (circle_points, X1) if path == 'X1' else (sine_points, X2)
    rng = np.random.default_rng(12)
    variants = [params] + corners(params)[:1] + [perturbed(params, rng)
                                                 for _ in range(N_PERTURBED - 1)]
    for p in variants:
        q = None
        for target in sampler(**p):
            q = static_ik(kin, ROBOT, target, q_seed=q)
            _assert_solution(kin, q, target)


def test_deterministic_and_elbow_flag(kin):
    target = circle_points(**X1, n=2)[0]
    q1 = static_ik(kin, ROBOT, target)
    q2 = static_ik(kin, ROBOT, target)
    np.testing.assert_array_equal(q1, q2)
    q_free = static_ik(kin, ROBOT, target, elbow_up=False)
    _assert_solution(kin, q_free, target)
    assert kin.elbow(q_free)[2] < kin.elbow(q1)[2]


def test_unreachable_and_bad_targets(kin):
    with pytest.raises(UnreachableError, match=r'3\.0, 3\.0, 0\.0'):
        static_ik(kin, ROBOT, [3.0, 3.0, 0.0])
    with pytest.raises(InputError, match='target_xyz'):
        static_ik(kin, ROBOT, [0.3, 0.1])
    with pytest.raises(InputError, match='q_seed'):
        static_ik(kin, ROBOT, [0.3, 0.1, 1.3], q_seed=np.zeros(4))
