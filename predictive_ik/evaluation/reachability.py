"""Reachability of a path by the evaluation's static IK: every sample inside the joint limits.

A path is *reachable* when :func:`predictive_ik.robot.static_ik.static_ik` (the solver that
places the robot at a run's first point, elbow up, ``DEFAULT_MARGIN`` of every joint range kept
free) finds a configuration for each of ``samples`` points equally spaced in arc length, each
seeded with the previous one's solution (so that the samples follow one branch of the arm).
"""
from typing import Iterator, Optional, Sequence, Tuple

import numpy as np

from predictive_ik.errors import UnreachableError

#: Points checked along a path [-].
DEFAULT_SAMPLES = 40


def path_configurations(kin, robot, path, samples: int = DEFAULT_SAMPLES) -> np.ndarray:
    """Return (samples, n) static-IK configurations [rad] along ``path`` (module doc).

    Args:
        kin: the robot's ``Kinematics``.
        robot: its ``RobotConfig`` (limits, q_home).
        path: a ``GeometricPath``.
        samples: points, equally spaced in arc length from start to end (>= 2).

    Raises:
        UnreachableError: a sample is not reached; the message names it and its point.
    """
    from predictive_ik.robot.static_ik import static_ik
    if int(samples) < 2:
        raise ValueError(f'samples must be >= 2, got {samples!r}')
    pts = path.points(np.linspace(0.0, path.length, int(samples)))
    qs = np.zeros((len(pts), robot.n))
    seed = None
    for i, p in enumerate(pts):
        try:
            qs[i] = static_ik(kin, robot, p, q_seed=seed)
        except UnreachableError as exc:
            raise UnreachableError(f'sample {i} of {len(pts)} at {np.round(p, 4).tolist()} '
                                   f'm: {exc}') from exc
        seed = qs[i]
    return qs


def check_path_file(file, seeds: Sequence[int] = (0,), config=None,
                    samples: int = DEFAULT_SAMPLES,
                    names: Optional[Sequence[str]] = None) -> Iterator[Tuple[str, bool]]:
    """Yield (report line, reachable) for every entry and seed of an evaluation path file.

    Args:
        file: YAML path file (``load_eval_path_file`` format).
        seeds: 0 = the nominal path, k >= 1 = its perturbation k (as the runs draw it).
        config: package configuration (default: the packaged one).
        samples: points per path.
        names: only these entries (default: all).
    """
    from predictive_ik.config import load_config
    from predictive_ik.evaluation.experiment import load_eval_path_file, perturbed_case
    from predictive_ik.robot.kinematics import default_kinematics
    config = load_config() if config is None else config
    kin = default_kinematics(config)
    for name, case in load_eval_path_file(file).items():
        if names is not None and name not in names:
            continue
        for seed in seeds:
            path = perturbed_case(case, seed).path
            try:
                qs = path_configurations(kin, config.robot, path, samples)
            except UnreachableError as exc:
                yield f'{name} seed {seed}: UNREACHABLE {exc}', False
                continue
            zs = np.array([kin.elbow(q)[2] for q in qs])
            yield (f'{name} seed {seed}: reachable, length {path.length:.3f} m, elbow z '
                   f'{zs.min():.3f}-{zs.max():.3f} m'), True
