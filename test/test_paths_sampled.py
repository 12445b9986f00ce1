"""The tabulated trajectory (quintic Hermite) against the closed-form one."""
import numpy as np
import pytest

from predictive_ik.errors import InputError
from predictive_ik.paths import path_x1, path_x2, SplinePath, Trajectory
from predictive_ik.paths.sampled import MAX_INTERVALS, SampledTrajectory


def _errors(traj, sampled, sigmas):
    x, xd, xdd = traj.sample(sigmas)
    out = [np.zeros((4, 3)) for _ in range(3)]
    err = np.zeros(3)
    for i in range(0, sigmas.size, 4):
        sampled.evaluate(sigmas[i:i + 4], *out)
        for d, exact in enumerate((x, xd, xdd)):
            err[d] = max(err[d], np.abs(out[d] - exact[i:i + 4]).max())
    return err


@pytest.mark.parametrize('t_tot', [0.5, 2.0])
def test_x1_table_matches_closed_form(t_tot):
    traj = Trajectory(path_x1(), t_tot)
    sampled = SampledTrajectory(traj)
    sigmas = np.random.default_rng(1).uniform(0.0, t_tot, 4000)
    ex, exd, exdd = _errors(traj, sampled, sigmas)
    assert ex < 1e-9 and exd < 1e-6 and exdd < 1e-2      # m, m/s, m/s^2 (11.8 m/s peak)


def test_x2_and_spline_tables_match_closed_form():
    for path, t_tot in ((path_x2(), 0.8),
                        (SplinePath(np.array([[0.3, 0.0, 1.2], [0.4, 0.1, 1.3],
                                              [0.5, 0.0, 1.25], [0.45, -0.1, 1.2]])), 1.5)):
        traj = Trajectory(path, t_tot)
        ex, exd, _ = _errors(traj, SampledTrajectory(traj),
                             np.random.default_rng(2).uniform(0.0, t_tot, 2000))
        assert ex < 1e-6 and exd < 1e-3


def test_outside_the_duration_the_table_rests_at_the_ends():
    traj = Trajectory(path_x1(), 1.0)
    sampled = SampledTrajectory(traj)
    x, xd = np.zeros((4, 3)), np.zeros((4, 3))
    sampled.evaluate(np.array([-0.5, 0.0, 1.0, 3.0]), x, xd)
    np.testing.assert_allclose(x[:2], np.tile(path_x1().points([0.0])[0], (2, 1)), atol=1e-12)
    np.testing.assert_allclose(x[2:], np.tile(path_x1().points([path_x1().length])[0], (2, 1)),
                               atol=1e-12)
    np.testing.assert_allclose(xd, 0.0, atol=1e-12)


def test_table_keeps_the_exact_trajectory_and_rejects_bad_steps():
    traj = Trajectory(path_x1(), 1.0)
    sampled = SampledTrajectory(traj, step=0.003)
    assert sampled.duration == 1.0 and sampled.length == traj.length
    assert sampled.path is traj.path and SampledTrajectory(sampled).exact is traj
    assert abs(sampled.h * sampled.intervals - 1.0) < 1e-12 and sampled.h <= 0.003
    np.testing.assert_array_equal(sampled.x(0.3), traj.x(0.3))     # delegated, exact
    with pytest.raises(InputError, match='step must be > 0'):
        SampledTrajectory(traj, step=0.0)
    long = SampledTrajectory(Trajectory(path_x1(), MAX_INTERVALS * 2e-3), step=1e-3)
    assert long.intervals == MAX_INTERVALS and abs(long.h - 2e-3) < 1e-12
    ex, exd, _ = _errors(long.exact, long, np.random.default_rng(4).uniform(0.0, 400.0, 400))
    assert ex < 1e-12 and exd < 1e-10      # 400 s for X1: slow, so wider knots are exact


def test_a_line_needs_few_knots():
    """A segment under the quintic law (27) is a quintic in sigma: 8 intervals are exact."""
    line = SplinePath(np.array([[0.4, 0.0, 1.4], [0.41, -0.02, 1.39]]))
    traj = Trajectory(line, 0.3)
    ex, exd, exdd = _errors(traj, SampledTrajectory(traj, step=0.3 / 8),
                            np.random.default_rng(3).uniform(-0.1, 0.4, 400))
    assert ex < 1e-12 and exd < 1e-10 and exdd < 1e-8


def test_pickled_table_leaves_work_arrays_behind_and_evaluates_the_same():
    """The IK node's path worker sends tables to the 1 ms loop: no Scratch buffers in them."""
    import pickle
    traj = Trajectory(path_x1(), 2.0)
    sampled = SampledTrajectory(traj)            # sampling 2001 knots filled the work arrays
    fresh = len(pickle.dumps(Trajectory(path_x1(), 2.0)))          # never evaluated
    copy = pickle.loads(pickle.dumps(sampled))
    tables = sampled._table.nbytes + sampled._normal.nbytes + sampled._peaks.nbytes
    assert len(pickle.dumps(sampled)) < fresh + tables + 4096
    sig = np.array([0.1, 0.7, 1.3, 1.99])
    out = [np.zeros((4, 3)) for _ in range(4)]
    sampled.evaluate(sig, out[0], out[1])
    copy.evaluate(sig, out[2], out[3])
    np.testing.assert_array_equal(out[0], out[2])
    sampled.normal_peaks(sig, out[0][:3])
    copy.normal_peaks(sig, out[2][:3])
    np.testing.assert_array_equal(out[0], out[2])
    np.testing.assert_array_equal(copy.exact.x(sig), traj.x(sig))
