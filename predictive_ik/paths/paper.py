"""The reference paths X1 and X2 of the paper (Section IV) and their random perturbations."""
from numbers import Integral
from pathlib import Path
from typing import Optional

import numpy as np

from predictive_ik.config import config_file
from predictive_ik.errors import InputError
from predictive_ik.paths.circle import CirclePath
from predictive_ik.paths.geometric import GeometricPath
from predictive_ik.paths.sine import SinePath

# Paper, Section IV, path X1: circle in the plane x = 0.35 m, centre P1, radius 0.25 m, twice.
X1_CENTER = (0.35, -0.3, 1.3)       # [m]
X1_RADIUS = 0.25                    # [m]
X1_NORMAL = (1.0, 0.0, 0.0)
X1_TURNS = 2.0
X1_START_ANGLE = 0.0                # [rad] from +y: starts at (0.35, -0.05, 1.3)
X1_REF_DIR = (0.0, 1.0, 0.0)
# Paper, Section IV, path X2: z = 1.2 + 0.2 sin(4 pi - 8 pi x) in the plane y = 0.1 m from
# P2 = (0.5, 0.1, 1.2) (printed as (0.5, 1, 1.2), a typo) to P3 = (0, 0.1, 1.2) m; see
# SinePath for the mapping onto (start, end, amplitude, cycles, phase).
X2_START = (0.5, 0.1, 1.2)          # [m]
X2_END = (0.0, 0.1, 1.2)            # [m]
X2_AMPLITUDE = 0.2                  # [m]
X2_CYCLES = 2.0                     # 8 pi rad/m * 0.5 m / (2 pi)
X2_PHASE = 0.0                      # 4 pi - 8 pi * 0.5 [rad]
X2_LATERAL = (0.0, 0.0, 1.0)
# Paper, Section IV: the nominal durations T_tot [s] studied for each path.
PAPER_T_TOT = {'X1': (0.5, 1.0, 2.0, 4.0), 'X2': (0.8, 1.2, 1.6, 2.0)}
# Paper, Section IV: ten random perturbations per reference path.
PAPER_PERTURBATIONS = 10


def path_x1() -> CirclePath:
    """X1: the circle of centre (0.35, -0.3, 1.3) m, R = 0.25 m in x = 0.35 m, two turns.

    Starts at (0.35, -0.05, 1.3) m and first moves towards +z (see CirclePath).
    """
    return CirclePath(X1_CENTER, X1_RADIUS, X1_NORMAL, X1_START_ANGLE, X1_TURNS, X1_REF_DIR)


def path_x2() -> SinePath:
    """X2: z = 1.2 + 0.2 sin(4 pi - 8 pi x), y = 0.1 m, from x = 0.5 m to x = 0."""
    return SinePath(X2_START, X2_END, X2_AMPLITUDE, X2_CYCLES, X2_PHASE, X2_LATERAL)


_FACTORIES = {'X1': path_x1, 'X2': path_x2}


def paper_path(name: str, seed: Optional[int] = None) -> GeometricPath:
    """Return the paper's path ``name`` ('X1' or 'X2', any case), nominal or perturbed.

    Args:
        name: 'X1' or 'X2'.
        seed: None gives the nominal path; an integer k >= 0 (0 included) gives
            ``nominal.perturbed(np.random.default_rng(k))``, i.e. every metric parameter
            shifted by U(-0.05, 0.05) m. The paper's ten random paths are seeds 0..9 by
            convention here.
    """
    key = str(name).upper()
    if key not in _FACTORIES:
        raise InputError(f'name must be one of {tuple(_FACTORIES)}, got {name!r}')
    nominal = _FACTORIES[key]()
    if seed is None:
        return nominal
    if isinstance(seed, bool) or not isinstance(seed, Integral) or seed < 0:
        raise InputError(f'seed must be None or an integer >= 0, got {seed!r}')
    return nominal.perturbed(np.random.default_rng(int(seed)))


def paper_paths_file() -> Path:
    """Return config/paper_paths.yaml: the source tree's, else the ament share folder's."""
    return config_file('paper_paths.yaml')
