"""The predictive IK with task scaling (Section III) as a 1 kHz controller.

Each ``step()``:
  1. predict q_hat(tau_i) from the current state z0 and the previous plan, (14) with d = 0;
  2. evaluate task and elbow Jacobians there and at z0 (the CLIK error e_c of (19));
  3. update the QP values in place and solve (20) level by level, or (21) at once;
  4. apply the first move u_1 to the reference integrators, sigma(k+1) = sigma(k) + T s_1(k).
A failed, late or unsafe solve is replaced by the closed-form braking move and counted.
"""
from dataclasses import dataclass, field
import time

import numpy as np

from predictive_ik.config import IKConfig, RobotConfig, SolverConfig
from predictive_ik.core import kernels
from predictive_ik.core.formulation import PredictiveQP
from predictive_ik.core.hierarchy import NullSpaceHierarchy
from predictive_ik.core.horizon import Integrator, make_horizon, parabolic_instants
from predictive_ik.core.limits import braking_input, JointLimits
from predictive_ik.core.orientation import rotation_error
from predictive_ik.core.qp import make_backend
from predictive_ik.errors import InputError
from predictive_ik.paths.sampled import SampledTrajectory
from predictive_ik.paths.spline import SplinePath
from predictive_ik.paths.trajectory import Trajectory

#: Largest state excess over a limit tolerated before a solution is replaced by braking
#: (the QP keeps BOUND_MARGIN = 1e-6 inside the limits; the tests check limits to 1e-6).
LIMIT_SLACK = 1e-7
#: q_hat of (18) from the previous plans (the paper) rather than the free response L0 z0. The
#: mean of the last two plans is used: with the last plan alone the linearisation point and the
#: plan fed each other into a period-2 oscillation of the move (measured on X1, 2 s: 1325 jumps
#: of the move > 5 rad/s^2 in one tick, 944 reversed within 5 ticks; with the mean: 36 and 25).
PREDICT_WITH_PLAN = True
#: warm_up: ticks, and the segment (offset [m], nominal duration [s]) they run on.
WARM_UP_TICKS = 3
WARM_UP_SEGMENT = np.array([0.0, 0.0, 1e-3])
WARM_UP_DURATION = 0.1
#: Smallest rate used by the scaled and blended previews, so that no preview collapses onto
#: sigma0.
PREVIEW_MIN_S = 0.05
#: ik.preview 'blended': instant i previews at sigma0 + s^a_i tau_i, a_i = max(0, 1 - tau_i /
#: PREVIEW_WINDOW) [s]: the instants within the window (at p = 5 those at 1 and 7 ms) aim
#: where the plan goes at the applied s, the later ones where (19) aims, sigma0 + tau_i, with
#: its look-ahead. A target the first instants cannot reach shows up as a path error of the
#: mismatch over K. 15 ms is measured, not derived: at K = 200 1/s windows of 10-26 ms all cut
#: e_max, and 15 ms does at K = 100 and 400 too (docs/motion_quality.md, *The preview's rate*).
PREVIEW_WINDOW = 0.015
#: r = 2: bound the applied move's change, |u_1 - u_prev| <= qddd_max T (robot.qddd_max, the
#: jerk bound): without it u_1, which acts for one period only, jumped between its bounds.
MOVE_RATE = True
#: r = 3: the CLIK term of (19) at tau_i from the error predicted there, K (e_c + tau_i de_c/dt),
#: rather than K e_c at every instant. With jerk as the input the velocity answers a demand only
#: after about tau_2, and K e_c alone then closes an unstable loop for K > 2 / tau_2 (78 1/s at
#: p = 3; docs/deviations.md): X1 oscillated at 20 Hz between the acceleration bounds.
PREDICTED_CORRECTION = True
#: r = 3: preview at the current rate, sigma0 + s tau_i (ik.preview 'scaled'), whatever
#: ik.preview says. The velocity at tau_1 is the state's, so the path is steered at tau_2 and
#: later, and with the nominal preview those instants aimed at path points up to (1 - s) tau_i
#: ahead: X1 at 2 s kept s_mean at 0.37 (docs/deviations.md).
JERK_SCALED_PREVIEW = True
#: The CLIK term of (19) on the braking curve: K e_c while the TCP could brake from K |e_c| over
#: |e_c| within the joints' acceleration bounds, sqrt(2 a |e_c|) beyond (kernels.
#: braking_correction). (19) assumes the inner loop follows the correction (Section III-B); a
#: large error asked speeds it could not brake from, and the TCP swung through the path.
BRAKING_CORRECTION = True
#: r >= 2: each s_i is capped by the bends ahead, so that the plan slows down for a bend in time
#: (kernels.reach_caps): the bend on instant i's interval of the preview (its largest normal
#: acceleration |x''_n|, SampledTrajectory.normal_peaks) allows s <= sqrt(a_i / |x''_n|), a_i
#: what the pseudo-inverse move at q_hat(tau_i) gives along it; the caps are braked back from
#: the later instants at the rate the joints' remaining share gives along the path. The task
#: rows look at the instants only: a bend shorter than their spacing went unseen until it
#: reached the first ones, too late to slow down, and slow paths left by up to 2e-3 m with
#: s_1 = 1 (docs/motion_quality.md, *The bends between the instants*). Derived from the
#: joints' bounds, not a setting.
REACH_CAP = True
#: w4 damps the joint velocity beyond the elbow level's own move, ||qd - qd_e||^2, not the
#: whole of it: with ||qd||^2 (weight 1 against lambda_3 = 10) the weighted form's elbow rose
#: at 0.55-0.64 of its requested rate while the path ran (issue 13's suspect; X1 at 4 s: 1.335 m
#: against the local method's 1.332, docs/motion_quality.md). After the path the request is 0,
#: and w4 stops self-motion as before.
FREE_ELBOW_MOVE = True
#: w4 leaves the task's own least-norm velocity free too: it damps qd(tau_i) - qd_e(tau_i)
#: - J^+ (s_i x'(sigma_i) + K e_c) at the last plan's s_i (kernels.fill_residuals), the self-
#: motion and the change of the plan's s, not the path's motion. Damped whole, w4 pulled s
#: below 1 on slow paths once its weight rose (s_mean 0.991-0.998 at ik.smoothing 10, 0.998-1
#: with it); at the weight 1 of before, the scaling level took every joint velocity, and the
#: applied acceleration swung from one bound to the other and back within 50 ms 5.7 times a
#: second on the path set's weighted runs (docs/motion_quality.md, *Swings between the
#: bounds*). r = 2 only.
FREE_TASK_VELOCITY = True
#: r = 3: w4's weight in (21) is ik.smoothing times this. Its jerk integral and velocity share
#: (formulation.JERK_VELOCITY_SHARE) were balanced at weight 1, and at 10 the weighted form
#: did not come to rest after X1 at 2 s nor after the figure-eight at 1 s (test_core_jerk).
JERK_SMOOTHING_SCALE = 0.1
#: (20): the secondary level weighs w4 as (21) does, w3 + (smoothing / lambda_3) w4 (1 with
#: the shipped weights; 0.1 before stop 25), not w3 + 1e-5 w4. Alone on its level the elbow
#: task took every joint velocity the level above left it, so the joints holding the TCP ran
#: at their limits on slow paths and a turn found nothing left to turn with (spline2 at 4 s:
#: 1.4-1.6e-3 m, 2e-6 to 1e-5 m with the share; path set e_max x0.42, RMS jerk x0.43, elbow
#: 0.035 m lower, as the weighted form's; docs/motion_quality.md). The local method keeps the
#: strict level, and so does r = 3 (LEVEL_PROXIMAL_JERK): there the share let a self-motion
#: ring after X1 at 2 s, |qd| back above 1e-4 rad/s after the first rest, 1.5 s longer to
#: settle.
WEIGHTED_SECONDARY_LEVEL = True
#: (20): the scaling level weighs w4 as (21) does too, w2 + (smoothing / lambda_2) w4 (0.01
#: with the shipped weights), not w2 + 1e-5 |z|^2 alone. w4 leaves the task's velocity at the
#: planned s free, so it damps the self-motion and the change of the plan's s, as in (21).
#: Alone on its level the scaling term took every joint velocity, and the applied acceleration
#: swung from one bound to the other and back 2.1 times a second on the path set (eight fast
#: cases: 10-61 % fewer swings with it; docs/motion_quality.md, *Swings between the bounds*).
#: r = 2; the local method keeps the paper's strict levels.
WEIGHTED_SCALING_LEVEL = True
#: r = 3: the QP's moves in the units of the acceleration step of one period, x = T u
#: [rad/s^2] (PredictiveQP's move_unit), the same problem. In jerk units the moves' Hessian
#: entries were 1e-4 to 10 against 1e7 for s, and DAQP stopped at its iteration limit on 21
#: ticks of the figure-eight at 1 s (the path left by 3.4 cm).
MOVE_UNIT = True
#: r = 3: at rest also needs |qdd| below this [rad/s^2]; with qd alone a run ended where the
#: velocity crossed 0 at 1e-2 rad/s^2 and the reference moved on (figure-eight, 1 s).
REST_ACCELERATION = 1e-3
#: Diagonal added to the singular Hessian of the task level of (20) for DAQP; it picks one of
#: the level's minimisers, whose residual the later levels keep (core/hierarchy.py).
LEVEL_REGULARISATION = 1e-9


@dataclass
class Command:
    """The reference of the next tick and the tick's bookkeeping (updated in place)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    u: np.ndarray
    s: float = 1.0
    sigma: float = 0.0
    ok: bool = True
    status: str = 'idle'
    solve_time: float = 0.0
    braking: bool = False


@dataclass
class Stats:
    """Counters over the controller's life."""

    ticks: int = 0
    failures: int = 0
    rate_releases: int = 0
    #: ticks solved again without the torque rows (ik.torque_limits) because they were
    #: infeasible with the rest
    torque_releases: int = 0
    brakes: int = 0
    #: braking ticks whose stopping move was cut into the torque limits (ik.torque_limits;
    #: the holds of ``hold()`` included, which ``brakes`` does not count)
    torque_limited_brakes: int = 0
    statuses: dict = field(default_factory=dict)


class PredictiveIK:
    """Predictive IK with task scaling (Faroni et al. 2019), receding horizon at period T.

    Args:
        kin: a ``predictive_ik.robot.Kinematics`` (batch ``evaluate``) with max_batch >= p + 1.
        robot: joint names and limits.
        ik: the law (order r, instants p, horizon, formulation, weights, K, secondary task).
        solver: QP back end and settings.
        instants: override of the instants tau [s] (the local method uses (T,)).
    """

    #: bound the applied move's rate (MOVE_RATE); the local method keeps the paper's baseline
    bounds_move_rate = MOVE_RATE
    #: the CLIK term on the braking curve (BRAKING_CORRECTION); the local method keeps K e_c
    brakes_correction = True
    #: w4 leaves the elbow's move undamped (FREE_ELBOW_MOVE); the local method damps it all
    frees_elbow = True
    #: w4 leaves the task's least-norm velocity undamped (FREE_TASK_VELOCITY); the local
    #: method damps it
    frees_task = True
    #: w4's weight in (21) and, over lambda_3, its share in (20)'s secondary level: None is
    #: ik.smoothing; the local method keeps 1, the weight it has been measured with
    smoothing = None
    #: (20)'s secondary level weighs w4 as (21) (WEIGHTED_SECONDARY_LEVEL); the local method
    #: keeps the strict level of the paper's baseline
    weighs_secondary = True
    #: ik.torque_limits bounds every move's torque; the local method stays the paper's
    limits_torque = True
    #: ik.preview 'blended' aims the first instants where the plan goes; the local method
    #: keeps (19)
    blends_preview = True
    #: s_i capped by the bend on its interval (REACH_CAP); the local method as published
    caps_reach = True

    def __init__(self, kin, robot: RobotConfig, ik: IKConfig, solver: SolverConfig,
                 instants=None):
        self.kin, self.robot, self.cfg, self.solver_cfg = kin, robot, ik, solver
        self.n = robot.n
        if kin.n != self.n:
            raise InputError(f'kinematics has {kin.n} joints, robot.joints names {self.n}')
        self.T = ik.period
        tau = parabolic_instants(ik.instants, ik.horizon, ik.period) if instants is None \
            else np.asarray(instants, dtype=float)
        self.horizon = make_horizon(ik.order, tau)
        self.limits = JointLimits.from_config(robot, ik.viability_rho)
        self.m = ik.task_dim
        self.hierarchical = ik.formulation == 'hierarchical'
        move_rate = self.bounds_move_rate and ik.order >= 2
        #: the moves' torque rows, -tau_max <= M(q_i) u_i + h(q_i, qd_i) <= tau_max
        # (r = 2 only: at r = 3 the moves are jerks, and r = 1 has no acceleration)
        self._torque = ik.torque_limits and self.limits_torque and ik.order == 2
        if self._torque:
            # a joint without an effort limit in the URDF (0, as URDF readers fill it in)
            # has no torque row
            effort = np.asarray(kin.effort_limit, dtype=float)
            self._tau_max = np.where(np.isfinite(effort) & (effort > 0.0), effort, np.inf)
            n_i = len(tau)
            self._M = np.zeros((n_i, self.n, self.n))
            self._bias = np.zeros((n_i, self.n))
            self._Vd = np.zeros((n_i + 1, self.n))      # predicted qd at the instants
        move_unit = self.T if ik.order == 3 and MOVE_UNIT else 1.0
        self.qp = PredictiveQP(self.horizon, self.limits, self.m, ik.secondary_task,
                               clik_scaled=ik.clik_scaled, move_rate=move_rate,
                               move_unit=move_unit,
                               damps_elbow=not (FREE_ELBOW_MOVE and self.frees_elbow),
                               frees_task=FREE_TASK_VELOCITY and self.frees_task,
                               torque_rows=self._torque)
        self._move_scale = 1.0 / move_unit
        p, n, r = self.horizon.p, self.n, ik.order
        if self.smoothing is not None:
            smoothing = self.smoothing
        else:
            smoothing = ik.smoothing * (JERK_SMOOTHING_SCALE if r == 3 else 1.0)
        if getattr(kin, 'max_batch', p + 1) < p + 1:
            raise InputError(f'kinematics max_batch must be >= {p + 1}, got {kin.max_batch}')
        if self.hierarchical:
            self.levels = ['task', 'scaling'] + (
                ['secondary'] if ik.secondary_task != 'none' else []) + ['smoothing']
            first = make_backend(self.qp.data, solver)
            if hasattr(first, 'regularisation'):     # the task level's Hessian is singular
                first.regularisation = LEVEL_REGULARISATION
            weighs = WEIGHTED_SECONDARY_LEVEL and self.weighs_secondary and r == 2
            share = smoothing / ik.weights[2] if weighs else None
            scaling = smoothing / ik.weights[1] if (weighs and WEIGHTED_SCALING_LEVEL) else None
            self.hierarchy = NullSpaceHierarchy(self.qp, self.levels, first,
                                                secondary_share=share, scaling_share=scaling)
        else:
            lam1, lam2, lam3 = ik.weights
            self.weights = {'task': lam1, 'scaling': lam2, 'secondary': lam3,
                            'smoothing': smoothing}
            self.qp.set_weights(self.weights)
            self.backend = make_backend(self.qp.data, solver)
        self.integrator = Integrator(r, self.T)
        self.z = np.zeros((n, r))
        self.plan = np.zeros((self.horizon.c, n))
        self._plan_prev = np.zeros((self.horizon.c, n))
        # q_hat of (18) from the mean of the last two plans (PREDICT_WITH_PLAN), else the free
        # response only
        self._half_F0 = np.ascontiguousarray(0.5 * self.qp.Fs[0] * PREDICT_WITH_PLAN)
        self._Ls0 = np.ascontiguousarray(self.horizon.Ls[0])
        # the same for the velocity at the instants (the torque rows' states)
        if self._torque:
            self._half_F1 = np.ascontiguousarray(0.5 * self.qp.Fs[1] * PREDICT_WITH_PLAN)
            self._Ls1 = np.ascontiguousarray(self.horizon.Ls[1])
        self.x = np.zeros(self.qp.nv)
        self._s_plan = self.x[self.qp.nu:]
        self._Q = np.zeros((p + 1, n))
        self._xdes = np.zeros((p + 1, 3))
        self._xd_des = np.zeros((p + 1, 3))
        # x'(sigma_i), a view for m = 3 (the angular part of a pose task is 0)
        self._v = self._xd_des[1:] if self.m == 3 else np.zeros((p, self.m))
        self._sig_all = np.zeros(p + 1)
        self._inv_length = 1.0
        self._scaled_preview = ik.preview == 'scaled' or (r == 3 and JERK_SCALED_PREVIEW)
        # ik.preview 'blended': instant i previews at the rate s^a_i (PREVIEW_WINDOW)
        self._blend = None
        if ik.preview == 'blended' and not self._scaled_preview and self.blends_preview:
            self._blend = np.clip(1.0 - self.horizon.tau / PREVIEW_WINDOW, 0.0, 1.0)
        self._ec = np.zeros(self.m)
        # the CLIK term per instant: K e_c for all (19), or K e(tau_i) at r = 3
        self._predicted_correction = PREDICTED_CORRECTION and r == 3
        self._ec_tau = np.zeros((p, self.m)) if self._predicted_correction \
            else self._ec.reshape(1, self.m)
        self._tau = self.horizon.tau
        self._Jm = kin.J[1:p + 1, :self.m, :]      # views: the kinematics writes them in place
        self._Jez = kin.Je[1:p + 1, 2, :]
        # REACH_CAP: the bend of each instant's interval and the cap on its s_i (None: uncapped)
        self._bend = np.zeros((p, 3))
        self._s_reach = np.ones(p)
        self._brake_rate = np.zeros(p)
        self._caps = self._s_reach if REACH_CAP and self.caps_reach and r >= 2 else None
        self._xd_inst = self._xd_des[1:]            # x'(sigma_i), a view
        self._elbow_rate = np.zeros(p)
        self._u = np.zeros(n)
        self._z_next = np.zeros((n, r))
        self._u_lo, self._u_hi = self.limits.lower[r], self.limits.upper[r]
        self._qdd_max = np.ascontiguousarray(self.limits.upper[2])
        self._braking = BRAKING_CORRECTION and self.brakes_correction
        # (e_c block, its Jacobian rows), views braked apart: position, and orientation for
        # m = 6; the Jacobian at q0 (r = 3, evaluated there) or at q_hat(tau_1)
        J_c = kin.J[0] if self._predicted_correction else kin.J[1]
        self._braked_pos = (self._ec[:3], J_c[:3])
        self._braked_rot = (self._ec[3:], J_c[3:6]) if self.m == 6 else None
        #: r = 2: the applied acceleration moves by at most qddd_max T a tick (MOVE_RATE)
        self.move_rate = move_rate and r == 2    # the rate box; r = 3 bounds the jerk itself
        self._first_move = move_rate
        self._delta_u = self.T * self.limits.upper[3]
        # the limit test of the next state (kernels.advance): max(C z - h) <= LIMIT_SLACK
        self._C_safe, self._h = self._safety_rows()
        self.trajectory = None
        self._table = None
        self.R_des = np.eye(3)
        self.stop_requested = False
        self.s_cap = 1.0
        self.cmd = Command(q=np.zeros(n), qd=np.zeros(n), qdd=np.zeros(n), u=np.zeros(n))
        self.stats = Stats()

    # ------------------------------------------------------------------ state
    @property
    def order(self) -> int:
        """r."""
        return self.cfg.order

    def reset(self, q, qd=None, qdd=None) -> None:
        """Set the reference state z0 (15) from a joint state [rad, rad/s, rad/s^2]."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise InputError(f'q must be {self.n} finite values, got {q!r}')
        self.z[:] = 0.0
        self.z[:, 0] = q
        for d, val in ((1, qd), (2, qdd)):
            if val is not None and d < self.order:
                self.z[:, d] = val
        self.plan[:] = 0.0
        self.x[:] = 0.0
        self.x[self.qp.nu:] = 1.0
        self._u[:] = 0.0
        self._write_command()

    def start(self, trajectory, q, qd=None, qdd=None) -> None:
        """Begin a trajectory (x(sigma), x'(sigma)) from the joint state (z0 = measured state)."""
        self.reset(q, qd, qdd)
        self._set_trajectory(trajectory)
        self.cmd.sigma = 0.0
        self.cmd.s = 1.0
        self.s_cap = 1.0
        self.stop_requested = False
        self.kin.evaluate(self.z[None, :, 0])
        self.R_des = self.kin.R[0].copy()

    def warm_up(self, q, ticks: int = WARM_UP_TICKS) -> None:
        """Run a few ticks on a 1 mm segment from q, then rest at q with fresh statistics.

        The first tick compiles (or loads from numba's disk cache, 0.4 s measured) the
        kernels; a node calls this before its timer starts so that no tick pays for it.
        """
        self.kin.evaluate(np.asarray(q, dtype=float)[None, :])
        x0 = self.kin.x[0].copy()
        segment = SplinePath(np.stack([x0, x0 + WARM_UP_SEGMENT]))
        self.start(Trajectory(segment, WARM_UP_DURATION), q)
        for _ in range(ticks):
            self.step()
        self.hold()
        self.reset(q)
        self.stats = Stats()

    def follow(self, trajectory) -> None:
        """Switch to a new trajectory from the current reference state (preemption)."""
        self._set_trajectory(trajectory)
        self.cmd.sigma = 0.0
        self.s_cap = 1.0
        self.stop_requested = False

    def _set_trajectory(self, trajectory) -> None:
        length = float(getattr(trajectory, 'length', 1.0))
        self._inv_length = 1.0 / length if length > 0.0 else 0.0
        self.trajectory = trajectory
        # the 1 ms path interpolates a table (paths.sampled); a caller with a deadline builds
        # it beforehand (the ROS node does, in its worker thread)
        self._table = trajectory if isinstance(trajectory, SampledTrajectory) \
            else SampledTrajectory(trajectory)

    def hold(self) -> None:
        """Drop the trajectory: brake to rest within the limits, then hold position."""
        self.trajectory = None

    def request_stop(self) -> None:
        """Stop along the path.

        s is capped by a ramp from its value down to 0 at a rate of 1 / ik.stop_time [1/s], so
        the TCP stays on the path while it slows down.
        """
        if not self.stop_requested:
            self.s_cap = min(self.s_cap, self.cmd.s)
        self.stop_requested = True

    @property
    def done(self) -> bool:
        """The trajectory's nominal time has elapsed and the reference is at rest."""
        if self.trajectory is None:
            return True
        rest = self.order == 1 or np.max(np.abs(self.z[:, 1])) < 1e-4
        if rest and self.order == 3:    # the acceleration is a state: a zero of qd is no rest
            rest = np.max(np.abs(self.z[:, 2])) < REST_ACCELERATION
        return (self.cmd.sigma >= self.trajectory.duration or (
            self.stop_requested and self.s_cap <= 0.0)) and rest

    # ------------------------------------------------------------------ one tick
    def step(self, measured_tcp=None) -> Command:
        """One period: solve, apply u_1, return the next reference (q, qd, qdd) and s."""
        t0 = time.perf_counter()
        cmd = self.cmd
        if self.trajectory is None:
            self._brake('idle')
        else:
            ok = self._solve(measured_tcp)
            if ok:
                excess = kernels.advance(self.x, self._u_lo, self._u_hi, self.z,
                                         self.integrator.phi_t, self.integrator.gamma,
                                         self._C_safe, self._h, self._z_next, self._u,
                                         self._move_scale)
                if excess > LIMIT_SLACK:
                    self._brake('unsafe')
                else:
                    self.z[:] = self._z_next
                    s1 = float(self.x[self.qp.applied_scaling])
                    cmd.sigma += self.T * cmd.s
                    cmd.s = min(max(s1, 0.0), self.s_cap)   # s_cap <= 1
                    cmd.braking = False
                    cmd.ok = True
                    cmd.status = 'ok'
            else:
                self.stats.failures += 1
                self._brake(cmd.status)
            if self.stop_requested:
                self.s_cap = max(0.0, self.s_cap - self.T / self.cfg.stop_time)
        self.stats.ticks += 1
        self._write_command()
        cmd.solve_time = time.perf_counter() - t0
        return cmd

    def _brake(self, status: str) -> None:
        self.cmd.ok = status == 'idle'
        braking_input(self.z, self.limits, self.T, self._u)
        if self._torque:    # the stop is a move too: cut into the torque limits
            self._brake_torque()
        self.integrator.step(self.z, self._u)
        self.plan[:] = 0.0
        self.cmd.s = 0.0
        self.cmd.braking = True
        self.cmd.status = status
        if status != 'idle':
            self.stats.brakes += 1

    def _brake_torque(self) -> None:
        """Cut the stopping move into the torque limits (kernels.torque_feasible_brake)."""
        q, qd, M, h = self._Q[0], self._Vd[0], self._M[0], self._bias[0]     # buffers
        q[:] = self.z[:, 0]
        qd[:] = self.z[:, 1]
        self.kin.dynamics(q, qd, M, h)
        frac = kernels.torque_feasible_brake(self._u, M, h, self._tau_max, q, qd,
                                             self.limits.lower[0], self.limits.upper[0],
                                             self.T)
        if frac < 1.0:
            self.stats.torque_limited_brakes += 1

    def _safety_rows(self):
        """Return (C, h): the limit rows C z <= h of a state z, (10)-(11) and (23)-(24).

        Per joint the rows are q <= Q, -q <= -Q_min, qd <= Qd, -qd <= -Qd_min,
        qd - alpha q <= beta, gamma q - qd <= -delta; C (k n, n r) acts on z.reshape(-1) =
        (q_1, qd_1, .., q_2, ..), joint-major as (15).
        """
        lo, hi, n, r = self.limits.lower, self.limits.upper, self.n, self.order
        one, zero = np.ones(n), np.zeros(n)
        alpha, beta, gamma, delta = self.limits.viability()
        rows = [(one, zero, hi[0]), (-one, zero, -lo[0])]
        if r >= 2:
            rows += [(zero, one, hi[1]), (zero, -one, -lo[1]), (-alpha, one, beta),
                     (gamma, -one, -delta)]
        cq, cqd, h = (np.array(col) for col in zip(*rows))
        C = np.zeros((cq.shape[0], n, n, r))
        jj = np.arange(n)
        C[:, jj, jj, 0] = cq
        if r >= 2:
            C[:, jj, jj, 1] = cqd
        return C.reshape(cq.shape[0] * n, n * r), h.reshape(-1)

    def _write_command(self) -> None:
        cmd, z = self.cmd, self.z
        cmd.q[:] = z[:, 0]
        cmd.qd[:] = z[:, 1] if self.order >= 2 else self._u
        if self.order >= 3:
            cmd.qdd[:] = z[:, 2]
        elif self.order == 2:
            cmd.qdd[:] = self._u
        else:
            cmd.qdd[:] = 0.0
        cmd.u[:] = self._u

    def _predict_and_evaluate(self) -> None:
        """q_hat(tau_i) = Ls[0] z0 + Fs[0] plan (14), then kinematics at [q0, q_hat]."""
        kernels.predict_configurations(self._Ls0, self.z, self._half_F0, self.plan,
                                       self._plan_prev, self._Q)
        # at q0: x, R for e_c (and J for de_c/dt at r = 3)
        self.kin.evaluate(self._Q, jacobians_from=0 if self._predicted_correction else 1,
                          poses_until=1)

    def _task_terms(self, measured_tcp) -> None:
        """x'(sigma_i) of (19) at the previews, e_c at sigma0, |d eta / d sigma| for the elbow."""
        kin, m = self.kin, self.m
        sig = self._sig_all
        sig[0] = self.cmd.sigma
        if self._scaled_preview:     # where the path will be at the current rate: s tau_i
            np.multiply(self.horizon.tau, max(self.cmd.s, PREVIEW_MIN_S), out=sig[1:])
            sig[1:] += sig[0]
        elif self._blend is not None:   # s^a_i tau_i: the plan's rate, then (19)'s
            np.power(max(self.cmd.s, PREVIEW_MIN_S), self._blend, out=sig[1:])
            sig[1:] *= self.horizon.tau
            sig[1:] += sig[0]
        else:                        # (19): sigma0 + tau_i
            np.add(sig[0], self.horizon.tau, out=sig[1:])
        self._table.evaluate(sig, self._xdes, self._xd_des)
        if self._caps is not None:     # pinv_reach reads J's position rows: _Jm for m = 3, 6
            self._table.normal_peaks(sig, self._bend)
            kernels.reach_caps(self._Jm, self._bend, self._xd_inst, self._tau, self.cmd.s,
                               self._qdd_max, self._brake_rate, self._s_reach)
        if m != 3:
            self._v[:, :3] = self._xd_des[1:]
        x_now = kin.x[0] if measured_tcp is None else measured_tcp
        np.subtract(self._xdes[0], x_now, out=self._ec[:3])
        if m == 6:
            self._ec[3:] = rotation_error(self.R_des, kin.R[0])
        gain = self.cfg.clik_gain
        if self._braking:
            e_pos, J_pos = self._braked_pos
            gain = kernels.braking_correction(e_pos, J_pos, self._qdd_max, gain)
            if self._braked_rot is not None:
                e_rot, J_rot = self._braked_rot
                kernels.braking_correction(e_rot, J_rot, self._qdd_max, self.cfg.clik_gain)
        else:
            self._ec *= gain
        if self._predicted_correction:
            kernels.predicted_correction(self._ec, gain, self._tau,
                                         self._xd_des[0], self.cmd.s, kin.J[0], self.z[:, 1],
                                         self._ec_tau)
        if self.cfg.secondary_task in ('elbow_height', 'joint_range'):
            # |x'| = L |d eta / d sigma| for an arc-length path: the paper's elbow rate (and
            # the mid-range pull's); like x', it is per nominal second: scaled by the planned
            # s_i, so that the arm stops moving in the null space when the timing law stops
            kernels.elbow_rate(self._xd_des, self._s_plan, self._inv_length, self._elbow_rate)

    def _solve(self, measured_tcp) -> bool:
        self._predict_and_evaluate()
        self._task_terms(measured_tcp)
        qp = self.qp
        qp.update(self.z, self._Jm, self._v, self._ec_tau, self._Jez, self._elbow_rate,
                  self._s_plan)
        if self._torque:
            self._torque_rows()
        bounded = self._first_move
        if bounded:
            qp.set_first_move(self.z, self._u, self._delta_u if self.move_rate else None)
        ok = self._solve_qp(folded=bounded)
        if not ok and bounded:      # the first move's bounds made it infeasible: full bounds
            self.stats.rate_releases += 1
            qp.release_first_move()
            ok = self._solve_qp(folded=False)
        if not ok and self._torque:     # the torque too: keep the path rather than brake
            self.stats.torque_releases += 1
            qp.release_torque()
            ok = self._solve_qp(folded=False)
        if ok:
            self._plan_prev[:] = self.plan
            self.plan[:] = self.x[:qp.nu].reshape(self.horizon.c, self.n)
        self.stats.statuses[self.cmd.status] = self.stats.statuses.get(self.cmd.status, 0) + 1
        return ok

    def _torque_rows(self) -> None:
        """M, h at the start of each move: the state, then q_hat(tau_i) and its velocity."""
        kernels.predict_configurations(self._Ls1, self.z, self._half_F1, self.plan,
                                       self._plan_prev, self._Vd)
        Q, V, kin = self._Q, self._Vd, self.kin
        V[0] = self.z[:, 1]         # the kernel wrote q there; the first move starts at qd0
        for i in range(self._M.shape[0]):
            kin.dynamics(Q[i], V[i], self._M[i], self._bias[i])
        self.qp.set_torque(self._M, self._bias, self._tau_max)

    def _solve_qp(self, folded: bool) -> bool:
        qp, s_cap = self.qp, self.s_cap
        if self.hierarchical:
            return self._solve_hierarchical(s_cap, folded)
        qp.set_scaling_cap(s_cap, self._caps)
        qp.weighted_cost()
        res = self.backend.solve(self.x, update_a=self._torque)
        self.cmd.status = res.status
        return res.ok

    def _solve_hierarchical(self, s_cap: float, folded: bool) -> bool:
        """(20) by the null-space hierarchy (core/hierarchy.py); False if the task level fails."""
        self.qp.set_scaling_cap(s_cap, self._caps)
        res = self.hierarchy.solve(self.x, folded)
        self.cmd.status = res.status
        return res.ok
