"""predictive_ik.paths: Cartesian paths, the timing law (27), closest-point distance, path files.

ROS-free (numpy, scipy, PyYAML).
"""
from predictive_ik.paths.arclength import ArcLengthPath
from predictive_ik.paths.circle import CirclePath
from predictive_ik.paths.distance import closest_points, ClosestPoints, distance_to_path
from predictive_ik.paths.geometric import GeometricPath, PERTURBATION_AMPLITUDE
from predictive_ik.paths.line import LinePath
from predictive_ik.paths.paper import (paper_path, paper_paths_file, PAPER_PERTURBATIONS,
                                       PAPER_T_TOT, path_x1, path_x2)
from predictive_ik.paths.path_file import (load_path_file, parse_path_entry, parse_path_file,
                                           PathSpec)
from predictive_ik.paths.resample import (approach_table, approach_trajectory, geometric_path,
                                          remaining_trajectory, thin_indices)
from predictive_ik.paths.sampled import SampledTrajectory
from predictive_ik.paths.sine import SinePath
from predictive_ik.paths.spline import SplinePath
from predictive_ik.paths.timing import TimingLaw
from predictive_ik.paths.trajectory import Trajectory

__all__ = [
    'ArcLengthPath', 'CirclePath', 'ClosestPoints', 'GeometricPath', 'LinePath',
    'PAPER_PERTURBATIONS',
    'PAPER_T_TOT', 'PERTURBATION_AMPLITUDE', 'PathSpec', 'SampledTrajectory', 'SinePath',
    'SplinePath', 'TimingLaw', 'Trajectory', 'closest_points', 'distance_to_path',
    'load_path_file', 'paper_path', 'paper_paths_file', 'parse_path_entry', 'parse_path_file',
    'path_x1', 'path_x2', 'approach_table', 'approach_trajectory', 'geometric_path',
    'remaining_trajectory', 'thin_indices',
]
