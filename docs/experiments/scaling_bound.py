#!/usr/bin/env python3
"""How fast can the path be taken, with the whole motion known? An offline bound (issue 13).

Table I's X2 rows ask s_mean to be at least the paper's minus 0.05, with e_max at most the
paper's. This script asks what a controller that knew the whole motion could reach on this
robot: the TCP on x(sigma), the timing law's rate s = d sigma / dt in [0, 1], every joint
within its position, velocity and acceleration bounds (and, with --torque, its effort
limits), from the run's start at rest. On knots sigma_k = k T_tot / (N - 1) of the nominal
time, the joints q_k and the wall-time steps h_k = t_(k+1) - t_k are the unknowns
(direct transcription):

    min_(q, h)  t_reach = sum_k h_k
    s.t.   |p(q_k) - x(sigma_k)|_inf <= tol / sqrt(3)     (k >= 1; so |.|_2 <= tol)
           h_k >= sigma_(k+1) - sigma_k                    (s <= 1)
           Q_min <= q_k <= Q_max,  q_0 the run's start
           |v_(k+1/2)| <= Qd_max,   v_(k+1/2) = (q_(k+1) - q_k) / h_k   (as h-weighted rows)
           |a_k| <= Qdd_max,        a_k = 2 (v_(k+1/2) - v_(k-1/2)) / (h_k + h_(k-1)),
                                    v_(-1/2) = 0, h_(-1) = h_0 (from rest)
           |M(q_k) a_k + h(q_k, v_k)| <= tau_max           (--torque; v_k the mean of the two)

by sequential linear programming (HiGHS through scipy), as docs/experiments/elbow_bound.py:
p, a and the torque linearised about the last iterate (M and the bias held at it), a trust
region on the step (rho rad on each joint, rho h_k on each step), halved when a step does not
lower the merit t_reach + VIOLATION_WEIGHT sum(violations) (the path's beyond tol over
TASK_TOL, the velocity's, acceleration's and torque's over their bounds) or leaves the path by
more than TASK_TOL. Each step is projected back onto the path (Gauss-Newton, knot by knot)
before it is judged, and the last programs (POLISH) correct what the linearisation left. The
path rows are elastic, so every program is feasible from the last iterate. It starts from the
run's own motion, interpolated at the knots.

s_mean over the paper's window (sigma < T_tot) is sum_k s_k T / (N_w T) = T_tot / t_reach. The
bound is a local optimum: a motion that reaches it exists (its residual path error and limit
ratios are printed), so a bound above a row's target proves the row reachable on this robot;
a bound below it is what this search found, not a proof that no motion does better. The jerk
bound and the rest after the path are left out.

    .venv/bin/python docs/experiments/scaling_bound.py X2:2:1 [X2:0.8:2 ...] [--tol 2.8e-4]
        [--torque] [--method predictive-p3] [--formulation weighted] [--knots 400]

A case is path:T_tot:seed (the paper's X1 or X2). Prints, per case, s_mean of the run (its
metric), the bound's, the bound's largest path error, |a| / Qdd_max, |v| / Qd_max and
|tau| / tau_max.
"""
import argparse
import sys

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from predictive_ik.evaluation.experiment import resolve_path, run, RunSpec
from predictive_ik.paths import Trajectory

#: Weight of the violations in the merit [s per unit of violation, see the module doc].
VIOLATION_WEIGHT = 0.01
#: Weight of the elastic path rows' excess in the programs [s/m].
PATH_WEIGHT = 1e4
#: Trust regions of the last programs, tried in turn: each keeps a step that lowers the
#: violations the last steps left.
POLISH = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
#: Largest path error beyond tol a step may leave [m]; also the path violation's unit.
TASK_TOL = 1e-3
#: First trust region: rho [rad] on each joint's step, rho h_k [s] on each wall-time step.
TRUST0 = 0.05
#: The iteration stops when the trust region is below this.
TRUST_MIN = 1e-5
#: Gauss-Newton sweeps of the projection onto the path after each step.
PROJECTION_SWEEPS = 2


class ScalingBound:
    """The problem of the module doc: knots sigma (N,), first guess q (N, n) and h (N - 1,)."""

    def __init__(self, kin, traj, sigma, q, h, robot, tol=0.0, tau_max=None):
        """robot: RobotConfig (q_min, q_max, qd_max, qdd_max); tau_max: (n,) [N m] or None."""
        self.kin = kin
        self.sigma = np.asarray(sigma, dtype=float)
        self.x = traj.sample(self.sigma)[0]
        self.q = np.array(q, dtype=float)
        self.N, self.n = self.q.shape
        self.dsigma = np.diff(self.sigma)
        self.h = np.maximum(np.array(h, dtype=float), self.dsigma)
        self.eps = float(tol) / np.sqrt(3.0)
        self.q_lo = np.asarray(robot.q_min, dtype=float)
        self.q_hi = np.asarray(robot.q_max, dtype=float)
        self.qd_max = np.asarray(robot.qd_max, dtype=float)
        self.qdd_max = np.asarray(robot.qdd_max, dtype=float)
        self.tau_max = None if tau_max is None else np.asarray(tau_max, dtype=float)
        # the programs' constant parts: q_(k+1) - q_k, Qd_max h_k, the bounds knot by knot
        N, n = self.N, self.n
        band = sparse.diags([-np.ones(N - 1), np.ones(N - 1)], [0, 1], shape=(N - 1, N))
        self._D1 = sparse.kron(band, sparse.identity(n), format='csr')
        self._Hq = sparse.kron(sparse.identity(N - 1), self.qd_max.reshape(n, 1), format='csr')
        self._qd_tile = np.tile(self.qd_max, N - 1)
        self._qdd_tile = np.tile(self.qdd_max, N - 1)
        self._tau_tile = None if tau_max is None else np.tile(self.tau_max, N - 1)

    # -- the motion's quantities -------------------------------------------------------------
    def velocities(self, q, h) -> np.ndarray:
        """v_(k+1/2) = (q_(k+1) - q_k) / h_k [rad/s], (N - 1, n)."""
        return np.diff(q, axis=0) / h[:, None]

    def accelerations(self, q, h) -> np.ndarray:
        """a_k of the module doc at knots 0..N-2 [rad/s^2], (N - 1, n)."""
        v = self.velocities(q, h)
        v_prev = np.vstack([np.zeros((1, self.n)), v[:-1]])
        h_prev = np.concatenate([h[:1], h[:-1]])
        return 2.0 * (v - v_prev) / (h + h_prev)[:, None]

    def torques(self, q, h):
        """Return (M_k (N-1, n, n), tau_k (N-1, n)) at knots 0..N-2 (inverse dynamics)."""
        v = self.velocities(q, h)
        vk = 0.5 * (np.vstack([np.zeros((1, self.n)), v[:-1]]) + v)
        a = self.accelerations(q, h)
        M = np.array([self.kin.mass_matrix(q[k]) for k in range(self.N - 1)])
        tau = np.array([self.kin.inverse_dynamics(q[k], vk[k], a[k])
                        for k in range(self.N - 1)])
        return M, tau

    def residual(self, q):
        """Return (r_k = p(q_k) - x(sigma_k) (N, 3), dp/dq (N, 3, n))."""
        p = np.array([self.kin.tcp(qk) for qk in q])
        J = np.array([self.kin.tcp_jacobian(qk) for qk in q])
        return p - self.x, J

    def violations(self, q, h, r) -> np.ndarray:
        """Return each knot's violation [-], (N,).

        The path error beyond tol over TASK_TOL, plus the sum over the joints of
        (|a| - Qdd)^+ / Qdd, (|v| - Qd)^+ / Qd and (--torque) (|tau| - tau_max)^+ / tau_max.
        """
        out = np.maximum(np.max(np.abs(r), axis=1) - self.eps, 0.0) / TASK_TOL
        a = self.accelerations(q, h)
        out[:-1] += np.sum(np.maximum(np.abs(a) - self.qdd_max, 0.0) / self.qdd_max, axis=1)
        v = self.velocities(q, h)
        out[:-1] += np.sum(np.maximum(np.abs(v) - self.qd_max, 0.0) / self.qd_max, axis=1)
        if self.tau_max is not None:
            tau = self.torques(q, h)[1]
            out[:-1] += np.sum(np.maximum(np.abs(tau) - self.tau_max, 0.0) / self.tau_max,
                               axis=1)
        return out

    def merit(self, q, h, r) -> float:
        """t_reach + VIOLATION_WEIGHT sum(violations) [s]."""
        return float(np.sum(h) + VIOLATION_WEIGHT * np.sum(self.violations(q, h, r)))

    # -- one linear program ------------------------------------------------------------------
    def _acceleration_jacobian(self, q, h) -> sparse.csr_matrix:
        """Return d a / d (q, h) at (q, h), ((N - 1) n, N n + N - 1), a_k's rows by joint."""
        N, n = self.N, self.n
        v = self.velocities(q, h)
        h_prev = np.concatenate([h[:1], h[:-1]])
        w = 2.0 / (h + h_prev)                       # (N - 1,)
        a = self.accelerations(q, h)
        rows, cols, vals = [], [], []
        ridx = np.arange((N - 1) * n).reshape(N - 1, n)
        qidx = np.arange(N * n).reshape(N, n)
        hcol = N * n + np.arange(N - 1)
        k = np.arange(N - 1)
        # a_k = w_k (v_k - v_(k-1)),  v_k = (q_(k+1) - q_k) / h_k
        for dk, coef in ((1, w[:, None] / h[:, None]), (0, -w[:, None] / h[:, None])):
            rows.append(ridx.ravel())
            cols.append(qidx[k + dk].ravel())
            vals.append(np.broadcast_to(coef, (N - 1, n)).ravel())
        kk = k[1:]                                   # v_(k-1) exists for k >= 1
        c_prev = (w[kk] / h[kk - 1])[:, None]
        for dk, coef in ((0, -c_prev), (-1, c_prev)):
            rows.append(ridx[kk].ravel())
            cols.append(qidx[kk + dk].ravel())
            vals.append(np.broadcast_to(coef, (N - 2, n)).ravel())
        # d a_k / d h_k = -w_k v_k / h_k - a_k w_k / 2 (h_0 counts twice at k = 0: h_(-1) = h_0)
        dh_k = -(w / h)[:, None] * v - 0.5 * w[:, None] * a
        dh_k[0] -= 0.5 * w[0] * a[0]
        rows.append(ridx.ravel())
        cols.append(np.repeat(hcol, n))
        vals.append(dh_k.ravel())
        # d a_k / d h_(k-1) = w_k v_(k-1) / h_(k-1) - a_k w_k / 2  (k >= 1)
        dh_p = (w[kk] / h[kk - 1])[:, None] * v[kk - 1] - 0.5 * w[kk][:, None] * a[kk]
        rows.append(ridx[kk].ravel())
        cols.append(np.repeat(hcol[kk - 1], n))
        vals.append(dh_p.ravel())
        return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                         np.concatenate(cols))),
                                 shape=((N - 1) * n, N * n + N - 1))

    def step(self, q, h, r, J, rho, clip=False):
        """Solve the linear program about (q, h) with trust region rho; (dq, dh) or None.

        Variables: dq (N n), dh (N - 1), the path rows' excess e+ and e- (3 (N - 1) each).
        The limit rows ask a violation of the iterate to be corrected; with clip, only not to
        grow (the program is then feasible at 0).
        """
        fix = (lambda b: np.maximum(b, 0.0)) if clip else (lambda b: b)
        N, n, m = self.N, self.n, 3 * (self.N - 1)
        nx = N * n + N - 1
        eye = sparse.identity(m)
        # path rows, k >= 1: -eps <= r_k + J_k dq_k - e+ + e- <= eps
        P = sparse.hstack([sparse.csr_matrix((m, n)),
                           sparse.block_diag([J[k] for k in range(1, N)]),
                           sparse.csr_matrix((m, N - 1)), -eye, eye])
        rr = r[1:].ravel()
        rows, rhs = [P, -P], [self.eps - rr, self.eps + rr]
        ze = sparse.csr_matrix(((N - 1) * n, 2 * m))
        # velocity rows: +-(q_(k+1) - q_k) - Qd_max h_k <= 0 (linear, exact)
        dq_now = np.diff(q, axis=0).ravel()
        lim_now = np.repeat(h, n) * self._qd_tile
        for sign in (1.0, -1.0):
            rows.append(sparse.hstack([sign * self._D1, -self._Hq, ze]))
            rhs.append(fix(lim_now - sign * dq_now))
        # acceleration rows (and torque rows): linearised
        A = self._acceleration_jacobian(q, h)
        a = self.accelerations(q, h).ravel()
        lin = [(A, a, self._qdd_tile)]
        if self.tau_max is not None:
            M, tau = self.torques(q, h)
            lin.append((sparse.block_diag(list(M)) @ A, tau.ravel(), self._tau_tile))
        for G, g, g_max in lin:
            for sign in (1.0, -1.0):
                rows.append(sparse.hstack([sign * G, ze]))
                rhs.append(fix(g_max - sign * g))
        A_ub = sparse.vstack(rows, format='csr')
        b_ub = np.concatenate(rhs)
        lo = np.maximum(self.q_lo - q, -rho)
        hi = np.minimum(self.q_hi - q, rho)
        lo[0], hi[0] = 0.0, 0.0                       # q_0: the run's start
        h_lo = np.maximum(self.dsigma - h, -rho * h)  # s <= 1
        bounds = np.vstack([
            np.column_stack([np.minimum(lo, 0.0).ravel(), np.maximum(hi, 0.0).ravel()]),
            np.column_stack([np.minimum(h_lo, 0.0), rho * h]),
            np.column_stack([np.zeros(2 * m), np.full(2 * m, np.inf)])])
        c = np.concatenate([np.zeros(N * n), np.ones(N - 1), np.full(2 * m, PATH_WEIGHT)])
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method='highs')
        if res.status != 0:
            return None
        return res.x[:N * n].reshape(N, n), res.x[N * n:nx]

    def project(self, q, sweeps: int = PROJECTION_SWEEPS):
        """Gauss-Newton onto the path, knot by knot: q_k -= J_k^+ (r_k - clip(r_k, +-eps)).

        k >= 1 (q_0 is the start); returns (q, r, J) at the projected knots.
        """
        q = q.copy()
        r, J = self.residual(q)
        for _ in range(sweeps):
            over = r - np.clip(r, -self.eps, self.eps)
            over[0] = 0.0
            lam = np.linalg.solve(J @ np.transpose(J, (0, 2, 1)), over[..., None])[..., 0]
            q -= np.einsum('kij,ki->kj', J, lam)
            np.clip(q, self.q_lo, self.q_hi, out=q)
            r, J = self.residual(q)
        return q, r, J

    def _trial(self, q, h, r, J, rho, clip):
        """One program and the projection of its step: (q, h, r, J) or None."""
        out = self.step(q, h, r, J, rho, clip)
        if out is None and not clip:
            out = self.step(q, h, r, J, rho, True)
        if out is None:
            return None
        q_t, r_t, J_t = self.project(q + out[0])
        return q_t, np.maximum(h + out[1], self.dsigma), r_t, J_t

    def solve(self, iters: int = 250):
        """Iterate from the first guess; return (t_reach of the first guess, of the bound)."""
        h = self.h.copy()
        t0 = float(np.sum(h))
        q, r, J = self.project(self.q)
        rho = TRUST0
        for _ in range(iters):
            if rho < TRUST_MIN:
                break
            trial = self._trial(q, h, r, J, rho, clip=False)
            if trial is not None and self.merit(*trial[:3]) < self.merit(q, h, r) and \
                    np.max(np.abs(trial[2])) <= self.eps + TASK_TOL:
                q, h, r, J = trial
                rho = min(2.0 * rho, 0.5)
            else:
                rho *= 0.5
        for rho in POLISH:
            trial = self._trial(q, h, r, J, rho, clip=False)
            if trial is not None and \
                    np.sum(self.violations(*trial[:3])) < np.sum(self.violations(q, h, r)):
                q, h, r, J = trial
        self.q, self.h, self.r = q, h, r
        return t0, float(np.sum(h))

    def report(self) -> dict:
        """Largest path error [m] and limit ratios of the last solution."""
        out = {'path_error': float(np.max(np.linalg.norm(self.r, axis=1))),
               'acceleration': float(np.max(np.abs(self.accelerations(self.q, self.h))
                                            / self.qdd_max)),
               'velocity': float(np.max(np.abs(self.velocities(self.q, self.h))
                                        / self.qd_max)),
               'torque': float('nan')}
        if self.tau_max is not None:
            out['torque'] = float(np.max(np.abs(self.torques(self.q, self.h)[1])
                                         / self.tau_max))
        return out


def first_guess(log: dict, t_tot: float, knots: int):
    """Return the run's motion at sigma_k = k T_tot / (knots - 1): sigma, q (N, n), h (N - 1,).

    t_k and q_k are interpolated in the run's log (sigma made strictly increasing where the
    run stood, s = 0, by 1e-12 s a tick).
    """
    sig_run = np.asarray(log['sigma'], dtype=float)
    sig_run = sig_run + 1e-12 * np.arange(len(sig_run))
    sigma = np.linspace(0.0, t_tot, knots)
    t = np.interp(sigma, sig_run, log['t'])
    q = np.column_stack([np.interp(t, log['t'], log['q'][:, j])
                         for j in range(log['q'].shape[1])])
    return sigma, q, np.diff(t)


def plot(file, case, log, bounds) -> None:
    """Plot s over sigma of the run (its ticks) and of the bounds (their knots' steps).

    bounds: ((label, ScalingBound), ...).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    name, t_tot, seed = case.split(':')
    T = float(t_tot)
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    win = log['sigma'] < T
    ax.plot(log['sigma'][win], log['s'][win], 'C0',
            label=f'the run (s_mean {np.mean(log["s"][win]):.3f})')
    for (label, b), style in zip(bounds, ('C3--', 'C1-.')):
        mid = 0.5 * (b.sigma[1:] + b.sigma[:-1])
        ax.plot(mid, b.dsigma / b.h, style, label=f'{label} (s_mean {T / np.sum(b.h):.3f})')
    ax.set_xlabel('nominal time sigma [s]')
    ax.set_ylabel('s = d sigma / dt')
    ax.set_ylim(0.0, 1.05)
    ax.set_title(f'{name} at T_tot = {T:g} s, seed {seed}: s of the run and of the offline '
                 'bound (path held exactly)', fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(loc='lower right', fontsize=8)
    fig.tight_layout()
    fig.savefig(file, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('cases', nargs='+', help='path:T_tot:seed, e.g. X2:2:1')
    ap.add_argument('--method', default='shipped', help='the run the search starts from')
    ap.add_argument('--formulation', default='weighted', help='weighted (shipped) | hierarchical')
    ap.add_argument('--knots', type=int, default=400, help='knots N over sigma in [0, T_tot]')
    ap.add_argument('--iters', type=int, default=250)
    ap.add_argument('--tol', type=float, default=0.0, help='|p - x(sigma)| allowed [m]')
    ap.add_argument('--torque', action='store_true', help="the URDF's effort limits too")
    ap.add_argument('--plot', help='PNG of s over sigma of the first case: the run, the bound')
    args = ap.parse_args(argv)
    from predictive_ik import load_config
    from predictive_ik.robot.kinematics import default_kinematics
    cfg = load_config()
    kin = default_kinematics(cfg)
    tau_max = np.asarray(kin.effort_limit, dtype=float) if args.torque else None
    print('case        method          s_mean: run  guess  bound   |p - x| [m]  '
          '|a|/Qdd  |v|/Qd  |tau|/tau_max')
    for case in args.cases:
        name, t_tot, seed = case.split(':')
        spec = RunSpec(name, float(t_tot), args.method, int(seed), formulation=args.formulation)
        r = run(spec)
        T = float(t_tot)
        traj = Trajectory(resolve_path(spec).path, T)
        sigma, q, h = first_guess(r.log, T, args.knots)
        prob = ScalingBound(kin, traj, sigma, q, h, cfg.robot, args.tol, tau_max)
        t0, t_b = prob.solve(args.iters)
        rep = prob.report()
        print(f'{case:11s} {args.method:14s} {r.metrics["s_mean"]:12.3f}  {T / t0:5.3f}  '
              f'{T / t_b:5.3f}  {rep["path_error"]:11.2e}  {rep["acceleration"]:7.4f}  '
              f'{rep["velocity"]:6.4f}  {rep["torque"]:13.4f}', flush=True)
        if args.plot and case == args.cases[0]:
            plot(args.plot, case, r.log,
                 [('bound, effort limits too' if args.torque else 'bound', prob)])
    return 0


if __name__ == '__main__':
    sys.exit(main())
