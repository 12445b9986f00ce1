"""Run metrics of Tables I-III (paper, Section IV) from the per-tick log of one run.

Definitions (all in SI units):

* path error ``e_k = min_l |x_tcp,k - p(l)|`` [m]: distance of the *executed* TCP (the ideal
  plant's reference, or the MuJoCo plant's measured TCP) to the closest point of the geometric
  path (``predictive_ik.paths.distance_to_path``), not to the desired point x(sigma_k);
* the *motion window* is the ticks whose nominal time is still running, ``sigma_k < T_tot``
  (sigma as logged after tick k). ``e_max = max e_k``, ``e_mean = mean e_k``,
  ``s_mean = mean s_k`` and ``z_elb_mean = mean z_elb,k`` are taken over it;
  ``duration`` is the time [s] of its last tick (= the scaled duration of the task);
* ``t_solve_mean / p99 / max`` [s]: the controller's step time (``cmd.solve_time``) over all
  logged ticks; ``deadline_misses``: ticks whose step took longer than the period T;
* ``limit_violations``: ticks on which any |q|, |qd|, |qdd| of the reference exceeds its bound
  by more than ``LIMIT_TOL`` (and, with a plant, the measured q and the applied torque).
"""
from typing import Mapping, Optional

import numpy as np

from predictive_ik.errors import InputError
from predictive_ik.paths import distance_to_path

#: Tolerance of the limit checks [rad, rad/s, rad/s^2, N m] (the core keeps 1e-6 inside).
LIMIT_TOL = 1e-6
#: Percentile of the solve time reported besides mean and max [%].
SOLVE_PERCENTILE = 99.0

#: Keys of the metrics dict, in the order of results.json.
METRIC_KEYS = ('e_max', 'e_mean', 's_mean', 'z_elb_mean', 't_solve_mean', 't_solve_p99',
               't_solve_max', 'deadline_misses', 'limit_violations', 'solver_failures',
               'duration', 'completed', 'ticks')


def motion_window(sigma: np.ndarray, t_tot: float) -> np.ndarray:
    """Boolean mask of the ticks of the motion, ``sigma_k < T_tot`` (see the module doc).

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


def compute_metrics(log: Mapping[str, np.ndarray], path, t_tot: float, lower: np.ndarray,
                    upper: np.ndarray, period: float, tau_max: Optional[np.ndarray] = None,
                    solver_failures: int = 0) -> dict:
    """Compute the metrics of one run (module doc) as a dict keyed by :data:`METRIC_KEYS`.

    Args:
        log: per-tick arrays ``t, q, qd, qdd, s, sigma, tcp, elbow_z, solve_time`` (row k =
            after tick k), plus ``q_meas`` and ``tau`` for a simulated plant.
        path: the geometric path (a ``GeometricPath``) the TCP should stay on.
        t_tot: nominal duration T_tot [s].
        lower, upper: (>= 3, n) joint bounds (q, qd, qdd).
        period: control period T [s] (the deadline of one step).
        tau_max: (n,) torque limits [N m] (simulated plant only).
        solver_failures: the controller's failure count (``ctl.stats.failures``).
    """
    if not t_tot > 0.0:
        raise InputError(f't_tot must be > 0 [s], got {t_tot!r}')
    sigma = np.asarray(log['sigma'], dtype=float)
    if sigma.size == 0:
        raise InputError('log must hold at least one tick, got 0')
    win = motion_window(sigma, t_tot)
    e = distance_to_path(path, np.asarray(log['tcp'], dtype=float)[win])
    st = np.asarray(log['solve_time'], dtype=float)
    t = np.asarray(log['t'], dtype=float)
    return {
        'e_max': float(np.max(e)),
        'e_mean': float(np.mean(e)),
        's_mean': float(np.mean(np.asarray(log['s'], dtype=float)[win])),
        'z_elb_mean': float(np.mean(np.asarray(log['elbow_z'], dtype=float)[win])),
        't_solve_mean': float(np.mean(st)),
        't_solve_p99': float(np.percentile(st, SOLVE_PERCENTILE)),
        't_solve_max': float(np.max(st)),
        'deadline_misses': int(np.count_nonzero(st > period)),
        'limit_violations': int(np.count_nonzero(
            limit_violation_ticks(log, lower, upper, tau_max))),
        'solver_failures': int(solver_failures),
        'duration': float(t[np.flatnonzero(win)[-1]]),
        'completed': bool(sigma[-1] >= t_tot),
        'ticks': int(sigma.size),
    }
