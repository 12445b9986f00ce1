#!/usr/bin/env python3
"""How high can the elbow be, with the whole motion known? An offline bound (issue 13).

Table I's secondary-task rows ask the predictive z_elb,mean to be above the local method's by
half the paper's margin. This script asks what any controller could reach on this robot with
the TCP motion of a run held fixed: the same TCP point x_k at the same wall time t_k (so the
same s(t)), the joints within their position, velocity and acceleration bounds, from the
run's start at rest. Over knots k = 0..N-1, Delta apart (a multiple of T), it solves

    max_q  sum_k z_elb(q_k)
    s.t.   p(q_k) = x_k                                   (the run's TCP; k >= 1)
           Q_min <= q_k <= Q_max
           |q_(k+1) - q_k| <= Qd_max Delta                (q_0 fixed)
           |q_(k+1) - 2 q_k + q_(k-1)| <= Qdd_max Delta^2 (q_(-1) = q_0: from rest)

by sequential linear programming (HiGHS through scipy): z and p linearised about the last
iterate, a box trust region on the step, halved when a step does not raise the merit
sum z - MERIT_TASK sum |p - x| or leaves the path by more than TASK_TOL. Each program's
equality rows correct the residual the last step left; the last programs (trust regions
POLISH) take it to the order of 1e-8 m, and the script prints it. It starts from the run's
own joints (its TCP points are theirs), so its value is at least the run's (without
--follow-request, below); it is a local optimum, not a global one.
Torque, the jerk bound and the rest after the path are left out: relaxations, so the bound can
only be higher. HiGHS holds the rows to its feasibility tolerance, 1e-7 rad (of a second
difference: 0.003 rad/s^2 at Delta = 5 ms).

``--follow-request`` adds what the paper's request allows, x2' = |d eta / d sigma| per
nominal second (Section IV; the elbow's own velocity, scaled by s as the TCP's): the elbow may
not rise faster than asked, z_elb(q_(k+1)) - z_elb(q_k) <= eta(sigma_(k+1)) - eta(sigma_k) [m]
(eta of (27), 1 m over the path). The bound is then that of a controller that meets the request
wherever the path lets it and never overshoots it. The run itself rises faster here and there
(w4's own move of the elbow), so these rows are elastic: a rise above the request is
penalised by RISE_WEIGHT N in the program and the merit (no row's multiplier exceeds N), and
the script prints the largest excess left.

    .venv/bin/python docs/experiments/elbow_bound.py X1:1:1 [X1:2:2 ...] [--follow-request]
        [--method shipped] [--formulation weighted] [--knot 0.005] [--plot FILE.png]

A case is path:T_tot:seed (the paper's X1 or X2). Prints, per case, the run's z_elb,mean over
its window (sigma < T_tot) at the knots, the bound's, the bound's largest task residual and
(--follow-request) its largest rise above the request.
"""
import argparse
import sys

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from predictive_ik.evaluation.experiment import run, RunSpec
from predictive_ik.paths.timing import TimingLaw

#: Weight of the path residual in the merit sum z - MERIT_TASK sum |p(q_k) - x_k| [m/m].
MERIT_TASK = 1.0
#: Trust regions of the last programs [rad], tried in turn: each keeps a step that lowers the
#: largest path residual the last steps left (it falls as the square of the step).
POLISH = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
#: The elastic request rows' weight, in multiples of the number of knots [-].
RISE_WEIGHT = 10.0
#: Largest distance of a step's TCP from the run's [m]; the next linear program corrects it.
TASK_TOL = 1e-3
#: First half-width of the trust region on each joint's step [rad].
TRUST0 = 0.05
#: The iteration stops when the trust region is below this [rad].
TRUST_MIN = 1e-5


def _difference_rows(N: int, n: int, order: int) -> sparse.csr_matrix:
    """D such that (D q)_k = q_(k+1) - q_k (order 1) or q_(k+1) - 2 q_k + q_(k-1) (order 2).

    q is the knots' joints stacked knot by knot, (N n,). Order 2 includes the first knot with
    q_(-1) = q_0 (start at rest): q_1 - q_0.
    """
    eye = sparse.identity(n, format='csr')
    if order == 1:
        band = sparse.diags([-np.ones(N - 1), np.ones(N - 1)], [0, 1], shape=(N - 1, N))
    else:
        main = -2.0 * np.ones(N - 1)
        main[0] = -1.0
        band = sparse.diags([np.ones(N - 2), main, np.ones(N - 1)], [-1, 0, 1],
                            shape=(N - 1, N))
    return sparse.kron(band, eye, format='csr')


class ElbowBound:
    """The problem of the module doc for one run's knots (q_run: (N, n), x: (N, 3))."""

    def __init__(self, kin, q_run, x, q_min, q_max, qd_max, qdd_max, delta, rise=None):
        """Bounds as RobotConfig's (velocity and acceleration symmetric) [rad, rad/s, rad/s^2].

        rise: (N - 1,) the largest rise of z_elb per knot [m], or None (unbounded).
        """
        self.kin, self.x = kin, np.asarray(x, dtype=float)
        self.rise = None if rise is None else np.asarray(rise, dtype=float)
        self.q = np.array(q_run, dtype=float)
        self.N, self.n = self.q.shape
        #: weight of a rise above the request [m/m]: a rise at knot k raises every later knot,
        #: so no multiplier of its row exceeds N; RISE_WEIGHT N makes the penalty exact
        self.rise_weight = RISE_WEIGHT * self.N
        self.q_lo, self.q_hi = np.asarray(q_min, dtype=float), np.asarray(q_max, dtype=float)
        self.D1 = _difference_rows(self.N, self.n, 1)
        self.D2 = _difference_rows(self.N, self.n, 2)
        self.v_max = np.tile(np.asarray(qd_max, dtype=float) * delta, self.N - 1)
        self.a_max = np.tile(np.asarray(qdd_max, dtype=float) * delta ** 2, self.N - 1)

    def evaluate(self, q):
        """Return (z (N,), dz/dq (N, n), p (N, 3), dp/dq (N, 3, n)) at the knots q."""
        z = np.empty(self.N)
        gz = np.empty((self.N, self.n))
        p = np.empty((self.N, 3))
        J = np.empty((self.N, 3, self.n))
        for k in range(self.N):
            z[k] = self.kin.elbow(q[k])[2]
            gz[k] = self.kin.elbow_z_jacobian(q[k])[0]
            p[k] = self.kin.tcp(q[k])
            J[k] = self.kin.tcp_jacobian(q[k])
        return z, gz, p, J

    def step(self, q, z, gz, p, J, rho):
        """Solve the linear program about q with trust region rho; return dq (N, n) or None."""
        N, n = self.N, self.n
        A_eq = sparse.block_diag([J[k] for k in range(1, N)], format='csr')
        A_eq = sparse.hstack([sparse.csr_matrix((3 * (N - 1), n)), A_eq], format='csr')
        b_eq = (self.x[1:] - p[1:]).ravel()
        qf = q.ravel()
        v, a = self.D1 @ qf, self.D2 @ qf
        A_ub = sparse.vstack([self.D1, -self.D1, self.D2, -self.D2], format='csr')
        # the run itself may sit a hair outside its own knots' bounds: never ask more than that
        b_ub = np.maximum(np.concatenate([self.v_max - v, self.v_max + v, self.a_max - a,
                                          self.a_max + a]), 0.0)
        lo = np.maximum(self.q_lo - q, -rho)
        hi = np.minimum(self.q_hi - q, rho)
        lo[0], hi[0] = 0.0, 0.0                       # q_0: the run's start
        bounds = np.column_stack([np.minimum(lo, 0.0).ravel(), np.maximum(hi, 0.0).ravel()])
        c = -gz.ravel()
        if self.rise is not None:
            # elastic: gz_(k+1) dq_(k+1) - gz_k dq_k - e_k <= rise_k - (z_(k+1) - z_k), e >= 0
            cols = np.arange(N * n).reshape(N, n)
            data = np.concatenate([-gz[:-1], gz[1:]], axis=1).ravel()
            col = np.concatenate([cols[:-1], cols[1:]], axis=1).ravel()
            row = np.repeat(np.arange(N - 1), 2 * n)
            R = sparse.hstack([sparse.csr_matrix((data, (row, col)), shape=(N - 1, N * n)),
                               -sparse.identity(N - 1)], format='csr')
            A_ub = sparse.vstack([sparse.hstack([A_ub, sparse.csr_matrix((A_ub.shape[0],
                                                                          N - 1))]), R])
            A_eq = sparse.hstack([A_eq, sparse.csr_matrix((A_eq.shape[0], N - 1))])
            b_ub = np.concatenate([b_ub, self.rise - np.diff(z)])
            bounds = np.vstack([bounds, np.column_stack([np.zeros(N - 1),
                                                         np.full(N - 1, np.inf)])])
            c = np.concatenate([c, np.full(N - 1, self.rise_weight)])
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds,
                      method='highs')
        return res.x[:N * n].reshape(N, n) if res.status == 0 else None

    def _over(self, z) -> np.ndarray:
        """Each knot's rise of z_elb above the request's [m] (zeros without a request)."""
        if self.rise is None:
            return np.zeros(self.N - 1)
        return np.maximum(np.diff(z) - self.rise, 0.0)

    def excess(self, z) -> float:
        """Largest rise of z_elb above the request's in a knot [m] (0 without a request)."""
        return float(np.max(self._over(z)))

    def residual(self, p) -> float:
        """Largest distance of the knots' TCP p from the run's x [m]."""
        return float(np.max(np.linalg.norm(p - self.x, axis=1)))

    def _merit(self, z, p):
        """Return sum z - MERIT_TASK sum_k |p_k - x_k| - rise_weight sum_k excess_k [m]."""
        return float(np.sum(z) - MERIT_TASK * np.sum(np.linalg.norm(p - self.x, axis=1))
                     - self.rise_weight * np.sum(self._over(z)))

    def solve(self, iters: int = 60):
        """Iterate from the run's joints; return (z_mean of the run, of the bound, residual)."""
        q = self.q.copy()
        z, gz, p, J = self.evaluate(q)
        z_run = float(np.mean(z))
        rho = TRUST0
        for _ in range(iters):
            if rho < TRUST_MIN:
                break
            dq = self.step(q, z, gz, p, J, rho)
            if dq is None:
                rho *= 0.5
                continue
            trial = q + dq
            z_t, gz_t, p_t, J_t = self.evaluate(trial)
            if self._merit(z_t, p_t) > self._merit(z, p) and self.residual(p_t) <= TASK_TOL:
                q, z, gz, p, J = trial, z_t, gz_t, p_t, J_t
                rho = min(2.0 * rho, 0.5)
            else:
                rho *= 0.5
        for rho in POLISH:
            dq = self.step(q, z, gz, p, J, rho)
            if dq is None:
                continue
            z_t, gz_t, p_t, J_t = self.evaluate(q + dq)
            if self.residual(p_t) < self.residual(p) and \
                    self.excess(z_t) <= max(self.excess(z), 1e-9):
                q, z, gz, p, J = q + dq, z_t, gz_t, p_t, J_t
        self.q = q
        return z_run, float(np.mean(z)), self.residual(p)


def plot(file, case, local_log, run_log, t_bound, bounds, method) -> None:
    """Plot z_elb(t) of the local method, the run and the bounds over the window sigma < T_tot.

    bounds: ((label, z at the knots t_bound), ...).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    T = float(case.split(':')[1])
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    for log, label, style in ((local_log, 'local method', 'C7'), (run_log, method, 'C0')):
        win = log['sigma'] < T
        z = log['elbow_z'][win]
        ax.plot(log['t'][win], z, style, label=f'{label} (mean {np.mean(z):.3f} m)')
    for (label, z), style in zip(bounds, ('C3--', 'C1-.')):
        ax.plot(t_bound, z, style, label=f'{label} (mean {np.mean(z):.3f} m)')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('z_elb [m]')
    ax.set_title(f'X1 at T_tot = {T:g} s, seed {case.split(":")[2]}, until sigma = T_tot: '
                 "bounds with the run's TCP motion", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(loc='lower right', fontsize=8)
    fig.tight_layout()
    fig.savefig(file, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('cases', nargs='+', help='path:T_tot:seed, e.g. X1:1:1')
    ap.add_argument('--method', default='shipped', help='the run whose TCP motion is held')
    ap.add_argument('--formulation', default='weighted', help='weighted (shipped) | hierarchical')
    ap.add_argument('--knot', type=float, default=0.005, help='knot spacing Delta [s]')
    ap.add_argument('--iters', type=int, default=60)
    ap.add_argument('--follow-request', action='store_true',
                    help="the elbow may not rise faster than the paper's request")
    ap.add_argument('--save', help='write the knots (t, sigma, q_run, q_bound) to FILE_case.npz')
    ap.add_argument('--plot', help='PNG of z_elb(t) of the first case: local, run, both bounds')
    args = ap.parse_args(argv)
    from predictive_ik import load_config
    from predictive_ik.robot.kinematics import default_kinematics
    cfg = load_config()
    kin = default_kinematics(cfg)
    rob = cfg.robot
    period = cfg.ik.period
    step = max(1, int(round(args.knot / period)))
    print('case            method      z_run [m]  z_bound [m]  residual [m]')
    for case in args.cases:
        name, t_tot, seed = case.split(':')
        r = run(RunSpec(name, float(t_tot), args.method, int(seed), formulation=args.formulation))
        T = float(r.spec.t_tot)
        ks = np.flatnonzero(r.log['sigma'] < T)[::step]
        sigma, q_run, x = r.log['sigma'][ks], r.log['q'][ks], r.log['tcp'][ks]

        def bound(follow: bool) -> ElbowBound:
            rise = np.diff(TimingLaw(T).eta(sigma)) if follow else None
            return ElbowBound(kin, q_run, x, rob.q_min, rob.q_max, rob.qd_max, rob.qdd_max,
                              step * period, rise)

        prob = bound(args.follow_request)
        z_run, z_b, err = prob.solve(args.iters)
        excess = prob.excess(np.array([kin.elbow(q)[2] for q in prob.q]))
        print(f'{case:15s} {args.method:11s} {z_run:9.4f}  {z_b:11.4f}  {err:12.2e}  '
              f'(metric {r.metrics["z_elb_mean"]:.4f}, excess {excess:.1e} m)', flush=True)
        if args.save:
            np.savez(f'{args.save}_{case.replace(":", "_")}.npz', t=r.log['t'][ks], sigma=sigma,
                     q_run=q_run, q_bound=prob.q, delta=step * period)
        if args.plot and case == args.cases[0]:
            other = bound(not args.follow_request)      # both bounds: the one asked, the other
            other.solve(args.iters)
            free, follow = (other, prob) if args.follow_request else (prob, other)
            local = run(RunSpec(name, T, 'local', int(seed), formulation=args.formulation))
            plot(args.plot, case, local.log, r.log, r.log['t'][ks],
                 [('bound', [kin.elbow(q)[2] for q in free.q]),
                  ("bound, never faster than the paper's request",
                   [kin.elbow(q)[2] for q in follow.q])], args.method)
    return 0


if __name__ == '__main__':
    sys.exit(main())
