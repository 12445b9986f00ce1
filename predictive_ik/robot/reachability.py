"""Reachability of a path: static IK at a few of its points, within the joint limits."""
import numpy as np

from predictive_ik.errors import UnreachableError
from predictive_ik.robot.static_ik import static_ik


class UnreachablePoint(UnreachableError):
    """``points[index]`` cannot be reached; ``point`` [m], ``reason`` the static IK's message."""

    def __init__(self, index: int, point, reason: str):
        """Record the index, the point [m] and the reason."""
        self.index, self.point, self.reason = int(index), np.asarray(point).tolist(), reason
        super().__init__(f'point {self.index} {self.point} is unreachable: {reason}')


def check_reachable(kin, robot, points: np.ndarray, samples: int, q_seed) -> np.ndarray:
    """Run static IK (elbow up) at the first, the last and ``samples`` evenly spread points.

    Args:
        kin: a Kinematics owned by the caller's thread.
        robot: RobotConfig (limits).
        points: (N, 3) [m].
        samples: interior samples checked [-].
        q_seed: seed of the first solve [rad]; each solve seeds the next.

    Returns:
        The indices checked.

    Raises:
        UnreachablePoint: the first point that static IK cannot reach within the joint limits.
    """
    n = len(points)
    idx = np.unique(np.round(np.linspace(0, n - 1, samples + 2)).astype(int))
    q = q_seed
    for i in idx:
        try:
            q = static_ik(kin, robot, points[i], q_seed=q)
        except UnreachableError as exc:
            raise UnreachablePoint(i, points[i], str(exc)) from exc
    return idx
