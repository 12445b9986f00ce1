"""Argument checks shared by the path classes and the path-file loader.

Each check names the field and the offending value in its message and raises the error class it
is given: :class:`~predictive_ik.errors.InputError` for constructor arguments,
:class:`~predictive_ik.errors.ConfigError` for fields of a path file.
"""
import math
from numbers import Real
from typing import Any, Type

import numpy as np

from predictive_ik.errors import InputError


def check_real(value: Any, field: str, error: Type[Exception] = InputError) -> float:
    """Check for a finite real number (bool and strings rejected)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.number)):
        raise error(f'{field} must be a finite number, got {value!r}')
    out = float(value)
    if not math.isfinite(out):
        raise error(f'{field} must be a finite number, got {value!r}')
    return out


def check_positive(value: Any, field: str, error: Type[Exception] = InputError) -> float:
    """Check for a finite number > 0."""
    out = check_real(value, field, error)
    if out <= 0.0:
        raise error(f'{field} must be > 0, got {value!r}')
    return out


def check_vector(value: Any, field: str, n: int = 3,
                 error: Type[Exception] = InputError) -> np.ndarray:
    """Check for ``n`` finite numbers; return them as a read-only float array of shape (n,)."""
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise error(f'{field} must be a list of {n} numbers, got {value!r}')
    if len(value) != n:
        raise error(f'{field} must have {n} entries, got {len(value)}: {value!r}')
    arr = np.array([check_real(v, f'{field}[{i}]', error) for i, v in enumerate(value)])
    arr.setflags(write=False)
    return arr


def check_unit(value: Any, field: str, error: Type[Exception] = InputError) -> np.ndarray:
    """Check for a non-zero 3-vector; return it normalised (read-only)."""
    arr = check_vector(value, field, 3, error)
    norm = float(np.linalg.norm(arr))
    if norm < 1e-12:
        raise error(f'{field} must be a non-zero vector, got {value!r}')
    out = arr / norm
    out.setflags(write=False)
    return out


def check_points(value: Any, field: str, error: Type[Exception] = InputError,
                 min_distance: float = 0.0) -> np.ndarray:
    """Check for a list of >= 2 3-D points.

    No two consecutive ones may be closer than ``min_distance`` [m].
    """
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise error(f'{field} must be a list of 3-D points, got {value!r}')
    if len(value) < 2:
        raise error(f'{field} must hold at least 2 points, got {len(value)}: {value!r}')
    pts = np.array([check_vector(p, f'{field}[{i}]', 3, error) for i, p in enumerate(value)])
    gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    bad = np.flatnonzero(gaps <= min_distance)
    if bad.size:
        i = int(bad[0])
        raise error(f'{field}[{i + 1}] duplicates {field}[{i}] (distance {gaps[i]:.3g} m '
                    f'<= {min_distance:.3g} m): {pts[i + 1].tolist()}')
    pts.setflags(write=False)
    return pts
