"""Geometric paths: the paper's X1/X2, arc-length parameterisation, derivatives, perturbation."""
import math

import numpy as np
import pytest

from predictive_ik.errors import InputError
from predictive_ik.paths import (CirclePath, paper_path, path_x1, path_x2, SinePath,
                                 SplinePath)

FD_STEP = 1e-6  # [m] central differences


def _fd(fun, ells, h=FD_STEP):
    return (fun(ells + h) - fun(ells - h)) / (2.0 * h)


def _interior(path, n=2001):
    return np.linspace(0.0, path.length, n)[1:-1]


def _paths():
    return [path_x1(), path_x2(), paper_path('X1', 3), paper_path('X2', 4),
            CirclePath([0.1, 0.2, 0.3], 0.4, [1, 1, 1], 0.7, 0.3),
            SplinePath([[0, 0, 0], [0.3, 0.1, 0], [0.4, 0.4, 0.2], [0.1, 0.5, 0.4]])]


def test_x1_start_length_and_plane():
    p = path_x1()
    np.testing.assert_allclose(p.start, [0.35, -0.05, 1.3], atol=1e-15)
    np.testing.assert_allclose(p.end, [0.35, -0.05, 1.3], atol=1e-14)
    assert p.length == pytest.approx(2 * 2 * math.pi * 0.25, rel=1e-15)
    pts = p.points(np.linspace(0, p.length, 1001))
    np.testing.assert_allclose(pts[:, 0], 0.35, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(pts - [0.35, -0.3, 1.3], axis=1), 0.25, atol=1e-15)
    # Documented direction of travel: from the start towards +z.
    np.testing.assert_allclose(p.tangent(0.0), [0, 0, 1], atol=1e-15)
    # A quarter turn later: top of the circle, moving towards -y.
    np.testing.assert_allclose(p.point(0.25 * math.pi / 2), [0.35, -0.3, 1.55], atol=1e-15)


def test_x2_endpoints_and_formula():
    p = path_x2()
    np.testing.assert_allclose(p.start, [0.5, 0.1, 1.2], atol=1e-12)
    np.testing.assert_allclose(p.end, [0.0, 0.1, 1.2], atol=1e-12)
    pts = p.points(np.linspace(0, p.length, 5001))
    z = 1.2 + 0.2 * np.sin(4 * math.pi - 8 * math.pi * pts[:, 0])
    np.testing.assert_allclose(pts[:, 2], z, atol=1e-12)
    np.testing.assert_allclose(pts[:, 1], 0.1, atol=1e-15)
    assert np.all(np.diff(pts[:, 0]) < 0.0)  # x runs monotonically from 0.5 to 0
    # Length against an independent dense polyline of z(x) (converges from below).
    x = np.linspace(0.5, 0.0, 400001)
    z = 1.2 + 0.2 * np.sin(4 * np.pi - 8 * np.pi * x)
    poly = np.column_stack((x, np.full_like(x, 0.1), z))
    ref = np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1))
    assert p.length == pytest.approx(ref, abs=1e-9)
    assert p.length > ref


@pytest.mark.parametrize('index', range(6))
def test_tangent_is_unit_and_derivative_of_point(index):
    path = _paths()[index]
    ells = _interior(path)
    t = path.tangents(ells)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-13)
    fd = _fd(path.points, ells)
    np.testing.assert_allclose(np.linalg.norm(fd, axis=1), 1.0, atol=2e-8)
    np.testing.assert_allclose(fd, t, atol=2e-8)


@pytest.mark.parametrize('index', range(6))
def test_curvature_vector_is_derivative_of_tangent(index):
    path = _paths()[index]
    ells = _interior(path)
    k = path.curvature_vectors(ells)
    fd = _fd(path.tangents, ells)
    scale = max(1.0, np.abs(k).max())
    np.testing.assert_allclose(fd, k, atol=1e-6 * scale)
    np.testing.assert_allclose(np.einsum('ij,ij->i', k, path.tangents(ells)), 0.0,
                               atol=1e-9 * scale)


def test_circle_curvature_closed_form():
    p = path_x1()
    ells = np.linspace(0, p.length, 101)
    k = p.curvature_vectors(ells)
    np.testing.assert_allclose(k, -(p.points(ells) - p.center) / 0.25 ** 2, atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(k, axis=1), 4.0, atol=1e-13)


def test_arc_length_is_clamped():
    for path in (path_x1(), path_x2()):
        np.testing.assert_array_equal(path.point(-1.0), path.start)
        np.testing.assert_array_equal(path.point(path.length + 1.0), path.end)


def test_arc_length_inversion_is_exact():
    p = path_x2()
    ells = np.linspace(0, p.length, 10007)
    np.testing.assert_allclose(p.ell_of_native(p.native_of_ell(ells)), ells, atol=1e-14)
    assert p.inversion_error < 1e-13


def test_spline_interpolates_its_points():
    pts = np.array([[0, 0, 0], [0.3, 0.1, 0], [0.4, 0.4, 0.2], [0.1, 0.5, 0.4], [0, 0.2, 0.1]])
    p = SplinePath(pts)
    np.testing.assert_allclose(p.start, pts[0], atol=1e-15)
    np.testing.assert_allclose(p.end, pts[-1], atol=1e-12)
    u = p.native_of_ell(np.linspace(0, p.length, 5))  # any parameter: points are at knots
    assert u[0] == 0.0
    knots_ell = p.ell_of_native(np.concatenate(([0.0], np.cumsum(
        np.linalg.norm(np.diff(pts, axis=0), axis=1)))))
    np.testing.assert_allclose(p.points(knots_ell), pts, atol=1e-12)
    assert np.all(np.diff(knots_ell) > 0.0)


def test_two_point_spline_is_the_segment():
    p = SplinePath([[0, 0, 0], [0.3, 0.4, 0]])
    assert p.length == pytest.approx(0.5, abs=1e-14)
    np.testing.assert_allclose(p.point(0.25), [0.15, 0.2, 0], atol=1e-14)
    np.testing.assert_allclose(p.tangent(0.1), [0.6, 0.8, 0], atol=1e-14)


def test_perturbation_is_deterministic_and_bounded():
    for nominal in (path_x1(), path_x2()):
        a = nominal.perturbed(np.random.default_rng(7))
        b = nominal.perturbed(np.random.default_rng(7))
        c = nominal.perturbed(np.random.default_rng(8))
        assert a.parameters() == b.parameters()
        assert a.parameters() != c.parameters()
        pa, pn = a.parameters(), nominal.parameters()
        moved = 0
        for key, value in pn.items():
            d = np.abs(np.asarray(pa[key]) - np.asarray(value))
            if key in ('normal', 'turns', 'ref_dir', 'start_angle', 'cycles', 'phase',
                       'lateral'):
                np.testing.assert_array_equal(d, 0.0)
            else:
                assert np.all(d <= 0.05) and np.all(d > 0.0), key
                moved += d.size
        assert moved == (4 if isinstance(nominal, CirclePath) else 7)


def test_perturbation_spans_the_interval():
    rng = np.random.default_rng(0)
    deltas = np.array([path_x1().perturbed(rng).radius - 0.25 for _ in range(400)])
    assert deltas.min() < -0.045 and deltas.max() > 0.045
    assert np.all(np.abs(deltas) <= 0.05)
    spline = SplinePath([[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    d = spline.perturbed(np.random.default_rng(1), 0.01).control_points - spline.control_points
    assert np.all(np.abs(d) <= 0.01) and np.all(d != 0.0)


def test_paper_path_seeds():
    assert paper_path('X1').parameters() == path_x1().parameters()
    assert paper_path('x2', None).parameters() == path_x2().parameters()
    expected = path_x2().perturbed(np.random.default_rng(0)).parameters()
    assert paper_path('X2', 0).parameters() == expected
    assert paper_path('X2', 1).parameters() != expected
    with pytest.raises(InputError, match='name'):
        paper_path('X3')
    with pytest.raises(InputError, match='seed'):
        paper_path('X1', -1)
    with pytest.raises(InputError, match='seed'):
        paper_path('X1', 1.5)


@pytest.mark.parametrize('kwargs, field', [
    (dict(center=[0, 0, 0], radius=-0.2, normal=[1, 0, 0]), 'radius'),
    (dict(center=[0, 0], radius=0.2, normal=[1, 0, 0]), 'center'),
    (dict(center=[0, 0, 0], radius=0.2, normal=[0, 0, 0]), 'normal'),
    (dict(center=[0, 0, 0], radius=0.2, normal=[1, 0, 0], turns=0), 'turns'),
    (dict(center=[0, 0, np.nan], radius=0.2, normal=[1, 0, 0]), 'center'),
    (dict(center=[0, 0, 0], radius=0.2, normal=[1, 0, 0], ref_dir=[2, 0, 0]), 'ref_dir'),
])
def test_circle_rejects_bad_arguments(kwargs, field):
    with pytest.raises(InputError, match=field):
        CirclePath(**kwargs)


def test_sine_and_spline_reject_bad_arguments():
    with pytest.raises(InputError, match='end'):
        SinePath([0, 0, 0], [0, 0, 0], 0.1, 1)
    with pytest.raises(InputError, match='lateral'):
        SinePath([0, 0, 0], [0, 0, 1], 0.1, 1)
    with pytest.raises(InputError, match='cycles'):
        SinePath([0, 0, 0], [1, 0, 0], 0.1, -1)
    with pytest.raises(InputError, match='points'):
        SplinePath([[0, 0, 0]])
    with pytest.raises(InputError, match=r'points\[2\] duplicates points\[1\]'):
        SplinePath([[0, 0, 0], [1, 0, 0], [1, 0, 0]])
