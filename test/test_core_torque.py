"""ik.torque_limits: the applied move's torque within the URDF's effort limits (ideal plant)."""
import numpy as np
import pytest

from predictive_ik import load_config
from predictive_ik.core import make_controller, run_closed_loop
from predictive_ik.errors import ConfigError
from predictive_ik.evaluation.metrics import reference_torque
from predictive_ik.paths import distance_to_path, path_x1, path_x2, Trajectory
from predictive_ik.robot.kinematics import default_kinematics
from predictive_ik.robot.static_ik import static_ik

CFG = load_config()
LIMIT_TOL = 1e-6


@pytest.fixture(scope='module')
def kin():
    return default_kinematics(CFG)


def _run(kin, formulation, torque, t_tot=2.0):
    cfg = CFG.with_ik(formulation=formulation, torque_limits=torque)
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    path = path_x1()
    log = run_closed_loop(ctl, Trajectory(path, t_tot), static_ik(kin, cfg.robot, path.start))
    tau = reference_torque(kin.inverse_dynamics, log.q, log.qd, log.qdd)
    return ctl, log, tau / kin.effort_limit, distance_to_path(path, log.tcp)


@pytest.mark.parametrize('formulation', ['weighted', 'hierarchical'])
def test_every_applied_move_is_torque_feasible(kin, formulation):
    """With the torque rows the applied moves are torque-feasible, and the path is kept.

    X1 at 2 s asks planar_1 for 1.06 / 1.04 times its 800 N m without the rows (measured,
    weighted / hierarchical; e_max 7.0e-5 / 4.3e-5 m, with the rows 7.0e-5 / 4.4e-5 m; 1.19 /
    1.09 times before w4 weighed as the secondary task, stop 25). With them,
    M(q_k-1) u_k + h(q_k-1, qd_k-1) is within tau_max on every tick (the state of the row
    before is the one the move starts from).
    """
    _, log0, ratio0, _ = _run(kin, formulation, False)
    assert np.abs(ratio0).max() > 1.02                  # the case does ask for more
    ctl, log, ratio, e = _run(kin, formulation, True)
    assert np.abs(ratio).max() <= 1.0 + LIMIT_TOL, np.abs(ratio).max()
    assert log.sigma[-1] >= 2.0 and ctl.stats.failures == 0
    assert np.all(np.abs(log.qdd) <= CFG.robot.qdd_max + LIMIT_TOL)
    assert np.all(np.abs(log.qd) <= CFG.robot.qd_max + LIMIT_TOL)
    assert e.max() <= 2e-4, e.max()


def test_torque_rows_need_acceleration_moves(kin):
    with pytest.raises(ConfigError, match='ik.torque_limits'):
        CFG.with_ik(torque_limits='yes')
    cfg = CFG.with_ik(order=3, torque_limits=True)    # jerk moves: the rows do not apply
    r3 = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    assert r3.qp.torque_rows.stop == r3.qp.torque_rows.start
    cfg = CFG.with_ik(method='local', torque_limits=True)
    local = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    assert local.qp.torque_rows.stop == local.qp.torque_rows.start   # the paper's baseline


def test_torque_bounds_against_brute_force():
    """Rows no move in the box can push over their limit are unbounded; the rest exact."""
    from predictive_ik.core.kernels import torque_bounds
    rng = np.random.default_rng(5)
    p, n = 3, 4
    M = rng.uniform(-2.0, 2.0, (p, n, n))
    h = rng.uniform(-5.0, 5.0, (p, n))
    tau_max = np.array([10.0, 40.0, np.inf, 25.0])        # joint 2: no effort limit
    qdd_max = np.full(n, 3.0)
    lo, hi = np.zeros((p, n)), np.zeros((p, n))
    torque_bounds(M, h, tau_max, qdd_max, 1e-6, lo, hi)
    for i in range(p):
        for j in range(n):
            reach = np.abs(M[i, j]) @ qdd_max + abs(h[i, j])
            if reach <= tau_max[j] - 1e-6:
                assert lo[i, j] == -np.inf and hi[i, j] == np.inf
            else:
                assert hi[i, j] == pytest.approx(tau_max[j] - 1e-6 - h[i, j])
                assert lo[i, j] == pytest.approx(-tau_max[j] + 1e-6 - h[i, j])
    assert np.all(np.isinf(hi[:, 2]))                    # never bounded
    assert np.isfinite(hi).any() and np.isinf(hi).any()  # both kinds occur here


def test_dynamics_in_place_against_pinocchio_calls(kin):
    """Kinematics.dynamics (the 1 ms path's M and h) = mass_matrix, inverse_dynamics at 0."""
    rng = np.random.default_rng(11)
    M, h = np.zeros((kin.n, kin.n)), np.zeros(kin.n)
    for _ in range(5):
        q, qd = rng.uniform(-1.5, 1.5, kin.n), rng.uniform(-1.0, 1.0, kin.n)
        kin.dynamics(q, qd, M, h)
        np.testing.assert_allclose(M, kin.mass_matrix(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(h, kin.inverse_dynamics(q, qd, np.zeros(kin.n)), rtol=0,
                                   atol=1e-12)
        assert np.array_equal(M, M.T)
    assert np.array_equal(kin.effort_limit, [800, 500, 320, 320, 176, 176, 110, 40, 40])


def test_infeasible_torque_rows_are_released_not_braked(kin):
    """Limits no move can meet (1 mN m against gravity): each tick is solved without them."""
    cfg = CFG.with_ik(formulation='weighted')
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    path = path_x1()
    ctl.start(Trajectory(path, 2.0), static_ik(kin, cfg.robot, path.start))
    ctl._tau_max[:] = 1e-3                   # the rows' bounds then exclude every move
    for _ in range(50):
        cmd = ctl.step()
        assert np.all(np.abs(cmd.qdd) <= CFG.robot.qdd_max + LIMIT_TOL)
    assert ctl.stats.torque_releases >= 40, ctl.stats
    assert ctl.stats.brakes == 0 and ctl.stats.failures == 0


def _brake_ratios(kin, torque, formulation='weighted'):
    """Hold X2 at 1.2 s at sigma = 0.84 s: the brake's torque over tau_max."""
    cfg = CFG.with_ik(torque_limits=torque, formulation=formulation)
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    path = path_x2()
    ctl.start(Trajectory(path, 1.2), static_ik(kin, cfg.robot, path.start))
    while ctl.cmd.sigma < 0.84:
        ctl.step()
    ctl.hold()
    ratios = []
    for tick in range(400):
        q0, qd0 = ctl.z[:, 0].copy(), ctl.z[:, 1].copy()
        cmd = ctl.step()
        ratios.append(np.abs(kin.inverse_dynamics(q0, qd0, cmd.u)) / kin.effort_limit)
        assert ctl.limits.violation(ctl.z) <= LIMIT_TOL
        if np.abs(cmd.qd).max() < 1e-9:
            break
    return ctl, np.array(ratios), tick


@pytest.mark.parametrize('formulation', ['weighted', 'hierarchical'])
def test_the_brake_stays_within_the_torque_limits(kin, formulation):
    """hold() mid-path: the stopping move is cut into tau_max, and the arm still stops.

    Measured (weighted): without the cut the brake asks planar_1 for up to 1.21 times its
    torque (83 ticks over), and on the MuJoCo plant the joints then lag the reference by up to
    2.8e-2 rad (2.6e-3 rad with the cut); the reference comes to rest 164 ms after the hold
    (150).
    """
    _, ratio0, _ = _brake_ratios(kin, False, formulation)
    assert ratio0.max() > 1.05                           # the case does ask for more
    ctl, ratio, ticks = _brake_ratios(kin, True, formulation)
    assert ratio.max() <= 1.0 + LIMIT_TOL, ratio.max()
    assert ticks < 250 and ctl.stats.torque_limited_brakes > 10


def test_torque_feasible_brake_against_brute_force():
    """The largest fraction of the stop within the torque rows; the position limits first."""
    from predictive_ik.core.kernels import torque_feasible_brake
    rng = np.random.default_rng(3)
    n, T = 4, 1e-3
    q_lo, q_hi = np.full(n, -2.0), np.full(n, 2.0)
    fractions, n_floored = [], 0
    for _ in range(400):
        tau_max = np.array([10.0, 40.0, np.inf, 25.0]) * rng.uniform(0.5, 5.0)
        A = rng.uniform(-1.0, 1.0, (n, n))
        M = A @ A.T + 2.0 * np.eye(n)
        h = rng.uniform(-8.0, 8.0, n)
        q, qd = rng.uniform(-1.99, 1.99, n), rng.uniform(-1.0, 1.0, n)
        u0 = np.clip(-qd / T, -12.0, 12.0)
        u = u0.copy()
        frac = torque_feasible_brake(u, M, h, tau_max, q, qd, q_lo, q_hi, T)
        fractions.append(frac)
        tau = M @ u + h
        ok = np.abs(h) < tau_max             # rows the fraction can help
        far = np.where(qd > 0, q_hi - q, q - q_lo) - T * np.abs(qd)
        need = np.where(far > 0, qd ** 2 / (2 * np.maximum(far, 1e-300)), np.inf)
        floored = need > frac * np.abs(u0)
        if frac == 1.0:
            assert np.array_equal(u, u0)
            continue
        assert np.all(np.sign(u) == np.sign(u0))
        free = ~floored
        n_floored += floored.any()
        np.testing.assert_allclose(u[free], frac * u0[free], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.abs(u[floored]), np.minimum(need, np.abs(u0))[floored],
                                   rtol=1e-12)
        if not floored.any():
            assert np.all(np.abs(tau[ok]) <= tau_max[ok] * (1 + 1e-12))
            # the largest such fraction: a little more of the move breaks a row
            over = np.abs(M @ (frac * (1 + 1e-6) * u0) + h)
            assert np.any(over[ok] > tau_max[ok])
    assert min(fractions) < 0.9 and max(fractions) == 1.0 and n_floored > 5, n_floored
