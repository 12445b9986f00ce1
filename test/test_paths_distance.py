"""Closest-point distance: closed form for the circle, generic sampling + refinement."""
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from predictive_ik.errors import InputError
from predictive_ik.paths import (CirclePath, closest_points, distance_to_path, paper_path,
                                 path_x1, path_x2, SinePath, SplinePath)


def _normal_offsets(path, rng, n, max_offset):
    """Points displaced from the path along directions normal to the tangent, and the offsets.

    Offsets stay below the curvature radius so the foot point remains the closest point.
    """
    ells = rng.uniform(0.02 * path.length, 0.98 * path.length, n)
    p, t = path.points(ells), path.tangents(ells)
    k = path.curvature_vectors(ells)
    r = rng.normal(size=(n, 3))
    r -= np.einsum('ij,ij->i', r, t)[:, None] * t
    r /= np.linalg.norm(r, axis=1)[:, None]
    kappa = np.linalg.norm(k, axis=1)
    limit = np.minimum(max_offset, 0.5 / np.maximum(kappa, 1e-9))
    offset = rng.uniform(0.0, 1.0, n) * limit
    return p + offset[:, None] * r, offset


def test_circle_closed_form_normal_offsets():
    c = path_x1()
    rng = np.random.default_rng(0)
    ells = rng.uniform(0, c.length, 500)
    p = c.points(ells)
    radial = (p - c.center) / c.radius
    a = rng.uniform(-0.1, 0.1, 500)     # along the normal
    b = rng.uniform(-0.2, 0.2, 500)     # along the radius
    X = p + a[:, None] * c.normal + b[:, None] * radial
    np.testing.assert_allclose(distance_to_path(c, X), np.hypot(a, b), atol=1e-12)
    on = distance_to_path(c, p)
    np.testing.assert_allclose(on, 0.0, atol=1e-15)
    # The centre is R from every point; a point on the axis at height h is sqrt(R^2 + h^2).
    assert distance_to_path(c, c.center)[0] == pytest.approx(0.25, abs=1e-15)
    axis_pt = c.center + 0.1 * c.normal
    assert distance_to_path(c, axis_pt)[0] == pytest.approx(math.hypot(0.25, 0.1), abs=1e-15)


@pytest.mark.parametrize('seed', [None, 1])
def test_generic_matches_circle_closed_form(seed):
    c = paper_path('X1', seed)
    rng = np.random.default_rng(2)
    X = c.points(rng.uniform(0, c.length, 3000)) + rng.normal(scale=0.03, size=(3000, 3))
    X = np.vstack((X, c.center + rng.uniform(-0.4, 0.4, size=(1000, 3))))
    exact = distance_to_path(c, X, method='exact')
    generic = distance_to_path(c, X, method='generic')
    np.testing.assert_allclose(generic, exact, atol=1e-9)


def test_generic_matches_arc_closed_form_outside_the_arc():
    arc = CirclePath([0.35, -0.3, 1.3], 0.25, [1, 0, 0], start_angle=0.4, turns=0.3)
    rng = np.random.default_rng(3)
    X = arc.center + rng.uniform(-0.35, 0.35, size=(4000, 3))
    exact = distance_to_path(arc, X)
    np.testing.assert_allclose(distance_to_path(arc, X, method='generic'), exact, atol=1e-9)
    # Points at the opposite side of the circle measure to the nearer end of the arc.
    far = arc.center - 0.25 * (arc.start + arc.end - 2 * arc.center) / np.linalg.norm(
        arc.start + arc.end - 2 * arc.center)
    d = distance_to_path(arc, far)[0]
    assert d == pytest.approx(np.linalg.norm(far - arc.start), abs=1e-12)
    assert d == pytest.approx(np.linalg.norm(far - arc.end), abs=1e-12)
    assert d > 0.25


@pytest.mark.parametrize('name', ['X2', 'X2p', 'spline'])
def test_generic_normal_offsets(name):
    path = {'X2': path_x2(), 'X2p': paper_path('X2', 5),
            'spline': SplinePath([[0, 0, 0], [0.3, 0.1, 0], [0.4, 0.4, 0.2],
                                  [0.1, 0.5, 0.4]])}[name]
    rng = np.random.default_rng(4)
    X, offset = _normal_offsets(path, rng, 2000, 0.01)
    d = distance_to_path(path, X)
    # Within the curvature radius the foot point is a local minimum; elsewhere on the path
    # nothing can be closer than it (the offsets are small), so d equals the offset.
    np.testing.assert_allclose(d, offset, atol=1e-9)


def test_generic_never_worse_than_dense_sampling():
    path = path_x2()
    rng = np.random.default_rng(5)
    X = np.column_stack((rng.uniform(-0.1, 0.6, 3000), rng.uniform(0.0, 0.2, 3000),
                         rng.uniform(0.9, 1.5, 3000)))
    d = distance_to_path(path, X)
    P = path.points(np.linspace(0, path.length, 200001))
    dense, _ = cKDTree(P).query(X)
    assert np.all(d <= dense + 1e-12)
    np.testing.assert_allclose(d, dense, atol=1e-6)


def test_points_on_a_curve_with_three_branches_through_one_point():
    """A 3:2 Lissajous curve passes its centre three times (start, middle, end).

    Refining only the two nearest parts put a point 0.49 mm before the end 0.41 mm off the
    path, measured to the middle branch.
    """
    t = np.linspace(0.0, 2 * np.pi, 161)
    path = SplinePath(np.stack([0 * t, 0.25 * np.sin(3 * t), 0.2 * np.sin(2 * t)], axis=1))
    ells = np.concatenate((np.linspace(0.0, path.length, 4001),
                           path.length - np.linspace(0.0, 5e-3, 51),     # into the end,
                           0.5 * path.length + np.linspace(-5e-3, 5e-3, 51)))  # the middle
    assert distance_to_path(path, path.points(ells)).max() < 1e-9
    rng = np.random.default_rng(3)
    X = path.points(rng.uniform(0.0, path.length, 2000)) + rng.uniform(-2e-3, 2e-3, (2000, 3))
    dense, _ = cKDTree(path.points(np.linspace(0.0, path.length, 400001))).query(X)
    d = distance_to_path(path, X)
    assert np.all(d <= dense + 1e-12)
    np.testing.assert_allclose(d, dense, atol=1e-6)


def test_points_beyond_the_ends_measure_to_the_end_points():
    for path in (path_x2(), SplinePath([[0, 0, 0], [0.5, 0.2, 0.1], [1.0, 0.0, 0.3]]),
                 SinePath([0, 0, 0], [1, 0, 0], 0.05, 1.5, 0.3, [0, 1, 1])):
        for ell, sign in ((0.0, -1.0), (path.length, 1.0)):
            t = path.tangent(ell)
            end = path.point(ell)
            for dist in (0.01, 0.05, 0.2):
                X = end + sign * dist * t
                res = closest_points(path, X)
                assert res.distance[0] == pytest.approx(dist, abs=1e-9)
                assert res.ell[0] == pytest.approx(ell, abs=1e-6)
                np.testing.assert_allclose(res.point[0], end, atol=1e-6)


def test_closest_points_returns_foot_point():
    path = path_x2()
    ells = np.linspace(0.05, path.length - 0.05, 50)
    p, t = path.points(ells), path.tangents(ells)
    side = np.cross(t, [0.0, 1.0, 0.0])  # in the plane y = 0.1, normal to the tangent
    kappa = np.linalg.norm(path.curvature_vectors(ells), axis=1)
    off = 0.3 / np.maximum(kappa, 30.0)   # <= 1 cm and <= 0.3 curvature radius
    res = closest_points(path, p + off[:, None] * side)
    np.testing.assert_allclose(res.ell, ells, atol=1e-7)
    np.testing.assert_allclose(res.point, p, atol=1e-7)


def test_many_points_and_validation():
    path = path_x2()
    X = np.random.default_rng(6).uniform(0, 1, size=(10000, 3))
    assert distance_to_path(path, X).shape == (10000,)
    with pytest.raises(InputError, match='X'):
        distance_to_path(path, np.zeros((4, 2)))
    with pytest.raises(InputError, match='X'):
        distance_to_path(path, [[0, 0, np.inf]])
    with pytest.raises(InputError, match='method'):
        distance_to_path(path, X, method='fast')
    with pytest.raises(InputError, match='exact'):
        distance_to_path(path, X, method='exact')
