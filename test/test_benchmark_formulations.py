"""The sparse state-space QP of docs/experiments/benchmark_formulations.py = the condensed QP.

Three ticks of the shipped controller at p = 3 on X1 (weighted (21), r = 2): at random points that
meet the dynamics, the sparse residuals, cost and constraint slacks equal the condensed ones, and
the sparse optimum's (u, s) equals the condensed optimum (DAQP on both; a KKT certificate of the
sparse optimum; OSQP at 1e-9 on the sparse form as a second solver where it converges).
"""
import dataclasses

import numpy as np
import pytest
from script_loader import load_script

from predictive_ik.core.certificate import kkt_certificate
from predictive_ik.core.qp import DaqpBackend, OsqpBackend

#: (u, s) of the two optima agree to this (the brief's accuracy) [rad/s^2, -]
OPTIMUM_TOL = 1e-6
#: the exact solution on the optimum's active set lies this close to it (measured 3.1e-5)
CERTIFICATE_TOL = 1e-4
#: identities that hold to rounding
EXACT_TOL = 1e-9


@pytest.fixture(scope='module')
def case():
    bf = load_script('docs/experiments/benchmark_formulations.py')
    cfg, ctl, snaps = bf.make_case(ticks=103, start=100)
    return bf, cfg, ctl, snaps


def test_three_snapshots_recorded(case):
    _, _, ctl, snaps = case
    assert len(snaps) == 3
    assert ctl.stats.failures == 0
    # the snapshot is the tick's QP: P = R' W R, q = -R' W b
    s = snaps[-1]
    RW = s.R * s.w[:, None]
    assert np.allclose(s.P, RW.T @ s.R, rtol=1e-12, atol=1e-9)
    assert np.allclose(s.q, -RW.T @ s.b, rtol=1e-12, atol=1e-9)


def test_sizes(case):
    bf, _, ctl, _ = case
    form = bf.SparseForm(ctl.qp)
    n, p, r = ctl.n, ctl.qp.p, ctl.qp.r
    assert form.ny == ctl.qp.nv + p * r * n == 84
    assert form.A_eq.shape == (p * r * n, 84)
    # bounds, viability (26), s_i <= s_1 (p - 1 rows), dynamics
    assert form.data.nc == 84 + p * n + (p - 1) + p * r * n


@pytest.mark.parametrize('rho', [0.0, 1.0])
def test_same_problem_at_random_points(case, rho):
    bf, _, ctl, snaps = case
    form = bf.SparseForm(ctl.qp, equality_penalty=rho)
    rng = np.random.default_rng(3)
    for snap in snaps:
        err = bf.verify(ctl, form, snap, rng, points=5)
        for key in ('kron', 'assembly', 'residual', 'cost', 'slack', 'dynamics', 'states'):
            assert err[key] < EXACT_TOL, (key, err[key])
        assert err['pattern'] == 0.0


def test_dynamics_match_horizon(case):
    bf, _, ctl, _ = case
    phis, gs = bf.segment_maps(ctl.horizon)
    # tbar = tau: step i is driven by move i alone, over tau_i - tau_{i-1}
    tau = np.concatenate(([0.0], ctl.horizon.tau))
    for i in range(ctl.qp.p):
        h = tau[i + 1] - tau[i]
        assert np.allclose(phis[i], [[1.0, h], [0.0, 1.0]])
        expect = np.zeros((2, ctl.qp.c))
        expect[:, i] = [0.5 * h * h, h]
        assert np.allclose(gs[i], expect, atol=1e-15)


def test_same_optimum(case):
    """Both forms have one optimum; the sparse one is certified on its own active set.

    OSQP at 1e-9 is a second solver where it converges; two of the three must. Measured: with
    w4's elbow target uncapped (6f4bdf0) it reached its 100000 iterations on the second
    snapshot (tick 101), 12 rad/s^2 off, while DAQP's optimum passed the certificate; with the
    cap (49a3996) it converges on all three in 5200-15000 iterations.
    """
    bf, cfg, ctl, snaps = case
    osqp_solved = 0
    cd = bf.condensed_data(ctl)
    form = bf.SparseForm(ctl.qp, equality_penalty=bf.EQUALITY_PENALTY)
    plain = bf.SparseForm(ctl.qp)
    tight = dataclasses.replace(cfg.solver, backend='osqp', time_limit=0.0, eps_abs=1e-9,
                                eps_rel=1e-9, max_iter=100000, polishing=True)
    for snap in snaps:
        bf.load_condensed(cd, snap)
        x = np.zeros(cd.nv)
        assert DaqpBackend(cd, cfg.solver).solve(x).ok
        form.load(snap)
        y = np.zeros(form.ny)
        assert DaqpBackend(form.data, cfg.solver).solve(y, update_a=True).ok
        assert np.max(np.abs(y[:cd.nv] - x)) < OPTIMUM_TOL
        # the states of the sparse optimum are those the condensed moves produce
        assert np.max(np.abs(y - form.lift(x, snap.z0))) < OPTIMUM_TOL
        plain.load(snap)
        d = plain.data
        cert = kkt_certificate(d.P, d.q, d.A, d.l, d.u, form.lift(x, snap.z0))
        assert cert.ok and cert.max_step < CERTIFICATE_TOL
        yo = np.zeros(plain.ny)
        if OsqpBackend(plain.data, tight).solve(yo).ok:
            osqp_solved += 1
            assert np.max(np.abs(yo[:cd.nv] - x)) < OPTIMUM_TOL
    assert osqp_solved >= 2


def test_wrong_target_shift_is_caught(case):
    """The check can fail: without the shift g' Ls z0 of the targets the residuals differ."""
    bf, _, ctl, snaps = case
    form = bf.SparseForm(ctl.qp)
    snap = snaps[0]
    form.map_residuals(snap)
    x = np.concatenate([np.ones(form.nu), np.full(form.p, 0.5)])
    y = form.lift(x, snap.z0)
    good = np.max(np.abs((snap.R @ x - snap.b) - (form.Rs @ y - form.bs)))
    bad = np.max(np.abs((snap.R @ x - snap.b) - (form.Rs @ y - snap.b)))
    assert good < EXACT_TOL
    assert bad > 1e-3
