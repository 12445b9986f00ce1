"""Timing law (27) and the trajectory x(sigma) = p(L eta(sigma))."""
import tracemalloc

import numpy as np
import pytest
from scipy.integrate import quad

from predictive_ik.errors import InputError
from predictive_ik.paths import paper_path, path_x1, path_x2, SplinePath, TimingLaw, Trajectory

FD_STEP = 1e-6  # [s]


@pytest.mark.parametrize('t_tot', [0.5, 1.0, 2.0, 4.0, 0.8, 1.6])
def test_timing_law_boundary_values(t_tot):
    law = TimingLaw(t_tot)
    assert law.eta(0.0) == 0.0 and law.eta(t_tot) == pytest.approx(1.0, abs=1e-15)
    assert law.deta(0.0) == 0.0 and law.deta(t_tot) == pytest.approx(0.0, abs=1e-15)
    assert law.ddeta(0.0) == 0.0 and law.ddeta(t_tot) == pytest.approx(0.0, abs=1e-14)
    assert law.eta(t_tot / 2) == pytest.approx(0.5, abs=1e-15)
    assert law.deta(t_tot / 2) == pytest.approx(15.0 / (8.0 * t_tot), rel=1e-14)
    assert law.max_deta == pytest.approx(15.0 / (8.0 * t_tot), rel=1e-15)
    integral, _ = quad(law.deta, 0.0, t_tot, epsabs=1e-14)
    assert integral == pytest.approx(1.0, abs=1e-12)
    integral2, _ = quad(law.ddeta, 0.0, t_tot / 2, epsabs=1e-14)
    assert integral2 == pytest.approx(law.deta(t_tot / 2), abs=1e-10)


def test_timing_law_formula_and_clamping():
    T = 1.3
    law = TimingLaw(T)
    s = np.linspace(-0.5, 2.0, 2001)
    tau = np.clip(s / T, 0, 1)
    np.testing.assert_allclose(law.eta(s), 6 * tau ** 5 - 15 * tau ** 4 + 10 * tau ** 3,
                               atol=1e-15)
    inside = (s > 0) & (s < T)
    np.testing.assert_array_equal(law.eta(s[s < 0]), 0.0)
    np.testing.assert_array_equal(law.eta(s[s > T]), 1.0)
    np.testing.assert_array_equal(law.deta(s[~inside]), 0.0)
    np.testing.assert_array_equal(law.ddeta(s[~inside]), 0.0)
    si = s[inside][5:-5]
    np.testing.assert_allclose(law.deta(si), (law.eta(si + FD_STEP) - law.eta(si - FD_STEP))
                               / (2 * FD_STEP), atol=1e-8)
    np.testing.assert_allclose(law.ddeta(si), (law.deta(si + FD_STEP) - law.deta(si - FD_STEP))
                               / (2 * FD_STEP), atol=1e-7)
    assert np.all(np.diff(law.eta(s)) >= 0.0)
    assert isinstance(law.eta(0.3), float)
    with pytest.raises(InputError, match='t_tot'):
        TimingLaw(0.0)


def test_timing_law_in_place_matches():
    law = TimingLaw(2.0)
    s = np.array([-0.1, 0.0, 0.3, 1.0, 1.7, 2.0, 2.5])
    e, d, dd = np.empty(7), np.empty(7), np.empty(7)
    law.evaluate_into(s, e, d, dd)
    np.testing.assert_allclose(e, law.eta(s), atol=1e-16)
    np.testing.assert_allclose(d, law.deta(s), atol=1e-16)
    np.testing.assert_allclose(dd, law.ddeta(s), atol=1e-15)


def _trajectories():
    spline = SplinePath([[0.3, 0, 1.2], [0.4, 0.1, 1.3], [0.45, 0.3, 1.25], [0.3, 0.4, 1.4]])
    return [Trajectory(path_x1(), 2.0), Trajectory(path_x1(), 0.5), Trajectory(path_x2(), 1.6),
            Trajectory(paper_path('X2', 2), 0.8), Trajectory(spline, 1.0)]


@pytest.mark.parametrize('index', range(5))
def test_trajectory_derivatives_are_finite_differences(index):
    tr = _trajectories()[index]
    T = tr.duration
    s = np.linspace(0.0, T, 401)[1:-1]
    x, xd, xdd = tr.sample(s)
    fd = (tr.sample(s + FD_STEP)[0] - tr.sample(s - FD_STEP)[0]) / (2 * FD_STEP)
    scale = np.abs(xd).max()
    np.testing.assert_allclose(fd, xd, atol=1e-6 * scale)
    fdd = (tr.sample(s + FD_STEP)[1] - tr.sample(s - FD_STEP)[1]) / (2 * FD_STEP)
    np.testing.assert_allclose(fdd, xdd, atol=1e-6 * np.abs(xdd).max())
    # |x'| = L eta' along the path.
    np.testing.assert_allclose(np.linalg.norm(xd, axis=1), tr.length * tr.deta(s),
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(x, tr.path.points(tr.length * tr.eta(s)), atol=1e-15)


def test_trajectory_ends_at_rest():
    for tr in _trajectories():
        x, xd, xdd = tr.sample([-1.0, 0.0, tr.duration, tr.duration + 1.0])
        np.testing.assert_allclose(x[:2], tr.path.start[None, :].repeat(2, 0), atol=1e-15)
        np.testing.assert_allclose(x[2:], tr.path.end[None, :].repeat(2, 0), atol=1e-12)
        np.testing.assert_allclose(xd, 0.0, atol=1e-14)
        np.testing.assert_allclose(xdd, 0.0, atol=1e-12)


def test_x1_peak_speed():
    tr = Trajectory(path_x1(), 2.0)
    # Peak |x'| = L 15 / (8 T) at T / 2 (pi * 15 / 16 m/s for X1 at T = 2 s).
    assert np.linalg.norm(tr.xd(1.0)) == pytest.approx(np.pi * 15 / 16, rel=1e-14)
    assert tr.deta(1.0) == pytest.approx(15 / 16, rel=1e-14)


@pytest.mark.parametrize('index', range(5))
def test_evaluate_writes_into_given_arrays(index):
    tr = _trajectories()[index]
    s = np.array([0.2, 0.21, 0.3, 0.45, 0.6]) * tr.duration
    x, xd, xdd = np.full((5, 3), np.nan), np.full((5, 3), np.nan), np.full((5, 3), np.nan)
    ids = (id(x), id(xd), id(xdd))
    assert tr.evaluate(s, x, xd, xdd) is None
    assert (id(x), id(xd), id(xdd)) == ids
    ref = tr.sample(s)
    np.testing.assert_array_equal(x, ref[0])
    np.testing.assert_array_equal(xd, ref[1])
    np.testing.assert_array_equal(xdd, ref[2])
    x2, xd2 = np.empty((3, 3)), np.empty((3, 3))
    tr.evaluate(s[:3], x2, xd2)  # without acceleration, fewer sigmas
    np.testing.assert_array_equal(x2, ref[0][:3])
    np.testing.assert_array_equal(xd2, ref[1][:3])


@pytest.mark.parametrize('name', ['X1', 'X2'])
def test_evaluate_does_not_allocate(name):
    # With many sigmas any new data array would be tens of kB; views and scalars are < 1 kB.
    tr = Trajectory(paper_path(name), 2.0)
    k = 4000
    s = np.linspace(0, 2, k)
    x, xd, xdd = np.empty((k, 3)), np.empty((k, 3)), np.empty((k, 3))
    tr.evaluate(s, x, xd, xdd)  # grows the work arrays once
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        for _ in range(3):
            tr.evaluate(s, x, xd, xdd)
        peak = tracemalloc.get_traced_memory()[1] - base
        tracemalloc.reset_peak()
        tr.sample(s)  # control: the allocating variant is seen by the same measurement
        control = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert peak < 4096, peak
    assert control > 3 * k * 3 * 8, control


def test_trajectory_rejects_bad_input():
    with pytest.raises(InputError, match='path'):
        Trajectory([0, 0, 0], 1.0)
    with pytest.raises(InputError, match='t_tot'):
        Trajectory(path_x2(), -1.0)
