"""Run metrics of Tables I-III (paper, Section IV) and of the whole motion, from one run's log.

Definitions (all in SI units; row k of the log is the state after tick k):

* path error ``e_k = min_l |x_tcp,k - p(l)|`` [m]: distance of the *executed* TCP (the ideal
  plant's reference, or the MuJoCo plant's measured TCP) to the closest point of the geometric
  path (``predictive_ik.paths.distance_to_path``), not to the desired point x(sigma_k);
* *rest*: the first tick k_rest with ``sigma_k >= T_tot`` and ``max_j |qd_j,k| <
  REST_VELOCITY`` (the reference at rest after the task, the controller's ``done``); the run is
  ``finished`` when there is such a tick, ``t_finish`` is its time [s] (None otherwise);
* the *whole run* is every logged tick, from the start of the path until rest and the settle
  time after it (the run loop ends there; an unfinished run: until ``t_max``).
  ``e_max = max e_k`` and ``e_mean = mean e_k`` are taken over it: this is what the user sees;
* the *paper's window* (Table I) is the ticks whose nominal time is still running,
  ``sigma_k < T_tot``: ``e_max_paper``, ``e_mean_paper``, ``s_mean = mean s_k`` and
  ``z_elb_mean = mean z_elb,k`` are taken over it; ``duration`` is the time [s] of its last
  tick (= the scaled duration of the task);
* applied acceleration ``a_k = qdd_k`` [rad/s^2], the logged reference acceleration: the
  applied move u_1 at r = 2, the integrated acceleration at r = 3; before tick 0 the robot is
  at rest, ``a_-1 = 0``. Its one-tick jump is ``da_k = a_k - a_(k-1)``, taken over the
  *motion*: ticks 0..k_rest (all ticks of an unfinished run), so that the settle time after
  rest does not dilute the figures;
* ``chatter``: the share [-] of the motion's ticks on which some joint jumps by more than half
  its range, ``|da_k,j| > CHATTER_FRACTION (qdd_max,j - qdd_min,j) / 2``: with the paper's
  symmetric bound |qdd| <= 12 rad/s^2 the range taken is the bound's magnitude 12 rad/s^2, so
  the threshold is 6 rad/s^2 (issue 13's figure); ``chatter_ticks`` is their number and
  ``qdd_jump_max = max |da_k,j|`` [rad/s^2] the largest jump;
* ``jerk_rms = sqrt(mean_(k,j) (da_k,j / T)^2)`` [rad/s^3] over the motion's ticks and all
  joints (finite-difference jerk of the applied acceleration);
* ``swings``: over the motion's ticks and all joints, the number of excursions of a joint's
  applied acceleration from one bound to the other and back within ``SWING_WINDOW`` (a tick
  counts as at a bound when ``qdd >= SWING_FRACTION qdd_max`` or ``<= SWING_FRACTION
  qdd_min``): an oscillation between the bounds that the one-tick chatter no longer sees once
  the move's rate is bounded; a time-optimal switch from one bound to the other, held there,
  is not one. ``swing_rate`` is their number per second of motion [1/s];
* ``t_solve_mean / p99 / max`` [s]: the controller's step time (``cmd.solve_time``) over all
  logged ticks; ``deadline_misses``: ticks whose step took longer than the period T;
* ``limit_violations``: ticks on which any |q|, |qd|, |qdd| of the reference exceeds its bound
  by more than ``LIMIT_TOL`` (and, with a plant, the measured q and the applied torque);
* torque of the reference (when the caller gives it, :func:`reference_torque`): the inverse
  dynamics ``tau_ref,k = M(q_k-1) qdd_k + h(q_k-1, qd_k-1)`` [N m] of the logged reference,
  the torque that the robot would need to follow it exactly over tick k (the move qdd_k acts
  from the state before the tick; row -1 is taken as row 0, at rest). ``torque_demand = max_(k,j)
  |tau_ref,k,j| / tau_max,j`` [-] over the motion's ticks (above 1: the reference is not
  torque-feasible; the paper bounds the accelerations only) and ``torque_over_ticks`` the
  motion's ticks with some |tau_ref,j| above tau_max,j + ``LIMIT_TOL``; with a plant,
  ``torque_saturated_ticks`` are the ticks whose applied torque sits at its limit on some
  joint (the torque loop clamped it).
"""
from typing import Mapping, Optional

import numpy as np

from predictive_ik.errors import InputError
from predictive_ik.paths import distance_to_path

#: Tolerance of the limit checks [rad, rad/s, rad/s^2, N m] (the core keeps 1e-6 inside).
LIMIT_TOL = 1e-6
#: Percentile of the solve time reported besides mean and max [%].
SOLVE_PERCENTILE = 99.0

#: Reference velocity below which the robot is at rest [rad/s] (the controller's ``done``).
REST_VELOCITY = 1e-4
#: Chatter threshold as a fraction of half the acceleration range (module doc) [-].
CHATTER_FRACTION = 0.5

#: A swing (module doc): at SWING_FRACTION of a bound, to the other bound and back within
#: SWING_WINDOW [-, s]. A reversal at the rate bound takes 6 ms; a joint needs Qd / Qdd,
#: 0.11-0.20 s, to reach its velocity limit, so a move undone within 50 ms is an oscillation.
SWING_FRACTION = 0.8
SWING_WINDOW = 0.05

#: Keys of the metrics dict, in the order of results.json.
METRIC_KEYS = ('e_max', 'e_mean', 'e_max_paper', 'e_mean_paper', 's_mean', 'z_elb_mean',
               'chatter', 'chatter_ticks', 'qdd_jump_max', 'jerk_rms', 'swings', 'swing_rate',
               't_solve_mean',
               't_solve_p99', 't_solve_max', 'deadline_misses', 'limit_violations',
               'solver_failures', 'duration', 'completed', 'finished', 't_finish', 'ticks',
               'torque_demand', 'torque_over_ticks', 'torque_saturated_ticks')


def motion_window(sigma: np.ndarray, t_tot: float) -> np.ndarray:
    """Boolean mask of the paper's window, the ticks with ``sigma_k < T_tot`` (module doc).

    Args:
        sigma: (K,) nominal time after each tick [s].
        t_tot: nominal duration T_tot [s].
    """
    sigma = np.asarray(sigma, dtype=float)
    mask = sigma < t_tot
    if not mask.any():
        mask = np.ones_like(mask)
    return mask


def _over(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """(K,) True where a row of values leaves [lower - tol, upper + tol]."""
    return np.any((values > upper + LIMIT_TOL) | (values < lower - LIMIT_TOL), axis=1)


def limit_violation_ticks(log: Mapping[str, np.ndarray], lower: np.ndarray, upper: np.ndarray,
                          tau_max: Optional[np.ndarray] = None) -> np.ndarray:
    """(K,) mask of the ticks with a violated limit.

    Args:
        log: arrays ``q, qd, qdd`` (K, n) of the reference; optional ``q_meas`` (K, n)
            measured position [rad] and ``tau`` (K, n) applied torque [N m].
        lower, upper: (>= 3, n) bounds of q, qd, qdd [rad, rad/s, rad/s^2] (rows 0..2).
        tau_max: (n,) torque bounds [N m], checked when ``tau`` is logged.
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    bad = np.zeros(np.shape(log['q'])[0], dtype=bool)
    for row, key in enumerate(('q', 'qd', 'qdd')):
        bad |= _over(np.asarray(log[key]), lower[row], upper[row])
    if 'q_meas' in log:
        bad |= _over(np.asarray(log['q_meas']), lower[0], upper[0])
    if tau_max is not None and 'tau' in log:
        tm = np.asarray(tau_max, dtype=float)
        bad |= _over(np.asarray(log['tau']), -tm, tm)
    return bad


def rest_tick(sigma: np.ndarray, qd: np.ndarray, t_tot: float) -> Optional[int]:
    """Return k_rest, the first tick with sigma_k >= T_tot and max_j |qd_k,j| < REST_VELOCITY.

    Args:
        sigma: (K,) nominal time after each tick [s].
        qd: (K, n) reference joint velocity after each tick [rad/s].
        t_tot: nominal duration T_tot [s].

    Returns:
        The tick index, or None when the run never came to rest after the task.
    """
    sigma = np.asarray(sigma, dtype=float)
    qd = np.asarray(qd, dtype=float).reshape(sigma.size, -1)
    at_rest = (sigma >= t_tot) & (np.max(np.abs(qd), axis=1, initial=0.0) < REST_VELOCITY)
    hits = np.flatnonzero(at_rest)
    return int(hits[0]) if hits.size else None


def acceleration_jumps(qdd: np.ndarray) -> np.ndarray:
    """(K, n) one-tick jumps da_k = a_k - a_(k-1) of the applied acceleration, a_-1 = 0 (rest).

    Args:
        qdd: (K, n) applied acceleration after each tick [rad/s^2].
    """
    qdd = np.asarray(qdd, dtype=float)
    return np.diff(qdd, axis=0, prepend=np.zeros((1,) + qdd.shape[1:]))


def chatter_metrics(qdd: np.ndarray, qdd_lower: np.ndarray, qdd_upper: np.ndarray,
                    period: float) -> dict:
    """Chatter share, chatter ticks, largest jump and RMS jerk of ticks ``qdd`` (module doc).

    Args:
        qdd: (K, n) applied acceleration of the ticks to measure [rad/s^2], K >= 1.
        qdd_lower, qdd_upper: (n,) acceleration bounds [rad/s^2].
        period: control period T [s].
    """
    da = acceleration_jumps(qdd)
    if da.shape[0] == 0:
        raise InputError('chatter needs at least one tick, got 0')
    span = np.asarray(qdd_upper, dtype=float) - np.asarray(qdd_lower, dtype=float)
    threshold = CHATTER_FRACTION * 0.5 * span
    jumps = np.abs(da)
    chatter = np.any(jumps > threshold, axis=1)
    return {'chatter': float(np.mean(chatter)),
            'chatter_ticks': int(np.count_nonzero(chatter)),
            'qdd_jump_max': float(np.max(jumps)) if jumps.size else 0.0,
            'jerk_rms': float(np.sqrt(np.mean(np.square(da / period)))) if da.size else 0.0}


def swing_count(qdd: np.ndarray, qdd_lower: np.ndarray, qdd_upper: np.ndarray,
                window_ticks: int) -> int:
    """Count the swings of ticks ``qdd`` (module doc): bound, other bound, back within a window.

    Per joint, the ticks at a bound form runs of one sign; a run of one sign between two runs
    of the other is a swing when the gap from the end of the run before it to the start of the
    run after it is at most ``window_ticks``.

    Args:
        qdd: (K, n) applied acceleration [rad/s^2].
        qdd_lower, qdd_upper: (n,) acceleration bounds [rad/s^2].
        window_ticks: SWING_WINDOW in ticks.
    """
    qdd = np.asarray(qdd, dtype=float)
    side = (np.where(qdd >= SWING_FRACTION * np.asarray(qdd_upper, dtype=float), 1, 0)
            - np.where(qdd <= SWING_FRACTION * np.asarray(qdd_lower, dtype=float), 1, 0))
    count = 0
    for j in range(side.shape[1]):
        ticks = np.flatnonzero(side[:, j])
        if ticks.size < 3:
            continue
        signs = side[ticks, j]
        new = np.flatnonzero(np.diff(signs)) + 1        # first tick of each later run
        starts = np.concatenate(([0], new))
        ends = np.concatenate((new - 1, [ticks.size - 1]))
        run_sign, run_start, run_end = signs[starts], ticks[starts], ticks[ends]
        # runs 1..-2 whose neighbours are of the other sign, and the gap across them
        inner = np.arange(1, run_sign.size - 1)
        gap = run_start[inner + 1] - run_end[inner - 1]
        count += int(np.count_nonzero(gap <= window_ticks))
    return count


def reference_torque(inverse_dynamics, q: np.ndarray, qd: np.ndarray,
                     qdd: np.ndarray) -> np.ndarray:
    """(K, n) tau_ref,k = M(q_k-1) qdd_k + h(q_k-1, qd_k-1) [N m] (module doc; offline).

    Args:
        inverse_dynamics: callable (q, qd, qdd) -> tau (n,), e.g.
            :meth:`predictive_ik.robot.kinematics.Kinematics.inverse_dynamics`.
        q, qd, qdd: (K, n) reference [rad, rad/s, rad/s^2], row k after tick k.
    """
    q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
    if not q.shape == qd.shape == qdd.shape or q.ndim != 2:
        raise InputError(f'q, qd, qdd must be (K, n) arrays of one shape, got {q.shape}, '
                         f'{qd.shape}, {qdd.shape}')
    return np.array([inverse_dynamics(q[max(k - 1, 0)], qd[max(k - 1, 0)], qdd[k])
                     for k in range(q.shape[0])])


def torque_metrics(tau_ref: Optional[np.ndarray], tau_limit: Optional[np.ndarray],
                   tau_applied: Optional[np.ndarray] = None,
                   tau_max: Optional[np.ndarray] = None) -> dict:
    """torque_demand, torque_over_ticks (of tau_ref) and torque_saturated_ticks (module doc).

    Args:
        tau_ref: (K, n) torque of the reference over the motion's ticks [N m], or None.
        tau_limit: (n,) torque limits [N m] of the demand, or None.
        tau_applied: (K', n) applied torque of a plant [N m], or None (ideal plant).
        tau_max: (n,) the plant's torque limits [N m].
    Returns a dict whose values are None where the input is missing.
    """
    out = {'torque_demand': None, 'torque_over_ticks': None, 'torque_saturated_ticks': None}
    if tau_ref is not None and tau_limit is not None:
        lim = np.asarray(tau_limit, dtype=float).reshape(-1)
        if not np.all(lim > 0.0):
            raise InputError(f'tau_limit must be > 0 [N m], got {lim!r}')
        tau_abs = np.abs(np.asarray(tau_ref, dtype=float))
        ratio = tau_abs / lim
        out['torque_demand'] = float(ratio.max()) if ratio.size else 0.0
        # over by more than the limit checks' tolerance: a move the QP put on its torque
        # row sits there to the solver's accuracy (ratios of 1 + 1e-9 were counted before)
        over = tau_abs > lim + LIMIT_TOL
        out['torque_over_ticks'] = int(np.count_nonzero(np.any(over, axis=1)))
    if tau_applied is not None and tau_max is not None:
        at = np.abs(np.asarray(tau_applied, dtype=float)) >= np.asarray(tau_max) - LIMIT_TOL
        out['torque_saturated_ticks'] = int(np.count_nonzero(np.any(at, axis=1)))
    return out


def compute_metrics(log: Mapping[str, np.ndarray], path, t_tot: float, lower: np.ndarray,
                    upper: np.ndarray, period: float, tau_max: Optional[np.ndarray] = None,
                    solver_failures: int = 0, tau_ref: Optional[np.ndarray] = None,
                    tau_limit: Optional[np.ndarray] = None) -> dict:
    """Compute the metrics of one run (module doc) as a dict keyed by :data:`METRIC_KEYS`.

    Args:
        log: per-tick arrays ``t, q, qd, qdd, s, sigma, tcp, elbow_z, solve_time`` (row k =
            after tick k), plus ``q_meas`` and ``tau`` for a simulated plant.
        path: the geometric path (a ``GeometricPath``) the TCP should stay on.
        t_tot: nominal duration T_tot [s].
        lower, upper: (>= 3, n) joint bounds (q, qd, qdd).
        period: control period T [s] (the deadline of one step, the jerk's time step).
        tau_max: (n,) torque limits [N m] (simulated plant only).
        solver_failures: the controller's failure count (``ctl.stats.failures``).
        tau_ref: (K, n) torque of the reference (:func:`reference_torque`) [N m], or None.
        tau_limit: (n,) torque limits [N m] that tau_ref is measured against.
    """
    if not t_tot > 0.0:
        raise InputError(f't_tot must be > 0 [s], got {t_tot!r}')
    if not period > 0.0:
        raise InputError(f'period must be > 0 [s], got {period!r}')
    sigma = np.asarray(log['sigma'], dtype=float)
    if sigma.size == 0:
        raise InputError('log must hold at least one tick, got 0')
    win = motion_window(sigma, t_tot)
    e = distance_to_path(path, np.asarray(log['tcp'], dtype=float))
    e_paper = e[win]
    st = np.asarray(log['solve_time'], dtype=float)
    t = np.asarray(log['t'], dtype=float)
    k_rest = rest_tick(sigma, log['qd'], t_tot)
    motion = slice(0, sigma.size if k_rest is None else k_rest + 1)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    out = {
        'e_max': float(np.max(e)),
        'e_mean': float(np.mean(e)),
        'e_max_paper': float(np.max(e_paper)),
        'e_mean_paper': float(np.mean(e_paper)),
        's_mean': float(np.mean(np.asarray(log['s'], dtype=float)[win])),
        'z_elb_mean': float(np.mean(np.asarray(log['elbow_z'], dtype=float)[win])),
    }
    qdd_motion = np.asarray(log['qdd'], dtype=float)[motion]
    out.update(chatter_metrics(qdd_motion, lower[2], upper[2], period))
    swings = swing_count(qdd_motion, lower[2], upper[2], int(round(SWING_WINDOW / period)))
    out['swings'] = swings
    out['swing_rate'] = swings / (qdd_motion.shape[0] * period) if qdd_motion.size else 0.0
    out.update({
        't_solve_mean': float(np.mean(st)),
        't_solve_p99': float(np.percentile(st, SOLVE_PERCENTILE)),
        't_solve_max': float(np.max(st)),
        'deadline_misses': int(np.count_nonzero(st > period)),
        'limit_violations': int(np.count_nonzero(
            limit_violation_ticks(log, lower, upper, tau_max))),
        'solver_failures': int(solver_failures),
        'duration': float(t[np.flatnonzero(win)[-1]]),
        'completed': bool(sigma[-1] >= t_tot),
        'finished': k_rest is not None,
        't_finish': None if k_rest is None else float(t[k_rest]),
        'ticks': int(sigma.size),
    })
    applied = np.asarray(log['tau'])[motion] if tau_max is not None and 'tau' in log else None
    out.update(torque_metrics(None if tau_ref is None else np.asarray(tau_ref)[motion],
                              tau_limit, applied, tau_max))
    return out
