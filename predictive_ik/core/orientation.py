"""Axis-angle orientation error for the pose task (m = 6), as the paper prescribes for CLIK."""
import numpy as np


def rotation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """e_o = theta * k of R_des R^T (world frame) [rad]."""
    Re = R_des @ R.T
    cos = np.clip(0.5 * (np.trace(Re) - 1.0), -1.0, 1.0)
    theta = np.arccos(cos)
    w = 0.5 * np.array([Re[2, 1] - Re[1, 2], Re[0, 2] - Re[2, 0], Re[1, 0] - Re[0, 1]])
    if theta < 1e-9:
        return w
    return w * (theta / np.sin(theta)) if np.sin(theta) > 1e-9 else _pi_error(Re)


def _pi_error(Re: np.ndarray) -> np.ndarray:
    k = np.sqrt(np.maximum((np.diag(Re) + 1.0) / 2.0, 0.0))
    return np.pi * k
