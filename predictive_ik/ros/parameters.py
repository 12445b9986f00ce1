"""The parameter schema of both nodes: type, default, range, description of every parameter.

A :class:`Spec` describes one ROS parameter. The IK's own settings are not listed by hand:
:func:`config_specs` derives one parameter per field of a config dataclass (``ik.*`` from
``IKConfig``, ``solver.*`` from ``SolverConfig``, the plant's ``sim.*``), typed from its value,
ranged from :data:`CONFIG_RANGES` where a range is known; a field added to or removed from the
dataclass is added or removed here with it. :func:`declare` declares a table of specs on a
node with descriptors (ranges shown by ``ros2 param describe``), :func:`check` gives the
reason a value is refused (None when it is accepted).
"""
from dataclasses import fields, replace
import math
from typing import Any, Dict, Iterable, NamedTuple, Optional

import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)

#: Largest number of prediction instants p (kinematics batch p + 1) [-].
MAX_INSTANTS = 15

_ROS_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
              bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING,
              list: ParameterType.PARAMETER_DOUBLE_ARRAY}


class Spec(NamedTuple):
    """One parameter: Python type (float, int, bool, str, list of floats), default, range."""

    type: type
    default: Any
    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    read_only: bool = False


#: Both nodes.
COMMON = {
    'config_file': Spec(str, '', 'predictive_ik YAML file ("" = packaged config)',
                        read_only=True),
    'frame_id': Spec(str, 'world', 'frame of the paths and poses', read_only=True),
}

#: Ranges of config fields declared as parameters: 'section.field' -> (low, high). The
#: config dataclasses validate the rest (choices, array lengths).
CONFIG_RANGES = {
    'ik.period': (1e-3, 1e-3), 'ik.order': (1, 3), 'ik.horizon': (1e-3, 10.0),
    'ik.instants': (1, MAX_INSTANTS), 'ik.clik_gain': (0.0, 1e4), 'ik.task_dim': (3, 6),
    'ik.viability_rho': (1e-3, 1.0),
    'ik.smoothing': (0.0, 1e6), 'ik.stop_time': (1e-3, 60.0),
    'solver.eps_abs': (1e-12, 1.0), 'solver.eps_rel': (1e-12, 1.0),
    'solver.max_iter': (1, 1_000_000), 'solver.time_limit': (0.0, 1.0),
    'sim.payload_mass': (0.0, 100.0), 'sim.inertia_error': (-0.9, 10.0),
    'sim.position_noise': (0.0, 1.0), 'sim.velocity_noise': (0.0, 10.0),
    'sim.outer_bandwidth': (0.01, 1000.0), 'sim.inner_bandwidth': (0.01, 1000.0),
}

#: ik_node's own run-time parameters (the IK's come from config_specs).
IK_NODE = {
    'approach_speed': Spec(float, 0.1, 'peak speed of the approach [m/s]', 1e-3, 2.0),
    'max_start_distance': Spec(float, 0.3, 'largest TCP - first point distance (after a drift '
                               "stop also: the dropped path's first point) [m]", 0.0, 2.0),
    'approach_threshold': Spec(float, 1e-3, 'start offset without approach segment [m]', 0.0,
                               0.1),
    'max_path_points': Spec(int, 10000, 'largest number of poses [-]', 2, 1_000_000),
    'max_spline_knots': Spec(int, 64, 'knots of the path spline [-]', 3, 5000),
    'reachability_samples': Spec(int, 3, 'interior points checked by static IK [-]', 0, 100),
    'drift_tolerance': Spec(float, 0.05, 'measured - reference gap expected at rest, the '
                            "robot loop's tracking error [rad]", 1e-4, 3.0),
    'drift_abort': Spec(float, 0.5, 'a larger measured - reference gap brakes at once '
                        '(a collision; a dead joint is caught by repeated '
                        'resynchronisations) [rad]', 1e-4, 6.0),
    'drift_time': Spec(float, 0.2, 'after a gap over its expected bound (the reference is '
                       'resynchronised to the measured state), s stays at 0 until the gap has '
                       'been within the bound this long [s]', 1e-3, 10.0),
    'tracking_bandwidth': Spec(float, 4.0, "bandwidth of the robot's position loop: the lag "
                               'after a stall or a late tick decays with 3 / (2 pi f) [Hz]',
                               0.01, 1000.0),
    'state_timeout': Spec(float, 0.02, 'joint_states older than this: slow down along the '
                          'path [s]', 1e-3, 10.0),
    'state_brake_timeout': Spec(float, 0.1, 'joint_states older than this: brake at the '
                                'acceleration limits, resume when back [s]', 1e-3, 10.0),
    'stall_warning_time': Spec(float, 2.0, 'warn once when s < 0.05 this long while tracking '
                               '(0: never) [s]', 0.0, 600.0),
    'publish_joint_trajectory': Spec(bool, False,
                                     'also publish predictive_ik/joint_trajectory'),
}
#: ik_node's parameters read once at start.
IK_NODE_STARTUP = {
    'disable_gc': Spec(bool, True, 'keep the garbage collector off the 1 ms path',
                       read_only=True),
    'trace_size': Spec(int, 0, 'rows of the debug tick trace (0 = off)', 0, 10_000_000,
                       read_only=True),
    'trace_file': Spec(str, '', 'the tick trace is written here (.npz) when the node ends',
                       read_only=True),
    'path_worker': Spec(str, 'process', 'where paths are prepared: process (no GIL shared '
                        'with the 1 ms loop) or thread', read_only=True),
}

#: sim_node's own parameters.
SIM_NODE = {
    'seed': Spec(int, 0, 'seed of the measurement noise', 0, 2 ** 31 - 1, read_only=True),
    'realtime_factor': Spec(float, 1.0, 'simulated / wall time, 0 = as fast as possible', 0.0,
                            100.0),
    'publish_clock': Spec(bool, False, 'publish /clock and stamp with simulated time',
                          read_only=True),
    'tcp_pose_decimation': Spec(int, 10, 'publish the TCP pose every N ticks', 1, 1000),
    'command_timeout': Spec(float, 0.05, 'continue the last command this long, then hold [s]; '
                            '0 = hold it as it is', 0.0, 10.0),
}
#: Fields of the sim section that sim_node exposes (the plant is built once: read-only).
SIM_FIELDS = ('payload_mass', 'inertia_error', 'position_noise', 'velocity_noise',
              'outer_bandwidth', 'inner_bandwidth')


def ros_value(value) -> Any:
    """Return a config value as a ROS parameter value (tuples, arrays -> lists of floats)."""
    if isinstance(value, (tuple, list, np.ndarray)):
        return [float(v) for v in value]
    if isinstance(value, np.floating):
        return float(value)
    return value


def config_specs(section_name: str, section, only: Optional[Iterable[str]] = None,
                 read_only: Iterable[str] = ()) -> Dict[str, Spec]:
    """One Spec per field of the config dataclass ``section`` (or of the fields ``only``).

    Names are ``section_name.field``; types follow the values; ranges come from
    :data:`CONFIG_RANGES`; ``read_only`` lists field names that may not change at run time.
    """
    read_only = set(read_only)
    out = {}
    for f in fields(section):
        if only is not None and f.name not in only:
            continue
        name = f'{section_name}.{f.name}'
        value = ros_value(getattr(section, f.name))
        lo, hi = CONFIG_RANGES.get(name, (None, None))
        out[name] = Spec(type(value), value, f'{name} of config/predictive_ik.yaml', lo, hi,
                         f.name in read_only)
    return out


def descriptor(spec: Spec) -> ParameterDescriptor:
    """Return the ParameterDescriptor of a Spec (type, description, range, read-only)."""
    d = ParameterDescriptor(description=spec.description, type=_ROS_TYPES[spec.type],
                            read_only=spec.read_only)
    if spec.lo is not None and spec.type is float:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                     to_value=float(spec.hi), step=0.0)]
    elif spec.lo is not None and spec.type is int:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi),
                                        step=1)]
    return d


def declare(node, specs: Dict[str, Spec]) -> Dict[str, Any]:
    """Declare every spec on ``node``; return name -> value (overrides applied)."""
    return {name: node.declare_parameter(name, spec.default, descriptor(spec)).value
            for name, spec in specs.items()}


def apply_config(config, values: dict):
    """Return ``config`` with the ``ik.*`` and ``solver.*`` parameter ``values`` applied.

    Raises:
        ConfigError: a value the config dataclasses refuse (named with the field).
    """
    parts = {'ik': {}, 'solver': {}}
    for name, value in values.items():
        section, field = name.split('.', 1)
        if section in parts:
            if isinstance(getattr(getattr(config, section), field), tuple):
                value = tuple(float(v) for v in value)
            parts[section][field] = value
    return replace(config, ik=replace(config.ik, **parts['ik']),
                   solver=replace(config.solver, **parts['solver']))


def check(specs: Dict[str, Spec], name: str, value) -> Optional[str]:
    """Reason why ``value`` is refused for ``name`` (outside its range, NaN), None if fine."""
    spec = specs.get(name)
    if spec is None or spec.lo is None:
        return None
    if not (isinstance(value, (int, float)) and not isinstance(value, bool)
            and not math.isnan(value) and spec.lo <= value <= spec.hi):
        return f'{name} = {value!r} outside [{spec.lo}, {spec.hi}]'
    return None
