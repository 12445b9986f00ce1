"""Joint limits (10)-(12), the linearised viability bounds (23)-(26) and closed-form braking."""
from dataclasses import dataclass

import numpy as np

from predictive_ik.config import RobotConfig


@dataclass(frozen=True)
class JointLimits:
    """Bounds per joint and derivative: lower[d], upper[d] for d = 0 (q) .. 3 (jerk) [SI].

    Attributes:
        lower: (4, n) lower bounds of q, qd, qdd, qddd.
        upper: (4, n) upper bounds.
        rho: (n,) |rho| of Proposition 1, the deceleration the viability lines assume [rad/s^2].
    """

    lower: np.ndarray
    upper: np.ndarray
    rho: np.ndarray

    @classmethod
    def from_config(cls, robot: RobotConfig, viability_rho: float = 1.0) -> 'JointLimits':
        """Symmetric limits of the config, |rho| = viability_rho * Qdd_max."""
        upper = np.stack([robot.q_max, robot.qd_max, robot.qdd_max, robot.qddd_max])
        lower = np.stack([robot.q_min, -robot.qd_max, -robot.qdd_max, -robot.qddd_max])
        rho = viability_rho * robot.qdd_max
        for a in (upper, lower, rho):
            a.setflags(write=False)
        return cls(lower=lower, upper=upper, rho=rho)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.upper.shape[1]

    def viability(self):
        """Lines of Proposition 1: qd <= alpha q + beta (23), qd >= gamma q + delta (24).

        alpha = -|rho| / Qd_max, beta = |rho| Q_max / Qd_max,
        gamma = |rho| / Qd_min (< 0), delta = -gamma Q_min.
        Along the line the deceleration is |alpha| qd <= |rho| for |qd| <= Qd_max.
        """
        alpha = -self.rho / self.upper[1]
        beta = -alpha * self.upper[0]
        gamma = self.rho / self.lower[1]
        delta = -gamma * self.lower[0]
        return alpha, beta, gamma, delta

    def violation(self, z: np.ndarray) -> float:
        """Largest excess of a state z (n, r) over its bounds (q, qd, ... up to r-1) [SI]."""
        r = z.shape[1]
        over = np.maximum(z - self.upper[:r].T, self.lower[:r].T - z)
        return float(max(over.max(), 0.0))


def braking_input(z: np.ndarray, limits: JointLimits, period: float, out: np.ndarray) -> None:
    """Closed-form stopping move: the r-th derivative that brings qd to 0 as fast as allowed.

    r = 1: qd <- 0 (the input is the velocity).
    r = 2: qdd = clip(-qd / T, Qdd_min, Qdd_max); with a viable state this stops inside (10).
    r = 3: jerk drives qdd towards clip(-qd / T, Qdd) within the jerk bounds.
    """
    r = z.shape[1]
    if r == 1:
        out[:] = 0.0
    elif r == 2:
        np.clip(-z[:, 1] / period, limits.lower[2], limits.upper[2], out=out)
    else:
        target = np.clip(-z[:, 1] / period, limits.lower[2], limits.upper[2])
        np.clip((target - z[:, 2]) / period, limits.lower[3], limits.upper[3], out=out)
