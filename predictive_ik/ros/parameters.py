"""The package configuration as ROS parameters: declare with defaults, read back a Config.

Every field of :class:`predictive_ik.config.Config` becomes a dotted parameter
(``robot.q_max``, ``ik.horizon``, ``solver.backend``, ``sim.payload_mass``, ...), so a node
named ``predictive_ik`` started with ``--params-file config/predictive_ik.yaml`` (or ``-p``
overrides) gets the same numbers as the ROS-free core, validated by the same dataclasses.
Parameters use dynamic typing so that ``200`` may override ``200.0``; the dataclasses convert.
"""
from dataclasses import fields
from typing import Any, Dict, Iterable, Optional, Tuple

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor

from predictive_ik.config import Config, config_from_parameters, load_config

SECTIONS = ('robot', 'ik', 'solver', 'sim')
#: Optional string fields are stored as '' (ROS parameters cannot be None).
_NONE = ''


def _to_ros(value: Any) -> Any:
    if value is None:
        return _NONE
    if isinstance(value, np.ndarray):
        return [float(v) for v in value]
    if isinstance(value, (tuple, list)):
        return [v if isinstance(v, str) else float(v) for v in value]
    if isinstance(value, (bool, int, float, str)):
        return value
    return float(value)


def config_items(config: Config, sections: Iterable[str] = SECTIONS) -> Dict[str, Any]:
    """``{'section.field': ROS-compatible value}`` of ``config``."""
    out = {}
    for section in sections:
        part = getattr(config, section)
        for f in fields(part):
            out[f'{section}.{f.name}'] = _to_ros(getattr(part, f.name))
    return out


def _optional_fields(config: Config) -> Tuple[str, ...]:
    return tuple(name for name, v in ((f'{s}.{f.name}', getattr(getattr(config, s), f.name))
                                      for s in SECTIONS for f in fields(getattr(config, s)))
                 if v is None)


def declare_config_parameters(node, config: Optional[Config] = None,
                              sections: Iterable[str] = SECTIONS,
                              read_only: bool = True) -> Config:
    """Declare the config fields of ``sections`` on ``node`` and return the resulting Config.

    Args:
        node: the rclpy node.
        config: defaults (``load_config()`` when None); sections not declared keep its values.
        sections: which sections become parameters.
        read_only: declare them read-only (the node builds its solver/plant once).

    Raises:
        predictive_ik.errors.ConfigError: an override is invalid (named with its value).
    """
    config = load_config() if config is None else config
    sections = tuple(sections)
    optional = _optional_fields(config)
    values = config_items(config)
    for name, default in config_items(config, sections).items():
        descriptor = ParameterDescriptor(description=f'{name} (see config/predictive_ik.yaml)',
                                         read_only=read_only, dynamic_typing=True)
        values[name] = node.declare_parameter(name, default, descriptor).value
    nested: Dict[str, Dict[str, Any]] = {s: {} for s in SECTIONS}
    for name, value in values.items():
        section, field = name.split('.', 1)
        if name in optional and value == _NONE:
            value = None
        elif isinstance(value, list) and not value:
            value = ()
        nested[section][field] = value
    return config_from_parameters(nested)
