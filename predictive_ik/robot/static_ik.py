"""Static (position) inverse kinematics with a high elbow: the start configuration of a path.

Solved as the nonlinear program

    min_q  -w_e z_e(q) + w_r / 2 ||q - q_seed||^2
    s.t.   x(q) = x_target,   q_min + m (q_max - q_min) <= q <= q_max - m (q_max - q_min)

(SLSQP, analytic gradients), where z_e is the secondary (elbow) frame height and m the
margin; the small pull towards the seed keeps consecutive solutions along a path continuous.
A few Gauss-Newton steps on the position alone then polish x(q) to ``tol``.
"""
from typing import Optional

import numpy as np
from scipy.optimize import minimize

from predictive_ik.errors import InputError, UnreachableError

#: Fraction of each joint range kept free at both ends [-].
DEFAULT_MARGIN = 0.05
#: Position tolerance of the solution [m].
DEFAULT_TOL = 1e-6
#: Weight of the elbow height [1/m] and of the pull towards the seed [1/rad^2].
ELBOW_WEIGHT = 1.0
SEED_WEIGHT = 0.5
#: SLSQP iteration cap and its function tolerance (on the objective above) [-].
MAX_ITER = 200
FTOL = 1e-12
#: Gauss-Newton polish: steps and damping of (J J^T + d^2 I) [m^2].
POLISH_STEPS = 20
POLISH_DAMPING = 1e-10


def _bounds(limits, margin: float):
    span = limits.q_max - limits.q_min
    return limits.q_min + margin * span, limits.q_max - margin * span


def _polish(kin, q, target, lower, upper, tol):
    """Damped Gauss-Newton on x(q) = target (minimum-norm steps, clipped to the bounds)."""
    for _ in range(POLISH_STEPS):
        err = target - kin.tcp(q)
        if np.linalg.norm(err) <= tol:
            break
        jac = kin.tcp_jacobian(q)
        step = jac.T @ np.linalg.solve(jac @ jac.T + POLISH_DAMPING * np.eye(3), err)
        q = np.clip(q + step, lower, upper)
    return q


def _solve(kin, target, seed, lower, upper, elbow_up, tol):
    w_e = ELBOW_WEIGHT if elbow_up else 0.0

    def cost(q):
        d = q - seed
        value = 0.5 * SEED_WEIGHT * d @ d
        grad = SEED_WEIGHT * d
        if w_e:
            value -= w_e * kin.elbow(q)[2]
            grad = grad - w_e * kin.elbow_z_jacobian(q)[0]
        return value, grad

    constraint = {'type': 'eq', 'fun': lambda q: kin.tcp(q) - target,
                  'jac': kin.tcp_jacobian}
    res = minimize(cost, seed, jac=True, method='SLSQP', bounds=list(zip(lower, upper)),
                   constraints=[constraint], options={'maxiter': MAX_ITER, 'ftol': FTOL})
    q = _polish(kin, np.clip(res.x, lower, upper), target, lower, upper, tol)
    return q, float(np.linalg.norm(kin.tcp(q) - target))


def static_ik(kin, limits, target_xyz, q_seed: Optional[np.ndarray] = None,
              elbow_up: bool = True, *, margin: float = DEFAULT_MARGIN,
              tol: float = DEFAULT_TOL) -> np.ndarray:
    """Find a configuration q [rad] with x(q) = ``target_xyz`` [m] inside the limits, elbow high.

    Args:
        kin: a :class:`~predictive_ik.robot.kinematics.Kinematics` (its task and secondary
            frames are the TCP and the elbow).
        limits: a :class:`~predictive_ik.config.RobotConfig` (``q_min``, ``q_max``, ``q_home``).
        target_xyz: task-frame position to reach [m], (3,).
        q_seed: start of the search [rad] (default: ``limits.q_home``), clipped into the bounds;
            the result stays close to it.
        elbow_up: maximise the elbow height z_e as the secondary objective.
        margin: fraction of each joint range kept free at both ends [-].
        tol: position tolerance [m].

    Returns:
        q (n,) with ``|x(q) - target| <= tol`` and q within the shrunken limits.

    Raises:
        InputError: a malformed target, seed or margin.
        UnreachableError: no such configuration found from the seed nor from ``q_home``.
    """
    target = np.asarray(target_xyz, dtype=float).reshape(-1)
    if target.size != 3 or not np.all(np.isfinite(target)):
        raise InputError(f'target_xyz must be 3 finite numbers [m], got {target_xyz!r}')
    if not 0.0 <= margin < 0.5:
        raise InputError(f'margin must be in [0, 0.5), got {margin!r}')
    lower, upper = _bounds(limits, margin)
    seeds = [limits.q_home if q_seed is None else q_seed]
    if q_seed is not None:
        seeds.append(limits.q_home)
    best = np.inf
    for seed in seeds:
        seed = np.asarray(seed, dtype=float).reshape(-1)
        if seed.size != kin.n or not np.all(np.isfinite(seed)):
            raise InputError(f'q_seed must be {kin.n} finite joint values [rad], got {seed!r}')
        q, err = _solve(kin, target, np.clip(seed, lower, upper), lower, upper, elbow_up, tol)
        if err <= tol:
            return q
        best = min(best, err)
    raise UnreachableError(f'target_xyz {target.tolist()} [m] not reached within the joint '
                           f'limits (margin {margin}): best position error {best:.3g} m')
