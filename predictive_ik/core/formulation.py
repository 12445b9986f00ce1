"""Condensed QP of the predictive IK: decision x = [u (c moves x n joints), s (p scalings)].

Cost terms are least-squares residuals ``A_k x - b_k`` (paper's w_k):
    w1 (18)-(19): J_i qd(tau_i) - (x'(sigma0 + tau_i) + K e_c) s_i,  qd(tau) = L1 z0 + F1 u
    w2 (20):      s - 1
    w3 (20):      E u - g   (elbow height, joint range or minimum norm, Section III-C)
    w4:           the last, definite level (see ``smoothing_rows``)
Constraints: input bounds (the first move also within qddd_max T of the last applied one,
``set_move_rate``), s in [0, 1], (22) at every instant and derivative d < r, and the
linearised viability (26), and s_i <= s_1 (NO_PLANNED_SPEEDUP). Their matrices are constant
(kron of scalar horizon matrices with I_n, constant viability slopes), so only their bounds
change from tick to tick; the hierarchical form (20) is solved over the same rows level by
level (core/hierarchy.py). Optionally (``torque_rows``, not in the paper) the moves' torque,
-tau_max <= M(q_i) u_i + h(q_i, qd_i) <= tau_max at the start of each move's interval (q_0,
qd_0 the state, later the predicted ones): p n rows after those, each on its move's columns,
whose values change every tick (``set_torque``).

The condensed form was kept over the sparse state-space form (states as variables with equality
dynamics), measured by scripts/benchmark_formulations.py on X1 (T_tot 1 s, p = 3, 500 ticks):
30 variables / 111 rows against 84 / 165 (before the p - 1 rows s_i <= s_1); DAQP solves the
condensed QP in 85 us mean against 321 us sparse, with the same optimum (u_1 within 3e-8
rad/s^2); OSQP takes 456 us condensed and 12.7 ms sparse (253 of 500 solves not converged).
"""
import numpy as np

from predictive_ik.core import kernels
from predictive_ik.core.horizon import Horizon
from predictive_ik.core.limits import JointLimits
from predictive_ik.core.qp import QPData
from predictive_ik.errors import ConfigError

#: Weights of the joint-velocity and min-norm parts of w4.
VELOCITY_SHARE = 1.0
MIN_NORM_SHARE = 1e-4
#: r = 3: the velocity part of w4. With jerk as the input the velocity is damped only through
#: the acceleration, and at 1 the jerk part kept null-space self-motion going at up to
#: 1.7 rad/s for seconds after X1 (2 s) ended; at 100 the run comes to rest (docs/deviations.md).
JERK_VELOCITY_SHARE = 100.0
#: Bounds of (22) and (26) are tightened by this much [SI], so that a solution within the solver's
#: primal tolerance still meets the true limits.
BOUND_MARGIN = 1e-6
#: r = 3: the jerk part of w4 is its integral over the horizon, each move weighted by the time
#: it acts (relative to the first move's T), not the plain sum of squares; see smoothing_rows.
JERK_INTEGRAL = True
#: The plan may not promise a faster timing law than the one it applies: s_i <= s_1 for
#: i = 2..p. Only s_1 advances sigma (sigma += T s_1), and the later s_i are decided anew every
#: tick. With them free, X2 at 0.8 s (hierarchical) stopped: s_1 = 0 for 10 s, the joints in
#: self-motion at their velocity limits, while each tick's plan had s_3 at 0.41 and s_1 at
#: its largest feasible value was 0.0012 (docs/motion_quality.md, the crawl). The plan may
#: still slow down ahead of a corner.
NO_PLANNED_SPEEDUP = True
#: w4's free elbow move is the least-norm one that raises the elbow with the task held,
#: qd_e = a N Je^T xd_2 / (Je N Je^T), N = I - J^+ J at q_hat(tau_i), and the elbow level asks
#: what that move meets, a xd_2 (kernels.fill_residuals). a <= 1 is the largest share that
#: keeps the task's least-norm velocity J^+ x' s_i plus the move within the speed each joint
#: can shed inside the horizon, min(Qd, Qdd tau_p), where the move drives the joint further
#: out (kernels.brake_share). Before, qd_e = Je^T xd_2 / |Je|^2 moved iiwa_2 alone, and w4
#: damped the joints that keep the TCP on the path while the elbow rises: on the slow rows of
#: the path sets the elbow stayed 0.03-0.06 m below the local method's (docs/motion_quality.md,
#: *The elbow's move with the task held*). Without the cap the elbow rose as high, but slow
#: paths left by up to 9.8e-4 m (1.7e-5 m before), the joints at their velocity limits at a turn.
#: r = 2 only: with jerk as the input (r = 3) spline1 at 4 s met an infeasible tick.
NULL_SPACE_ELBOW_MOVE = True
#: Level names, in priority order.
LEVELS = ('task', 'scaling', 'secondary', 'smoothing')
#: The torque rows keep this far inside tau_max [N m] (as BOUND_MARGIN for (22)).
TORQUE_MARGIN = 1e-6


def input_selector(h: Horizon) -> np.ndarray:
    """Us (p, c): the move in effect just before tau_i (the r-th derivative at tau_i^-)."""
    starts = np.concatenate(([0.0], h.tbar[:-1]))
    us = np.zeros((h.p, h.c))
    for i, t in enumerate(h.tau):
        j = np.searchsorted(starts, t, side='left') - 1
        us[i, max(j, 0)] = 1.0
    return us


class PredictiveQP:
    """Fixed-structure data of (20)/(21) and in-place updates for one tick.

    Args:
        horizon: the instants and scalar predictive matrices.
        limits: joint limits and viability slopes.
        task_dim: m, 3 (position) or 6 (pose).
        secondary: 'elbow_height', 'joint_range', 'minimum_norm' or 'none'.
        clik_scaled: K e_c inside X' and scaled by s as (19) (else added unscaled).
        move_rate: the caller bounds the first move with ``set_first_move`` every tick
            (r = 2: its rate; r = 2 and 3: the velocity ramp at tau_1).
        move_unit: Delta [s]: the QP's moves are x[:nu] = Delta u, the same problem in other
            units (every u column of the rows divided by Delta, the input bounds times
            Delta). At r = 3 the controller takes Delta = T, the acceleration step of one
            period [rad/s^2]: the moves' Hessian entries then come near those of s (see
            MOVE_UNIT in core/controller.py).
        damps_elbow: w4 damps all of qd(tau) (True) or leaves the elbow's own move free.
        frees_task: w4 leaves the task's least-norm velocity at the plan's s free (r = 2).
        torque_rows: p n rows bound each move's torque (``set_torque``); r = 2, p = c only.
    """

    def __init__(self, horizon: Horizon, limits: JointLimits, task_dim: int, secondary: str,
                 clik_scaled: bool = False, move_rate: bool = False, move_unit: float = 1.0,
                 damps_elbow: bool = True, frees_task: bool = False,
                 torque_rows: bool = False):
        h = horizon
        n, r, p, c, m = limits.n, h.order, h.p, h.c, task_dim
        if torque_rows and (r != 2 or p != c):
            raise ConfigError(f'ik.torque_limits needs ik.order 2 (the moves are the '
                              f'accelerations) and one move per instant, got r = {r}, '
                              f'p = {p}, c = {c}')
        self.h, self.limits = h, limits
        self.n, self.r, self.p, self.c, self.m = n, r, p, c, m
        self.nu = n * c
        self.nv = self.nu + p
        self.secondary = secondary
        self.clik_scaled = clik_scaled
        #: w4's velocity part is ||qd(tau)||^2 (True), or ||qd(tau) - qd_e(tau)||^2 with qd_e
        #: the least-norm joint velocity of the elbow level's request (kernels.fill_residuals)
        self.damps_elbow = damps_elbow
        #: w4 leaves J^+ (s_i x' + K e_c) free too (FREE_TASK_VELOCITY)
        self.frees_task = bool(frees_task) and r == 2
        self._qd_max = np.ascontiguousarray(limits.upper[1])
        self._vel_share = JERK_VELOCITY_SHARE if r == 3 else VELOCITY_SHARE
        eye = np.eye(n)
        # Scalar matrices of the derivative d at the instants (d = r is the held input).
        self.Ls = [h.Ls[d] for d in range(r)] + [np.zeros((p, r))]
        self.Fs = [h.Fs[d] for d in range(r)] + [input_selector(h)]
        #: Delta: x[:nu] = Delta u
        self.move_unit = float(move_unit)
        if self.move_unit != 1.0:
            self.Fs = [f / self.move_unit for f in self.Fs]
        self.F1s = self.Fs[1]
        self.L1s = self.Ls[1]

        # ---- residual blocks (written in place every tick) ----
        self.A1 = np.zeros((p * m, self.nv))
        self.b1 = np.zeros(p * m)
        self._A1s_rows = np.arange(p * m)
        self._A1s_cols = self.nu + np.repeat(np.arange(p), m)
        self.A2 = np.zeros((p, self.nv))
        self.A2[:, self.nu:] = np.eye(p)
        self.b2 = np.ones(p)
        #: index of the applied scaling s_1 in x: sigma(k+1) = sigma(k) + T s_1(k)
        self.applied_scaling = self.nu
        if secondary == 'elbow_height':
            self.A3 = np.zeros((p, self.nv))
            self.b3 = np.zeros(p)
        elif secondary == 'joint_range':
            # qd(tau_i) = rate_i (q_mid - q_free(tau_i)): a pull to mid-range at the path's own
            # rate |d eta / d sigma| s_i, as the elbow's request (update), so that it moves
            # the joints at most part of the way over the path and ends with it
            self.A3 = np.zeros((p * n, self.nv))
            self.A3[:, :self.nu] = np.kron(self.F1s, eye)
            self.b3 = np.zeros(p * n)
            self._mid = 0.5 * (limits.upper[0] + limits.lower[0])
            self._rate_col = np.zeros((p, 1))
            self._rate_flat = self._rate_col.reshape(p)
        elif secondary == 'minimum_norm' and r >= 2:
            # ||qd(tau) - qd_t(tau)||^2: the joints' velocity beyond the task's least-norm one,
            # w4's target (update); an input norm ||u||^2 would leave self-motion undamped
            self.A3 = np.zeros((p * n, self.nv))
            self.A3[:, :self.nu] = np.kron(self.F1s, eye)
            self.b3 = np.zeros(p * n)
        elif secondary == 'minimum_norm':             # r = 1: the inputs are the velocities
            self.A3 = np.zeros((self.nu, self.nv))
            self.A3[:, :self.nu] = np.eye(self.nu)
            self.b3 = np.zeros(self.nu)
        else:
            self.A3 = np.zeros((0, self.nv))
            self.b3 = np.zeros(0)
        self.A4, self.b4 = self.smoothing_rows()
        self._stack_levels()

        # ---- constraints ----
        blocks = [np.eye(self.nv)]                      # u bounds, s in [0, 1]
        self._row_d = []
        for d in range(r):                              # (22), d = 0 .. r-1
            self._row_d.append(sum(b.shape[0] for b in blocks))
            blk = np.zeros((p * n, self.nv))
            blk[:, :self.nu] = np.kron(self.Fs[d], eye)
            blocks.append(blk)
        self._row_via = []
        if r >= 2:                                      # (26)
            alpha, beta, gamma, delta = limits.viability()
            self._via = (alpha, beta, gamma, delta)
            pairs = [(alpha, True, True)] if np.allclose(alpha, gamma) else [
                (alpha, False, True), (gamma, True, False)]
            for slope, lower, upper in pairs:
                self._row_via.append((sum(b.shape[0] for b in blocks), slope, lower, upper))
                blk = np.zeros((p * n, self.nv))
                blk[:, :self.nu] = np.kron(self.F1s, eye) - np.kron(self.Fs[0], eye) * np.tile(
                    slope, p)[:, None]
                blocks.append(blk)
        self._bounds_end = sum(b.shape[0] for b in blocks)
        #: rows s_i - s_1 <= 0, i = 2..p (NO_PLANNED_SPEEDUP), after (22)/(26)
        n_speedup = p - 1 if NO_PLANNED_SPEEDUP else 0
        self.speedup_rows = slice(self._bounds_end, self._bounds_end + n_speedup)
        if n_speedup:
            blk = np.zeros((n_speedup, self.nv))
            blk[:, self.applied_scaling] = -1.0
            blk[np.arange(n_speedup), self.nu + 1 + np.arange(n_speedup)] = 1.0
            blocks.append(blk)
        self.n_fixed = self.speedup_rows.stop
        #: rows of the moves' torque (set_torque), after the constant rows: instant i's n rows
        #: on the columns of move i
        self.torque_rows = slice(self.n_fixed, self.n_fixed + (p * n if torque_rows else 0))
        if torque_rows:
            blk = np.zeros((p * n, self.nv))
            for i in range(p):      # the pattern of M(q_i) u_i (values: set_torque)
                blk[i * n:(i + 1) * n, i * n:(i + 1) * n] = 1.0
            blocks.append(blk)
        #: every row of A: the constant ones, then the torque rows
        self.n_rows = self.torque_rows.stop
        A = np.vstack(blocks)
        a_mask = A != 0.0
        self.data = QPData(np.ones((self.nv, self.nv), dtype=bool), a_mask)
        self.data.A[:] = A
        self.data.n_bounds = self.nv
        self.data.n_static = self.n_fixed
        self.data.l[:self.nu] = np.tile(limits.lower[r] * self.move_unit, c)
        self.data.u[:self.nu] = np.tile(limits.upper[r] * self.move_unit, c)
        self.data.l[self.nu:self.nv] = 0.0
        self.data.u[self.nu:self.nv] = 1.0
        self.data.l[self.speedup_rows] = -np.inf
        self.data.u[self.speedup_rows] = 0.0
        t0 = self.torque_rows.start
        self._tq_blocks = [self.data.A[t0 + i * n:t0 + (i + 1) * n, i * n:(i + 1) * n]
                           for i in range(p if torque_rows else 0)]
        #: the torque rows' values in row order, (p n, n): what the hierarchy copies
        self.torque_values = np.zeros((p * n if torque_rows else 0, n))
        self._tq_l = self.data.l[self.torque_rows].reshape(-1, n)
        self._tq_u = self.data.u[self.torque_rows].reshape(-1, n)
        # the first move's box, views for set_move_rate (r-th derivative bounds of (22))
        self._u1_lo, self._u1_hi = self.data.l[:n], self.data.u[:n]
        self._in_lo = limits.lower[r] * self.move_unit
        self._in_hi = limits.upper[r] * self.move_unit
        self._zero_n = np.zeros(n)
        #: d a(tau_1) / d u_1: 1 at r = 2 (u_1 is the acceleration), T at r = 3
        self._ramp_gain = 1.0 if r == 2 else float(h.tbar[0])
        self._ramp_rows, self._ramp_coef, self._ramp_inv_2j, self._ramp_slope = \
            self._first_instant_rows(move_rate, 0.5 / limits.upper[3])
        #: rows of (22)/(26) that set_first_move folds into the box of u_1 (implied by it)
        self.folded_rows = self._ramp_rows
        s0 = self._row_d[0]
        self._l_d = self.data.l[s0:s0 + r * p * n].reshape(r, p, n)
        self._u_d = self.data.u[s0:s0 + r * p * n].reshape(r, p, n)
        self._via_views = []
        self._gamma = None
        if self._row_via:
            alpha, beta, gamma, delta = self._via
            self._alpha, self._beta_m = alpha, beta - BOUND_MARGIN
            for s0, slope, lower, upper in self._row_via:
                if upper:
                    self._via_views.append((self.data.u[s0:s0 + p * n].reshape(p, n), True))
                if lower:
                    self._via_views.append((self.data.l[s0:s0 + p * n].reshape(p, n), False))
            self._gamma, self._delta_m = gamma, delta + BOUND_MARGIN
        # work buffers
        self._free = np.zeros((r + 1, p, n))             # L_d z0 for each d, per instant
        self._tmp_pn = np.zeros((p, n))
        margin = np.full((r, p, n), BOUND_MARGIN)
        if r == 3:   # with jerk as input, braking needs qdd^2 / (2 qddd) of velocity headroom
            # past tau_1, the largest; at tau_1 the state's own (set_first_move)
            margin[1, 1 if self._ramp_rows.size else 0:] += \
                limits.upper[2] ** 2 / (2.0 * limits.upper[3])
        self._lo_d = limits.lower[:r][:, None, :] + margin
        self._hi_d = limits.upper[:r][:, None, :] - margin
        self._cost_cache = {}      # hierarchical levels: (row weights, constant part of P)
        self._neg_qd_free = np.zeros((p, n))     # kernel work: qd_free
        # kernel work: N Je^T, the task's velocity, the elbow's requests, w4's free task
        # velocity, the factor of J J^T and two right-hand sides
        self._elbow_work = np.zeros(3 * n + p + m * (m + 2))
        self._ones_p = np.ones(p)
        #: the speed each joint can shed within the horizon, min(Qd, Qdd tau_p) [rad/s]: the
        #: cap of the task's velocity plus the elbow's move (kernels.brake_share)
        self._qd_brake = np.minimum(self._qd_max, limits.upper[2] * h.tau[-1])
        self._null_elbow = NULL_SPACE_ELBOW_MOVE and r == 2
        self._affine_bounds()

    # ----------------------------------------------------------------- structure helpers
    def _stack_levels(self) -> None:
        """Keep the residuals of all levels in one matrix R (rows: w1, w2, w3, w4) and one b.

        A1..A4 and b1..b4 become views of R and b, so a weighted cost is P = R' W R,
        q = -R' W b with a row-weight vector W: two products a tick instead of one per level.
        """
        blocks = [(self.A1, self.b1), (self.A2, self.b2), (self.A3, self.b3),
                  (self.A4, self.b4)]
        self.R = np.vstack([a for a, _ in blocks])
        self.b = np.concatenate([b for _, b in blocks])
        self.level_rows = {}
        start = 0
        views = []
        for name, (a, _) in zip(LEVELS, blocks):
            rows = slice(start, start + a.shape[0])
            self.level_rows[name] = rows
            views.append((self.R[rows], self.b[rows]))
            start += a.shape[0]
        (self.A1, self.b1), (self.A2, self.b2), (self.A3, self.b3), (self.A4, self.b4) = views
        p, n = self.p, self.n
        w4 = self.level_rows['smoothing'].start
        self._vel_row0 = w4 + self._vel_rows.start
        self._sqrt_vel = np.sqrt(self._vel_share)
        if self.secondary == 'joint_range':
            self._b3v = self.b3.reshape(p, n)
        #: minimum_norm (r >= 2): b3 = w4's velocity targets / sqrt(VELOCITY_SHARE) each tick
        self._b3_from_w4 = None
        if self.secondary == 'minimum_norm' and self.r >= 2:
            self._b3_from_w4 = self.b[self._vel_row0:self._vel_row0 + p * n]
        self._row_w = np.zeros(self.R.shape[0])
        self._row_w_col = self._row_w[:, None]
        self._n_varying = self.level_rows['secondary'].stop    # rows of w1..w3
        self._P_const = np.zeros((self.nv, self.nv))

    def set_weights(self, weights) -> None:
        """Row weights of (21) from {level: lambda}; sums the constant part of P once."""
        for name, rows in self.level_rows.items():
            self._row_w[rows] = weights.get(name, 0.0)
        const = self.R[self._n_varying:]
        self._P_const[:] = const.T @ (const * self._row_w_col[self._n_varying:])

    def set_weighted_cost(self, weights) -> None:
        """(21): P = sum_k w_k A_k' A_k, q = -sum_k w_k A_k' b_k for {level: w_k}."""
        self.set_weights(weights)
        self.weighted_cost()

    def weighted_cost(self) -> None:
        """(21) with the weights of set_weights: P = R' W R, q = -R' W b.

        The rows after the secondary level (w4) never change: P = P_const + Rv' Wv Rv over
        the first rows Rv only (kernels.weighted_cost).
        """
        kernels.weighted_cost(self.R, self.b, self._row_w, self._n_varying, self._P_const,
                              self.data.P, self.data.q)

    def smoothing_rows(self):
        """Return the last level w4 (its velocity targets b4 are set per tick, see update).

            w4 = VELOCITY_SHARE ||qd(tau) - qd_e(tau)||^2 + MIN_NORM_SHARE ||[u; s - 1]||^2

        qd_e is the least-norm move of the elbow request, or 0 (``damps_elbow``, update).

        At r >= 2 an input-norm term alone leaves null-space velocity undamped (self-motion
        goes on at constant speed and eats the velocity bounds), so the predicted joint
        velocities qd(tau) = L1 z0 + F1 u are minimised; the small last part makes the level
        definite (at r = 3 it is the paper's jerk minimisation). The first move u_1, which acts
        for one period only and so barely enters the cost, is kept smooth by the rate bound of
        ``set_move_rate``, not by this level: a u_1 - u_2 tie here held s down on fast paths
        (the crawl, docs/method.md).
        """
        p = self.p
        vel = np.zeros((p * self.n, self.nv))
        vel[:, :self.nu] = np.sqrt(self._vel_share) * np.kron(self.F1s, np.eye(self.n))
        norm = np.sqrt(MIN_NORM_SHARE) * np.eye(self.nv)   # ||u||^2 and ||1 - s||^2
        if self.r == 3 and JERK_INTEGRAL:
            # the jerk's integral over the horizon, sum_j dt_j / dt_1 ||u_j||^2
            dt = np.diff(np.concatenate(([0.0], self.h.tbar)))
            w = np.repeat(dt / dt[0], self.n)
            norm[:self.nu, :self.nu] *= np.sqrt(w)[:, None]
        norm[:, :self.nu] /= self.move_unit          # ||u||^2 in the units of x
        A4 = np.vstack([vel, norm])
        b4 = np.zeros(A4.shape[0])
        b4[-p:] = np.sqrt(MIN_NORM_SHARE)
        self._vel_rows = slice(0, p * self.n)
        return A4, b4

    # ----------------------------------------------------------------- per tick
    def update(self, z0, J, v, e_c_gain, Je_z, elbow_rate, s_plan=None) -> None:
        """Write the residuals and the bounds of one tick, in place.

        Args:
            z0: (n, r) current state, z0[:, d] = q^(d).
            J: (p, m, n) task Jacobians at the predicted configurations q_hat(tau_i).
            v: (p, m) desired task velocities x'(sigma0 + tau_i) [m/s].
            e_c_gain: (m,) CLIK term K e_c of (19), or (p, m) one per instant [m/s].
            Je_z: (p, n) elbow-height Jacobian rows at q_hat(tau_i) (elbow_height only).
            elbow_rate: (p,) the path's rate |d eta / d sigma| s_i [1/s]: the desired elbow z
                velocity [m/s] (elbow_height), the mid-range pull's rate (joint_range).
            s_plan: (p,) the last plan's s_i, which scale the task's velocity in the cap of
                the elbow's move (None: 1).
        """
        elbow = self.secondary == 'elbow_height'
        if s_plan is None:
            s_plan = self._ones_p
        if e_c_gain.ndim == 1:
            e_c_gain = e_c_gain.reshape(1, -1)
        kernels.fill_residuals(self.R, self.b, self.F1s, self.L1s, z0, J, v, e_c_gain,
                               self.clik_scaled, Je_z, elbow_rate,
                               self.level_rows['secondary'].start if elbow else -1,
                               self._vel_row0, self._sqrt_vel, self.nu, self._neg_qd_free,
                               self.damps_elbow, self._qd_max, self._null_elbow,
                               s_plan, self._qd_brake, self.frees_task, self._elbow_work)
        if self._b3_from_w4 is not None:
            np.multiply(self._b3_from_w4, 1.0 / self._sqrt_vel, out=self.b3)
        if self.secondary == 'joint_range':
            np.matmul(self.Ls[0], z0.T, out=self._free[0])
            np.matmul(self.Ls[1], z0.T, out=self._free[1])
            np.subtract(self._mid, self._free[0], out=self._b3v)
            np.copyto(self._rate_flat, elbow_rate)
            np.multiply(self._b3v, self._rate_col, out=self._b3v)
            np.subtract(self._b3v, self._free[1], out=self._b3v)
        # bounds of (22) and (26): affine in z0
        kernels.affine_bounds(self._Gl_mat, self._cl_flat, self._Gu_mat, self._cu_flat,
                              z0.reshape(-1), self._l_flat, self._u_flat)

    def _bounds_direct(self, z0) -> None:
        """Bounds of (22) and (26) term by term (reference for the affine map)."""
        r = self.r
        for d in range(r):
            np.matmul(self.Ls[d], z0.T, out=self._free[d])
        np.subtract(self._lo_d, self._free[:r], out=self._l_d)
        np.subtract(self._hi_d, self._free[:r], out=self._u_d)
        if self._via_views:
            np.multiply(self._alpha, self._free[0], out=self._tmp_pn)
            self._tmp_pn += self._beta_m
            self._tmp_pn -= self._free[1]
            for view, is_upper in self._via_views:
                if is_upper:    # qd <= alpha q + beta -> (F1 - alpha F0) u <= ... (26)
                    view[:] = self._tmp_pn
            if self._gamma is not None:
                np.multiply(self._gamma, self._free[0], out=self._tmp_pn)
                self._tmp_pn += self._delta_m
                self._tmp_pn -= self._free[1]
            for view, is_upper in self._via_views:
                if not is_upper:  # qd >= gamma q + delta
                    view[:] = self._tmp_pn

    def _affine_bounds(self) -> None:
        """Probe _bounds_direct: l, u rows of (22)/(26) = G z0 + c, joint by joint."""
        p, r, n = self.p, self.r, self.n
        s0, s1 = self._row_d[0], self._bounds_end
        k = (s1 - s0) // (p * n)
        self._l_aff = self.data.l[s0:s1].reshape(k, p, n)
        self._u_aff = self.data.u[s0:s1].reshape(k, p, n)
        z = np.zeros((n, r))
        self._bounds_direct(z)
        self._cl, self._cu = self._l_aff.copy(), self._u_aff.copy()
        self._Gl = np.zeros((k, p, r, n))
        self._Gu = np.zeros((k, p, r, n))
        for d in range(r):
            z[:] = 0.0
            z[:, d] = 1.0
            self._bounds_direct(z)
            with np.errstate(invalid='ignore'):
                self._Gl[:, :, d, :] = np.nan_to_num(self._l_aff - self._cl, posinf=0.0,
                                                     neginf=0.0)
                self._Gu[:, :, d, :] = np.nan_to_num(self._u_aff - self._cu, posinf=0.0,
                                                     neginf=0.0)
        self._l_aff[:] = self._cl
        self._u_aff[:] = self._cu
        # as dense maps of z0.reshape(-1) (joint-major, (15)): row (k, i, j), column (j, d)
        kk = self._Gl.shape[0]
        self._Gl_mat = np.zeros((kk, p, n, n, r))
        self._Gu_mat = np.zeros((kk, p, n, n, r))
        jj = np.arange(n)
        self._Gl_mat[:, :, jj, jj, :] = np.moveaxis(self._Gl, 3, 2)
        self._Gu_mat[:, :, jj, jj, :] = np.moveaxis(self._Gu, 3, 2)
        self._Gl_mat = self._Gl_mat.reshape(kk * p * n, n * r)
        self._Gu_mat = self._Gu_mat.reshape(kk * p * n, n * r)
        self._cl_flat, self._cu_flat = self._cl.reshape(-1), self._cu.reshape(-1)
        self._l_flat, self._u_flat = self._l_aff.reshape(-1), self._u_aff.reshape(-1)

    def set_first_move(self, z0: np.ndarray, u_prev: np.ndarray, delta) -> None:
        """Bound the first move u_1 for this tick (call it after ``update``).

        * r = 2 with ``move_rate``: |u_1 - u_prev| <= delta within the input bounds of (22).
          u_prev lies inside those (it was applied), so the box is never empty.
        * The rows of (22) (velocity) and (26) at tau_1 keep the velocity gained while the
          acceleration a(tau_1) eases off to 0 at the jerk bound j = qddd_max:
          qd(tau_1) + max(a, 0)^2 / (2 j) <= Qd (and likewise below), a bound on u_1
          (kernels.ramp_bounds), with a = u_1 at r = 2 and a = qdd0 + T u_1 at r = 3. So
          qd + qdd^2 / (2 j) <= Qd is invariant, and a velocity bound is never met at an
          acceleration the rate bound cannot take back in time (measured without it: 10-30
          ticks of a fast run released the box at a velocity bound; at r = 3 the task level
          was infeasible on 50-58 ticks of X1 and the robot braked).
        """
        if self.r == 2 and delta is not None:
            np.subtract(u_prev, delta, out=self._u1_lo)
            np.maximum(self._u1_lo, self._in_lo, out=self._u1_lo)
            np.add(u_prev, delta, out=self._u1_hi)
            np.minimum(self._u1_hi, self._in_hi, out=self._u1_hi)
        else:
            self._u1_lo[:] = self._in_lo
            self._u1_hi[:] = self._in_hi
        if not self._ramp_rows.size:
            return
        if self.r == 3:
            kernels.jerk_ramp_bounds(self.data.l, self.data.u, self._ramp_rows,
                                     self._ramp_coef, self._ramp_inv_2j, self._ramp_slope, z0,
                                     self._ramp_gain, self.move_unit, self._u1_lo,
                                     self._u1_hi)
        else:
            kernels.ramp_bounds(self.data.l, self.data.u, self._ramp_rows, self._ramp_coef,
                                self._ramp_inv_2j, self._zero_n, self._ramp_gain,
                                self._u1_lo, self._u1_hi)

    def _first_instant_rows(self, ramp: bool, inv_2j: np.ndarray):
        """Rows of (22) and (26) at tau_1 that act on u_1 of one joint only.

        Returns (rows, coef, inv, slope): row rows[k] reads coef[k] u_1,j in [l, u] for the
        joint j = k % n, of e = qd - slope[k] q (slope 0 on the rows of (22), the line's
        slope on (26)); inv[k] is 1 / (2 qddd_j) on the velocity rows (d = 1 and (26), with
        the ramp) and 0 on the position rows (d = 0). At r = 3 the rows of (26) get
        1 / (2 (qddd_j - |slope| qdd_max,j)) instead: the jerk left to turn the line's rate
        e' = qdd - slope qd once |slope qdd| is spent (kernels.jerk_ramp_bounds). Empty
        unless ramp and r >= 2.
        """
        n = self.n
        none = np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0), np.zeros(0)
        if not ramp or self.r < 2:
            return none
        zero = np.zeros(n)
        starts = [(self._row_d[0], False, zero), (self._row_d[1], True, zero)] + [
            (s0, True, slope) for s0, slope, *_ in self._row_via]
        jerk, acc = self.limits.upper[3], self.limits.upper[2]
        rows, coef, inv, slopes = [], [], [], []
        for s0, velocity, slope in starts:
            for j in range(n):
                a = self.data.A[s0 + j]
                if np.count_nonzero(a) != 1 or a[j] <= 0.0:
                    return none
                rows.append(s0 + j)
                coef.append(a[j])
                slopes.append(slope[j])
                if not velocity:
                    inv.append(0.0)
                elif self.r == 3:
                    inv.append(0.5 / (jerk[j] - abs(slope[j]) * acc[j]))
                else:
                    inv.append(inv_2j[j])
        return (np.array(rows, dtype=np.intp), np.array(coef), np.array(inv),
                np.array(slopes))

    def set_torque(self, M: np.ndarray, h: np.ndarray, tau_max: np.ndarray) -> None:
        """Torque rows of this tick: -tau_max <= M_i u_i + h_i <= tau_max, in place.

        Args:
            M: (p, n, n) joint-space inertia M(q_i) [kg m^2] at the start of each move.
            h: (p, n) bias h(q_i, qd_i) = C qd_i + g [N m].
            tau_max: (n,) torque limits [N m], > |h_i| for a feasible row.
        """
        np.copyto(self.torque_values.reshape(M.shape), M)
        for i, block in enumerate(self._tq_blocks):
            np.copyto(block, M[i])
        # rows no move in the input box can take over their limit are left unbounded
        kernels.torque_bounds(M, h, tau_max, self._in_hi, TORQUE_MARGIN, self._tq_l,
                              self._tq_u)

    def release_torque(self) -> None:
        """Drop this tick's torque rows (unbounded; ``set_torque`` bounds them again)."""
        self._tq_l[:] = -np.inf
        self._tq_u[:] = np.inf

    def release_first_move(self) -> None:
        """Give the first move its full input bounds back (22), without the ramp."""
        self._u1_lo[:] = self._in_lo
        self._u1_hi[:] = self._in_hi

    def set_scaling_cap(self, s_max: float, caps=None) -> None:
        """Bound every s_i by s_max, and by caps[i] (p,) if given.

        s_max is 1 normally and ramps to 0 for a stop along the path; caps are the bends'
        (REACH_CAP in core/controller.py).
        """
        hi = self.data.u[self.nu:self.nv]
        hi[:] = s_max
        if caps is not None:
            np.minimum(hi, caps, out=hi)
        self.data.l[self.nu:self.nv] = 0.0

    def set_cost(self, terms) -> None:
        """P = sum w A'A, q = -sum w A'b over (weight, level) pairs.

        Each distinct ``terms`` becomes a row-weight vector and the constant part of P (the
        rows of w4), cached; the tick's sum is then kernels.weighted_cost.
        """
        key = tuple(terms)
        cached = self._cost_cache.get(key)
        if cached is None:
            w = np.zeros(self.R.shape[0])
            for weight, level in terms:
                w[self.level_rows[level]] += weight
            const = self.R[self._n_varying:]
            cached = self._cost_cache[key] = (w, const.T @ (const * w[self._n_varying:, None]))
        w, P_const = cached
        kernels.weighted_cost(self.R, self.b, w, self._n_varying, P_const, self.data.P,
                              self.data.q)
