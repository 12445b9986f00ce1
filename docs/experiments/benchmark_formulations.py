#!/usr/bin/env python3
"""The condensed QP of the core against the sparse state-space QP (issue 3, item 6).

An experiment whose decision is taken (the condensed form is kept, DAQP is the default back
end; docs/solver.md gives the figures); kept so that those figures can be made again.

Both forms are the same weighted problem (21) of one tick:

condensed (core/formulation.py): x = [u (c moves x n joints), s (p)]; the joint states at the
    instants are eliminated, q^(d)(tau_i) = Ls[d] z0 + Fs[d] u (14).
sparse: y = [u, s, X], X[i, d, k] = q_k^(d)(tau_i) (d < r) kept as variables and tied by the
    exact integrator steps between the instants (equality rows),
        X_i = Phi(tau_i - tau_{i-1}) X_{i-1} + G_i u,   X_0 = z0 (goes into the bounds),
    with the moves held piecewise constant as in ``make_horizon`` (move j on
    [tbar_{j-1}, tbar_j), the last one held). The limits (22) become simple bounds on X, the
    viability (26) rows qd - alpha q on X, and every residual row that is a state quantity,
    g' q^(d)(tau_i) (task J_i qd_i, elbow Je_i qd_i, the velocity part of w4), moves from u
    onto X with its target shifted by g' Ls[d] z0.

The script runs the shipped controller on X1, records the condensed QP of every tick from
``--start`` on, builds the sparse QP of the same tick, checks that the two agree (residuals,
constraint slacks, cost on random dynamically consistent points; optimum with DAQP on both), then
times the back ends of the core (``OsqpBackend``, ``DaqpBackend``) on both forms: values written,
then ``solve`` (index-map gather, ``update(Px, q, l, u)`` for OSQP, warm-started, pattern set up
once; A is constant in both forms of (21)).

    .venv/bin/python docs/experiments/benchmark_formulations.py [--ticks 600] [--start 100]

The exact reference is the condensed problem solved by DAQP (primal tolerance 1e-9).
"""
import os

if __name__ == '__main__':
    #: One BLAS thread: on the 2 shared cores a threaded product of the 84-variable form took
    #: 10-30 ms instead of 0.3 ms (measured); set before numpy is imported.
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import argparse  # noqa: E402,I100 - os first: BLAS threads are set before numpy
import dataclasses  # noqa: E402
import gc  # noqa: E402
import time  # noqa: E402
from typing import NamedTuple  # noqa: E402

import numpy as np  # noqa: E402

from predictive_ik import load_config  # noqa: E402
from predictive_ik.core import make_controller  # noqa: E402
from predictive_ik.core.certificate import kkt_certificate  # noqa: E402
from predictive_ik.core.formulation import BOUND_MARGIN  # noqa: E402
from predictive_ik.core.horizon import transition  # noqa: E402
from predictive_ik.core.qp import DaqpBackend, OsqpBackend, QPData  # noqa: E402
from predictive_ik.paths import path_x1, Trajectory  # noqa: E402
from predictive_ik.robot.kinematics import default_kinematics  # noqa: E402
from predictive_ik.robot.static_ik import static_ik  # noqa: E402

#: Ticks run and the first tick recorded (the start-up transient is skipped).
DEFAULT_TICKS = 600
DEFAULT_START = 100
#: Timed passes over the snapshots; a snapshot's time is its least (the cores are shared).
DEFAULT_PASSES = 3
#: OSQP tolerances of the timed runs (the shipped config's), no time limit.
BENCH_EPS = 1e-5
#: Weight of rho ||A_eq y - b_eq||^2 added to the sparse cost for DAQP: it is 0 on the dynamics,
#: so the optimum is unchanged, and it makes the Hessian definite (X_q is not in the cost, and
#: a dual active-set solver factorises P). Order of the smallest weights of (21) x horizon^-2.
EQUALITY_PENALTY = 1.0


class Snapshot(NamedTuple):
    """One tick's condensed QP (weighted form (21)) and the state it was built from."""

    z0: np.ndarray      # (n, r) state before the tick
    P: np.ndarray       # (nv, nv)
    q: np.ndarray       # (nv,)
    l: np.ndarray       # (nc,)
    u: np.ndarray       # (nc,)
    R: np.ndarray       # stacked residual rows of all levels
    b: np.ndarray       # their targets
    w: np.ndarray       # row weights: P = R' diag(w) R, q = -R' diag(w) b


def row_weights(qp, weights) -> np.ndarray:
    """Weight of every row of qp.R for the weighted form (21)."""
    w = np.zeros(qp.R.shape[0])
    for name, rows in qp.level_rows.items():
        w[rows] = weights.get(name, 0.0)
    return w


def record(ctl, ticks: int, start: int):
    """Step ctl ``ticks`` times; from tick ``start`` on keep the tick's QP (before/after)."""
    snaps = []
    w = row_weights(ctl.qp, ctl.weights)
    for k in range(ticks):
        z0 = ctl.z.copy()
        ctl.step()
        if k >= start and ctl.trajectory is not None:
            d = ctl.qp.data
            snaps.append(Snapshot(z0, d.P.copy(), d.q.copy(), d.l.copy(), d.u.copy(),
                                  ctl.qp.R.copy(), ctl.qp.b.copy(), w))
    return snaps


def segment_maps(h):
    """Exact steps between consecutive instants: X_i = Phi_i X_{i-1} + G_i u (tau_0 = 0).

    Returns (Phi (p, r, r), G (p, r, c)); move j is held on [tbar_{j-1}, tbar_j), the last one
    from tbar_{c-2} on (the semantics of ``make_horizon``).
    """
    r, p, c = h.order, h.p, h.c
    starts = np.concatenate(([0.0], h.tbar[:-1]))
    ends = np.concatenate((h.tbar[:-1], [np.inf]))
    phis, gs = np.zeros((p, r, r)), np.zeros((p, r, c))
    t_prev = 0.0
    for i, t in enumerate(h.tau):
        m = np.zeros((r, r + c))
        m[:, :r] = np.eye(r)
        for j in range(c):
            a, b = max(starts[j], t_prev), min(ends[j], t)
            if b > a:
                phi, gamma = transition(b - a, r)
                m = phi @ m
                m[:, r + j] += gamma
        phis[i], gs[i] = m[:, :r], m[:, r:]
        t_prev = t
    return phis, gs


class SparseForm:
    """The sparse state-space QP of a ``PredictiveQP`` (weighted form), fixed pattern.

    Args:
        qp: the core's condensed QP (structure, horizon, limits, level rows).
        equality_penalty: rho of rho ||A_eq y - b_eq||^2 added to the cost (0 on the dynamics).
    """

    def __init__(self, qp, equality_penalty: float = 0.0):
        h, lim = qp.h, qp.limits
        n, r, p, c = qp.n, qp.r, qp.p, qp.c
        self.qp, self.n, self.r, self.p, self.c = qp, n, r, p, c
        self.nu, self.nx = qp.nu, qp.nv             # u and [u, s] sizes
        self.ny = qp.nv + p * r * n
        self.rho = equality_penalty
        self.phis, self.gs = segment_maps(h)
        # X[i, d, k] -> column of y
        self.xcol = (qp.nv + np.arange(p * r * n)).reshape(p, r, n)

        # ---- residual rows that are state quantities g' q^(d)(tau_i) ----
        rows, ds, insts = [], [], []

        def state_block(block, d, inst):
            rows.append(np.arange(block.start, block.stop))
            ds.append(np.full(block.stop - block.start, d))
            insts.append(inst)
        lv = qp.level_rows
        state_block(lv['task'], 1, np.repeat(np.arange(p), qp.m))
        if qp.secondary == 'elbow_height':
            state_block(lv['secondary'], 1, np.arange(p))
        elif qp.secondary == 'joint_range':
            state_block(lv['secondary'], 1, np.repeat(np.arange(p), n))
        if r >= 2:
            vel = qp._vel_rows                           # w4's qd(tau) rows
            state_block(slice(lv['smoothing'].start + vel.start,
                              lv['smoothing'].start + vel.stop), 1, np.repeat(np.arange(p), n))
        self.s_rows = np.concatenate(rows)
        self.s_d = np.concatenate(ds)
        self.s_inst = np.concatenate(insts)
        nr = qp.R.shape[0]
        self.plain = np.setdiff1d(np.arange(nr), self.s_rows)    # rows kept on (u, s)
        fs = np.stack(qp.Fs[:r])                                 # (r, p, c)
        ls = np.stack(qp.Ls[:r])                                 # (r, p, r)
        f_row = fs[self.s_d, self.s_inst]                        # (ns, c)
        self._j0 = np.argmax(np.abs(f_row), axis=1)              # move used to read g
        self._f0 = f_row[np.arange(f_row.shape[0]), self._j0]
        self._f_row = f_row
        self._l_row = ls[self.s_d, self.s_inst]                  # (ns, r)
        self._xcols = self.xcol[self.s_inst, self.s_d]           # (ns, n)

        # structural non-zeros of the sparse residual matrix
        r_mask = np.zeros((nr, self.ny), dtype=bool)
        r_mask[self.plain, :qp.nv] = qp.R[self.plain] != 0.0     # constant rows
        r_mask[self.s_rows[:, None], self._xcols] = True
        task = np.arange(lv['task'].start, lv['task'].stop)
        r_mask[task, qp.nu + np.repeat(np.arange(p), qp.m)] = True
        self.Rs = np.zeros((nr, self.ny))
        self.bs = np.zeros(nr)
        self._r_mask = r_mask

        # ---- constraints: [I (bounds on u, s, X); viability (26); dynamics] ----
        blocks = [np.eye(self.ny)]
        alpha, beta, gamma, delta = lim.viability()
        if r >= 2:
            pairs = [(alpha, delta + BOUND_MARGIN, beta - BOUND_MARGIN)] \
                if np.allclose(alpha, gamma) else [
                    (alpha, -np.inf, beta - BOUND_MARGIN), (gamma, delta + BOUND_MARGIN, np.inf)]
        else:
            pairs = []
        via_lo, via_hi = [], []
        for slope, lo, hi in pairs:                  # qd - slope q at every instant
            blk = np.zeros((p * n, self.ny))
            rr = np.arange(p * n)
            blk[rr, self.xcol[:, 1].ravel()] = 1.0
            blk[rr, self.xcol[:, 0].ravel()] = -np.tile(slope, p)
            blocks.append(blk)
            via_lo.append(np.broadcast_to(lo, (p, n)).ravel())
            via_hi.append(np.broadcast_to(hi, (p, n)).ravel())
        self.n_via = len(pairs) * p * n
        # s_i - s_1 <= 0 (NO_PLANNED_SPEEDUP of core/formulation.py), as in the condensed QP
        speedup = qp.speedup_rows
        self.n_speedup = speedup.stop - speedup.start
        if self.n_speedup:
            blk = np.zeros((self.n_speedup, self.ny))
            blk[:, qp.nu:qp.nv] = qp.data.A[speedup, qp.nu:qp.nv]
            blocks.append(blk)
        dyn = np.zeros((p * r * n, self.ny))
        eye = np.eye(n)
        for i in range(p):
            for d in range(r):
                rr = slice((i * r + d) * n, (i * r + d + 1) * n)
                dyn[rr, self.xcol[i, d]] = eye
                if i > 0:
                    for e in range(r):
                        dyn[rr, self.xcol[i - 1, e]] -= self.phis[i][d, e] * eye
                for j in range(c):
                    dyn[rr, j * n:(j + 1) * n] -= self.gs[i][d, j] * eye
        blocks.append(dyn)
        A = np.vstack(blocks)
        self.eq_rows = slice(A.shape[0] - dyn.shape[0], A.shape[0])
        self.A_eq = dyn
        self.b_eq = np.zeros(dyn.shape[0])
        self._b_eq0 = self.b_eq[:r * n].reshape(r, n)            # first instant: Phi_1 z0
        p_mask = (r_mask.T.astype(float) @ r_mask.astype(float)) > 0.0
        if self.rho > 0.0:
            p_mask |= (np.abs(dyn.T) @ np.abs(dyn)) > 0.0
            self._AtA_eq = dyn.T @ dyn
        self.data = QPData(p_mask, A != 0.0)
        self.data.A[:] = A
        self.data.n_bounds = self.ny
        lo_x = np.broadcast_to((lim.lower[:r] + BOUND_MARGIN)[None], (p, r, n))
        hi_x = np.broadcast_to((lim.upper[:r] - BOUND_MARGIN)[None], (p, r, n))
        self.data.l[qp.nv:self.ny] = lo_x.ravel()
        self.data.u[qp.nv:self.ny] = hi_x.ravel()
        if pairs:
            self.data.l[self.ny:self.ny + self.n_via] = np.concatenate(via_lo)
            self.data.u[self.ny:self.ny + self.n_via] = np.concatenate(via_hi)
        rows = slice(self.ny + self.n_via, self.ny + self.n_via + self.n_speedup)
        self.data.l[rows] = -np.inf
        self.data.u[rows] = 0.0
        self._pmask_full = self.data.p_pattern.toarray() != 0.0
        self._pmask_full |= self._pmask_full.T
        self._varying_blocks(r_mask)

    def _varying_blocks(self, r_mask) -> None:
        """Build the index maps of the cost's varying part.

        The task (and elbow) rows of instant i touch only the columns [X[i, 1, :], s_i], so
        P = P_const + sum_i B_i' W_i B_i (n + 1 square blocks, disjoint); every other residual
        row has constant values.
        """
        qp, p, n = self.qp, self.p, self.n
        lv = qp.level_rows
        per = [np.arange(lv['task'].start, lv['task'].stop).reshape(p, qp.m)]
        if qp.secondary == 'elbow_height':
            per.append(np.arange(lv['secondary'].start, lv['secondary'].stop).reshape(p, 1))
        rows = np.hstack(per)                                       # (p, mv)
        cols = np.hstack([self.xcol[:, 1], qp.nu + np.arange(p)[:, None]])   # (p, n + 1)
        self._var_rows = rows.ravel()
        self._const_rows = np.setdiff1d(np.arange(r_mask.shape[0]), self._var_rows)
        self._blk_flat = rows[:, :, None] * self.ny + cols[:, None, :]        # into Rs
        self._p_flat = (cols[:, :, None] * self.ny + cols[:, None, :]).ravel()  # into P
        self._B = np.zeros(self._blk_flat.shape)
        self._BW = np.zeros_like(self._B)
        self._blkP = np.zeros((p, n + 1, n + 1))
        self._wb = np.zeros(r_mask.shape[0])
        self._P_const = None
        assert not r_mask[self._var_rows][:, np.setdiff1d(np.arange(self.ny), cols)].any()

    def assemble(self, w: np.ndarray) -> None:
        """P = R_s' W R_s (constant rows cached, varying blocks per instant), q = -R_s' W b_s."""
        d = self.data
        if self._P_const is None:
            rc = self.Rs[self._const_rows]
            self._P_const = (rc * w[self._const_rows, None]).T @ rc
            if self.rho > 0.0:
                self._P_const += self.rho * self._AtA_eq
            self._w_blk = w[self._var_rows].reshape(self._B.shape[:2])[:, :, None]
        np.take(self.Rs, self._blk_flat, out=self._B)
        np.multiply(self._B, self._w_blk, out=self._BW)
        np.matmul(self._BW.transpose(0, 2, 1), self._B, out=self._blkP)
        d.P[:] = self._P_const
        d.P.flat[self._p_flat] += self._blkP.ravel()
        np.multiply(self.bs, w, out=self._wb)
        np.matmul(self.Rs.T, self._wb, out=d.q)
        np.negative(d.q, out=d.q)
        if self.rho > 0.0:
            d.q -= self.rho * (self.A_eq.T @ self.b_eq)

    def dense_cost(self, w: np.ndarray):
        """(P, q) of the sparse residuals by dense products (reference for ``assemble``)."""
        RW = self.Rs * w[:, None]
        P, q = RW.T @ self.Rs, -RW.T @ self.bs
        if self.rho > 0.0:
            P = P + self.rho * self._AtA_eq
            q = q - self.rho * (self.A_eq.T @ self.b_eq)
        return P, q

    # ------------------------------------------------------------------ per snapshot
    def map_residuals(self, snap: Snapshot) -> float:
        """Rs, bs from the condensed rows: g read off one move, shifted target.

        Returns the largest |a_u - Fs[d][i] (x) g| over the state rows (0 for a right mapping).
        """
        ns = self.s_rows.size
        au = snap.R[self.s_rows, :self.nu].reshape(ns, self.c, self.n)
        g = au[np.arange(ns), self._j0] / self._f0[:, None]
        self.Rs[:] = 0.0
        self.Rs[self.plain, :self.nx] = snap.R[self.plain]
        self.Rs[self.s_rows, self.nu:self.nx] = snap.R[self.s_rows, self.nu:self.nx]
        self.Rs[self.s_rows[:, None], self._xcols] = g
        free = self._l_row @ snap.z0.T                            # (ns, n): Ls[d][i] z0
        self.bs[:] = snap.b
        self.bs[self.s_rows] += np.einsum('sk,sk->s', g, free)
        return float(np.max(np.abs(au - self._f_row[:, :, None] * g[:, None, :]), initial=0.0))

    def load(self, snap: Snapshot) -> None:
        """Write the snapshot's tick into self.data (P, q, bounds of u, s and X_0)."""
        self.map_residuals(snap)
        d = self.data
        np.matmul(snap.z0, self.phis[0].T, out=self._b_eq0.T)   # X_1 = Phi_1 z0 + G_1 u
        self.assemble(snap.w)
        d.l[:self.nx] = snap.l[:self.nx]
        d.u[:self.nx] = snap.u[:self.nx]
        d.l[self.eq_rows] = self.b_eq
        d.u[self.eq_rows] = self.b_eq

    def lift(self, x: np.ndarray, z0: np.ndarray) -> np.ndarray:
        """Compute y of x = [u, s] by stepping the dynamics from z0."""
        y = np.zeros(self.ny)
        y[:self.nx] = x
        u = x[:self.nu].reshape(self.c, self.n)
        state = z0.T                                              # (r, n)
        for i in range(self.p):
            state = self.phis[i] @ state + self.gs[i] @ u
            y[self.xcol[i]] = state
        return y

    def pattern_leak(self) -> float:
        """Largest |P| outside the fixed pattern (values the gather would drop)."""
        return float(np.max(np.abs(self.data.P[~self._pmask_full]), initial=0.0))


def condensed_data(ctl) -> QPData:
    """Build a QPData with the pattern of the controller's condensed QP (its own storage)."""
    src = ctl.qp.data
    data = QPData(np.ones((src.nv, src.nv), dtype=bool), src.a_pattern.toarray() != 0.0)
    data.A[:] = src.A
    data.n_bounds = src.n_bounds
    return data


def load_condensed(data: QPData, snap: Snapshot) -> None:
    """Write the snapshot's P, q, l, u into data (A is constant in (21))."""
    data.P[:] = snap.P
    data.q[:] = snap.q
    data.l[:] = snap.l
    data.u[:] = snap.u


def condensed_row_map(ctl, form: SparseForm):
    """Return the rows of the condensed A matching the sparse rows after the bounds on u, s.

    (22) for d < r at (i, k) -> bound on X[i, d, k]; (26) -> the viability rows (same order).
    """
    qp, p, r, n = ctl.qp, form.p, form.r, form.n
    cond = qp.nv + np.arange(r * p * n).reshape(r, p, n).transpose(1, 0, 2).ravel()
    sparse = form.xcol.ravel()
    via_c = qp.nv + r * p * n + np.arange(form.n_via)
    via_s = form.ny + np.arange(form.n_via)
    return np.concatenate([cond, via_c]), np.concatenate([sparse, via_s])


def verify(ctl, form: SparseForm, snap: Snapshot, rng, points: int = 4) -> dict:
    """Sparse against condensed on one snapshot, at random dynamically consistent points.

    Returns the largest differences of: the state rows' kron structure, residuals R x - b
    against Rs y - bs, the cost (with constants), the constraint slacks of (22)/(26), the
    dynamics rows, X against Ls z0 + Fs u of the core's horizon, and the values outside the
    pattern of P.
    """
    out = {'kron': form.map_residuals(snap)}
    form.load(snap)
    d = form.data
    rows_c, rows_s = condensed_row_map(ctl, form)
    a_c = ctl.qp.data.A
    qp = ctl.qp
    res = cost = slack = dyn = states = 0.0
    for _ in range(points):
        x = np.concatenate([rng.normal(0.0, 10.0, form.nu), rng.uniform(0.0, 1.0, form.p)])
        y = form.lift(x, snap.z0)
        r_c = snap.R @ x - snap.b
        r_s = form.Rs @ y - form.bs
        res = max(res, np.max(np.abs(r_c - r_s)) / (1.0 + np.max(np.abs(r_c))))
        f_c = 0.5 * x @ snap.P @ x + snap.q @ x + 0.5 * snap.b @ (snap.w * snap.b)
        f_s = 0.5 * y @ d.P @ y + d.q @ y + 0.5 * form.bs @ (snap.w * form.bs)
        if form.rho > 0.0:
            f_s += 0.5 * form.rho * form.b_eq @ form.b_eq
        cost = max(cost, abs(f_c - f_s) / (1.0 + abs(f_c)))
        ax_c, ay_s = a_c[rows_c] @ x, d.A[rows_s] @ y
        for bc, bs_, sign in ((snap.u[rows_c], d.u[rows_s], 1.0),
                              (snap.l[rows_c], d.l[rows_s], -1.0)):
            fin = np.isfinite(bc) | np.isfinite(bs_)
            gap = sign * (bc - ax_c) - sign * (bs_ - ay_s)
            slack = max(slack, np.max(np.abs(gap[fin]), initial=0.0))
        dyn = max(dyn, np.max(np.abs(form.A_eq @ y - form.b_eq)))
        u = x[:form.nu].reshape(form.c, form.n)
        for dd in range(form.r):
            pred = qp.Ls[dd] @ snap.z0.T + qp.Fs[dd] @ u
            states = max(states, np.max(np.abs(pred - y[form.xcol[:, dd]])))
    P_ref, q_ref = form.dense_cost(snap.w)
    assembly = max(np.max(np.abs(d.P - P_ref)) / (1.0 + np.max(np.abs(P_ref))),
                   np.max(np.abs(d.q - q_ref)) / (1.0 + np.max(np.abs(q_ref))))
    out.update(assembly=assembly, residual=res, cost=cost, slack=slack, dynamics=dyn,
               states=states, pattern=form.pattern_leak())
    return out


class Timing(NamedTuple):
    """Per-snapshot solve records of one back end on one form."""

    name: str
    times: np.ndarray      # [s], the least over the passes
    iters: np.ndarray      # of the first pass
    ok: np.ndarray
    x: np.ndarray          # (N, nv) condensed part [u, s] of the solutions (first pass)
    statuses: dict         # status -> count (first pass)


def run_backend(name, backend, data, load, snaps, nx, update_a: bool,
                passes: int = 1) -> Timing:
    """Set up on the first snapshot, then load + solve each snapshot in order (solve timed).

    ``passes`` runs of the sequence; the time of a snapshot is its least (shared cores).
    """
    n = len(snaps)
    times, iters = np.full(n, np.inf), np.zeros(n, dtype=int)
    ok, xs = np.zeros(n, dtype=bool), np.full((n, nx), np.nan)
    statuses = {}
    sol = np.zeros(data.nv)
    load(snaps[0])
    backend.solve(sol, update_a=update_a)
    for rep in range(passes):
        gc.collect()
        gc.disable()
        try:
            for k, snap in enumerate(snaps):
                load(snap)
                t0 = time.perf_counter()
                res = backend.solve(sol, update_a=update_a)
                times[k] = min(times[k], time.perf_counter() - t0)
                if rep == 0:
                    iters[k], ok[k] = res.iterations, res.ok
                    statuses[res.status] = statuses.get(res.status, 0) + 1
                    if res.ok:
                        xs[k] = sol[:nx]
        finally:
            gc.enable()
    return Timing(name, times, iters, ok, xs, statuses)


def time_assembly(ctl, form: SparseForm, snaps, passes: int = 1) -> tuple:
    """Measure the mean time [s] of forming the cost of (21) from the residual rows.

    The core's ``set_weighted_cost`` (dense R' W R, condensed) against
    ``SparseForm.assemble``; a snapshot's time is its least over ``passes``.
    """
    qp = ctl.qp
    keep = qp.R.copy(), qp.b.copy(), qp.data.P.copy(), qp.data.q.copy()
    out = []
    for form_name in ('condensed', 'sparse'):
        best = np.full(len(snaps), np.inf)
        for _ in range(passes):
            for k, s in enumerate(snaps):
                if form_name == 'condensed':
                    qp.R[:], qp.b[:] = s.R, s.b
                    t0 = time.perf_counter()
                    qp.set_weighted_cost(ctl.weights)
                else:
                    form.map_residuals(s)
                    t0 = time.perf_counter()
                    form.assemble(s.w)
                best[k] = min(best[k], time.perf_counter() - t0)
        out.append(best.mean())
    qp.R[:], qp.b[:], qp.data.P[:], qp.data.q[:] = keep
    return tuple(out)


def sizes(data: QPData, n_eq: int) -> str:
    """variables, rows (bounds + general, equalities), nnz of P (upper) and A."""
    return (f'{data.nv:5d} {data.nc:5d} ({data.n_bounds} bounds, {n_eq} eq) '
            f'{data.p_pattern.nnz:7d} {data.a_pattern.nnz:7d}')


def make_case(ticks: int = DEFAULT_TICKS, start: int = DEFAULT_START):
    """Set up the shipped controller on X1, T_tot = 1 s, and its snapshots.

    At p = 3 (the shipped default is p = 5, docs/motion_quality.md): the
    figures of docs/solver.md were measured there. Without the torque rows of
    ik.torque_limits (the sparse form here has none; they came later).
    """
    cfg = load_config().with_ik(instants=3, torque_limits=False)
    kin = default_kinematics(cfg)
    path = path_x1()
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    ctl.start(Trajectory(path, 1.0), static_ik(kin, cfg.robot, path.start))
    return cfg, ctl, record(ctl, ticks, start)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--ticks', type=int, default=DEFAULT_TICKS)
    ap.add_argument('--start', type=int, default=DEFAULT_START)
    ap.add_argument('--passes', type=int, default=DEFAULT_PASSES,
                    help='timed runs of the snapshot sequence (least time per snapshot)')
    args = ap.parse_args(argv)
    cfg, ctl, snaps = make_case(args.ticks, args.start)
    qp = ctl.qp
    print(f'X1, T_tot = 1 s, weighted (21), p = {qp.p}, r = {qp.r}, n = {qp.n}, '
          f'{len(snaps)} snapshots (ticks {args.start}..{args.ticks - 1})')

    # ---- agreement of the two forms ----
    rng = np.random.default_rng(0)
    check = SparseForm(qp)
    worst = {}
    for snap in snaps:
        for key, val in verify(ctl, check, snap, rng, points=2).items():
            worst[key] = max(worst.get(key, 0.0), val)
    print('sparse vs condensed at random dynamically consistent points (max over snapshots):')
    print('  ' + ', '.join(f'{k} {v:.1e}' for k, v in worst.items()))

    # ---- back ends ----
    bench = dataclasses.replace(cfg.solver, time_limit=0.0, eps_abs=BENCH_EPS,
                                eps_rel=BENCH_EPS)
    nx = qp.nv
    cd = condensed_data(ctl)
    sp_osqp = SparseForm(qp)
    sp_daqp = SparseForm(qp, equality_penalty=EQUALITY_PENALTY)
    n_eq = sp_osqp.A_eq.shape[0]
    print(f'\n{"form":10s} {"vars":>5s} {"rows":>5s} {"":22s} {"nnz(P)":>7s} {"nnz(A)":>7s}')
    print(f'{"condensed":10s} {sizes(cd, 0)}')
    print(f'{"sparse":10s} {sizes(sp_osqp.data, n_eq)}')
    print(f'{"sparse+rho":10s} {sizes(sp_daqp.data, n_eq)}   (DAQP: + rho A_eq\'A_eq in P)')

    plain = SparseForm(qp)
    plain.load(snaps[0])
    res = DaqpBackend(plain.data, bench).solve(np.zeros(plain.ny), update_a=True)
    print(f'sparse DAQP without the rho term (P singular in X_q): {res.status}, ok {res.ok}')

    def cond_load(s):
        load_condensed(cd, s)
    cases = [('condensed DAQP', DaqpBackend, cd, cond_load, False),
             ('condensed OSQP', OsqpBackend, cd, cond_load, False),
             ('sparse DAQP', DaqpBackend, sp_daqp.data, sp_daqp.load, True),   # equality rows
             ('sparse OSQP', OsqpBackend, sp_osqp.data, sp_osqp.load, False)]
    runs = [run_backend(name, make(data, bench), data, load, snaps, nx, update_a, args.passes)
            for name, make, data, load, update_a in cases]
    exact = runs[0].x
    n = qp.n
    print('\nper snapshot: values written, then backend.solve (gather, update, solve) [us];'
          ' errors against condensed DAQP')
    print(f'{"solver":15s} {"mean":>7s} {"p99":>7s} {"max":>7s} {"iters":>6s} {"fail":>5s} '
          f'{"|du1|max":>9s} {"|ds|max":>8s} {"cost gap":>9s} {"kkt ok":>7s} {"viol":>8s}')
    for run in runs:
        good = run.ok & runs[0].ok
        du1 = np.max(np.abs(run.x[good, :n] - exact[good, :n]), initial=0.0)
        ds = np.max(np.abs(run.x[good, qp.nu:] - exact[good, qp.nu:]), initial=0.0)
        gap = viol = 0.0
        kkt = 0
        for k in np.flatnonzero(good):
            s, x, xe = snaps[k], run.x[k], exact[k]
            f = 0.5 * x @ s.P @ x + s.q @ x
            fe = 0.5 * xe @ s.P @ xe + s.q @ xe
            gap = max(gap, (f - fe) / (1.0 + abs(fe)))
            ax = cd.A @ x
            viol = max(viol, np.max(np.maximum(ax - s.u, s.l - ax)))
            kkt += kkt_certificate(s.P, s.q, cd.A, s.l, s.u, x).ok
        t = 1e6 * run.times
        print(f'{run.name:15s} {t.mean():7.1f} {np.percentile(t, 99):7.1f} {t.max():7.1f} '
              f'{run.iters.mean():6.1f} {int(np.sum(~run.ok)):5d} {du1:9.1e} {ds:8.1e} '
              f'{gap:9.1e} {kkt:3d}/{good.sum():3d} {viol:8.1e}')
    for run in runs:
        print(f'  {run.name}: ' + ', '.join(f'{k} x{v}' for k, v in run.statuses.items()))
    t_c, t_s = time_assembly(ctl, sp_osqp, snaps, args.passes)
    print(f'\nforming P, q of (21) from the residual rows: condensed (set_weighted_cost) '
          f'{1e6 * t_c:.1f} us, sparse (assemble, by blocks) {1e6 * t_s:.1f} us')
    print('(du1 [rad/s^2], ds [-]; cost gap = (f - f*) / (1 + |f*|) of the condensed cost; '
          'kkt ok = active-set KKT certificate; viol = largest condensed-row excess)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
