"""Instants (16) and predictive matrices (14) against step-by-step integration."""
import numpy as np
import pytest

from predictive_ik.core.horizon import Integrator, make_horizon, parabolic_instants, transition

T = 1e-3


def test_parabolic_instants_match_the_paper():
    np.testing.assert_allclose(parabolic_instants(3, 0.1, T), [1e-3, 25.75e-3, 0.1], rtol=1e-12)
    np.testing.assert_allclose(parabolic_instants(5, 0.1, T),
                               [1e-3, 7.1875e-3, 25.75e-3, 56.6875e-3, 0.1], rtol=1e-12)


def brute_force(order, z0, moves, tbar, tau, dt):
    """Integrate step by step on a grid of dt, holding move j on [tbar_{j-1}, tbar_j)."""
    phi, gamma = transition(dt, order)
    w = z0.astype(float).copy()
    out, t, k = [], 0.0, 0
    starts = np.concatenate(([0.0], tbar[:-1]))
    for target in tau:
        while t < target - 1e-15:
            j = np.searchsorted(starts, t + 1e-15, side='right') - 1
            w = phi @ w + gamma * moves[j]
            t = (k := k + 1) * dt
        out.append(w.copy())
    return np.array(out)


@pytest.mark.parametrize('order', [1, 2, 3])
@pytest.mark.parametrize('p', [1, 3, 5])
def test_predictive_matrices_match_brute_force(order, p):
    rng = np.random.default_rng(order * 10 + p)
    tau = parabolic_instants(p, 0.1, T)
    h = make_horizon(order, tau)
    for _ in range(5):
        z0 = rng.normal(size=order)
        u = rng.normal(size=p) * 10.0
        ref = brute_force(order, z0, u, tau, tau, T / 16.0)   # instants are on the 1/16 ms grid
        for d in range(order):
            np.testing.assert_allclose(h.Ls[d] @ z0 + h.Fs[d] @ u, ref[:, d], atol=1e-10)


def test_full_matrices_are_kron_of_the_scalar_ones():
    n, order = 4, 2
    h = make_horizon(order, parabolic_instants(3, 0.1, T))
    rng = np.random.default_rng(0)
    z = rng.normal(size=(n, order))                   # z[:, d] = q^(d), joint-major in (15)
    u = rng.normal(size=(h.c, n))
    for d in range(order):
        pred = h.full_L(d, n) @ z.reshape(-1) + h.full_F(d, n) @ u.reshape(-1)
        np.testing.assert_allclose(pred.reshape(h.p, n), h.Ls[d] @ z.T + h.Fs[d] @ u,
                                   atol=1e-14)


def test_integrator_step_is_exact_for_constant_input():
    integ = Integrator(3, T)
    z = np.array([[0.1, 0.2, 0.3]])
    integ.step(z, np.array([4.0]))
    np.testing.assert_allclose(z[0], [0.1 + 0.2 * T + 0.3 * T**2 / 2 + 4 * T**3 / 6,
                                      0.2 + 0.3 * T + 4 * T**2 / 2, 0.3 + 4 * T], atol=1e-15)
