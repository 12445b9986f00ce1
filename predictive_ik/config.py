"""Typed configuration loaded from a ``ros__parameters`` YAML file (default: config/).

Every number of the package lives in ``config/predictive_ik.yaml``; this module maps it onto
frozen dataclasses and validates it, naming the field and the value of anything out of range.
The defaults of ``IKConfig`` and ``SolverConfig`` are that file's lines (``packaged_defaults``),
so ``IKConfig()`` equals the loaded file's ``ik``.
"""
from dataclasses import dataclass, field, fields, replace
import os
from pathlib import Path
from typing import Any, Mapping, Optional, Tuple

import numpy as np
import yaml

from predictive_ik.errors import ConfigError

PACKAGE_DIR = Path(__file__).resolve().parent
_SOURCE_CONFIG_DIR = PACKAGE_DIR.parent / 'config'


def config_file(name: str) -> Path:
    """Return a file of config/: the source tree's, else the ament share folder's."""
    source = _SOURCE_CONFIG_DIR / name
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('predictive_ik')) / 'config' / name
    except Exception:  # noqa: BLE001 - no ament index: fall back to the source path
        return source


def default_config_path() -> Path:
    """Return the packaged config/predictive_ik.yaml."""
    return config_file('predictive_ik.yaml')


def _vec(name: str, value: Any, n: Optional[int] = None) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if n is not None and arr.size != n:
        raise ConfigError(f'{name} must have {n} entries, got {arr.size}: {value!r}')
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f'{name} must be finite, got {value!r}')
    arr.setflags(write=False)
    return arr


def _positive(name: str, value: float) -> float:
    if not (np.isfinite(value) and value > 0.0):
        raise ConfigError(f'{name} must be > 0, got {value!r}')
    return float(value)


def _choice(name: str, value: str, options: Tuple[str, ...]) -> str:
    if value not in options:
        raise ConfigError(f'{name} must be one of {options}, got {value!r}')
    return value


def parameters_from_yaml(path) -> Mapping[str, Any]:
    """Return the ``ros__parameters`` mapping of the first node in a ROS 2 parameter file."""
    with open(path, encoding='utf-8') as f:
        doc = yaml.safe_load(f) or {}
    for node in doc.values():
        if isinstance(node, Mapping) and 'ros__parameters' in node:
            return node['ros__parameters']
    raise ConfigError(f'{path}: no ros__parameters section')


def _packaged_parameters() -> Mapping[str, Any]:
    """Return the ``ros__parameters`` of the packaged config file, read once."""
    if not _PACKAGED:
        _PACKAGED.update(parameters_from_yaml(default_config_path()))
    return _PACKAGED


_PACKAGED: dict = {}


def _immutable(value: Any) -> Any:
    """YAML lists -> tuples (a dataclass default must be immutable)."""
    if isinstance(value, list):
        return tuple(_immutable(v) for v in value)
    return value


def packaged_defaults(section: str):
    """Return a class decorator that takes every field's default from the packaged YAML.

    Placed below ``@dataclass``: each annotated field's default is its line in section
    ``section`` of the packaged config/predictive_ik.yaml, so the file and the dataclass are
    one source (``IKConfig()`` is the node's controller). Adding or removing a field needs the
    annotation and the YAML line, nothing else; a field without its line, or a line without
    its field, is a ConfigError when the module loads.
    """
    def decorate(cls):
        params = _packaged_parameters().get(section)
        where = f'{default_config_path()} section {section}'
        if not isinstance(params, Mapping):
            raise ConfigError(f'{where} is missing (the defaults of {cls.__name__})')
        names = list(cls.__dict__.get('__annotations__', {}))
        missing = [n for n in names if n not in params]
        if missing:
            raise ConfigError(f'{where}: field {section}.{missing[0]} of {cls.__name__} has '
                              f'no line (every field needs one: it is the default)')
        extra = sorted(set(params) - set(names))
        if extra:
            raise ConfigError(f'{where}: {section}.{extra[0]} = {params[extra[0]]!r} is not '
                              f'a field of {cls.__name__}')
        for name in names:
            setattr(cls, name, _immutable(params[name]))
        return cls
    return decorate


@dataclass(frozen=True)
class RobotConfig:
    """Which robot, which frames and which limits (symmetric: Q_min = -Q_max, ...)."""

    urdf: str
    joints: Tuple[str, ...]
    task_frame: str
    secondary_frame: Optional[str]
    q_max: np.ndarray
    qd_max: np.ndarray
    qdd_max: np.ndarray
    qddd_max: np.ndarray
    q_home: np.ndarray
    q_min: np.ndarray = field(default=None)

    def __post_init__(self):
        n = len(self.joints)
        if n == 0:
            raise ConfigError('robot.joints must name at least one joint, got []')
        object.__setattr__(self, 'joints', tuple(self.joints))
        for name in ('q_max', 'qd_max', 'qdd_max', 'qddd_max', 'q_home'):
            object.__setattr__(self, name, _vec(f'robot.{name}', getattr(self, name), n))
        q_min = -self.q_max if self.q_min is None else _vec('robot.q_min', self.q_min, n)
        object.__setattr__(self, 'q_min', q_min)
        for name in ('qd_max', 'qdd_max', 'qddd_max'):
            bad = np.flatnonzero(getattr(self, name) <= 0.0)
            if bad.size:
                raise ConfigError(f'robot.{name}[{bad[0]}] must be > 0, '
                                  f'got {getattr(self, name)[bad[0]]}')
        bad = np.flatnonzero(self.q_min >= self.q_max)
        if bad.size:
            raise ConfigError(f'robot.q_min[{bad[0]}] must be below q_max, '
                              f'got {self.q_min[bad[0]]}')
        bad = np.flatnonzero((self.q_home < self.q_min) | (self.q_home > self.q_max))
        if bad.size:
            raise ConfigError(f'robot.q_home[{bad[0]}] is outside the limits: '
                              f'{self.q_home[bad[0]]}')

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    def urdf_path(self) -> Path:
        """Return the URDF file: absolute, or relative to predictive_ik/robot/urdf."""
        p = Path(os.path.expanduser(self.urdf))
        return p if p.is_absolute() else PACKAGE_DIR / 'robot' / 'urdf' / p


@dataclass(frozen=True)
@packaged_defaults('ik')
class IKConfig:
    """The IK law: method, order r, horizon, formulation (20)/(21), weights, CLIK gain (19).

    Every default is the packaged config/predictive_ik.yaml's ``ik`` line (packaged_defaults).
    """

    method: str
    period: float
    order: int
    horizon: float
    instants: int
    formulation: str
    weights: Tuple[float, float, float]
    clik_gain: float
    clik_scaled: bool
    task_dim: int
    secondary_task: str
    viability_rho: float
    smoothing: float
    preview: str
    stop_time: float
    torque_limits: bool

    def __post_init__(self):
        _choice('ik.preview', self.preview, ('nominal', 'scaled', 'blended'))
        _choice('ik.method', self.method, ('predictive', 'local'))
        _choice('ik.formulation', self.formulation, ('hierarchical', 'weighted'))
        _choice('ik.secondary_task', self.secondary_task,
                ('elbow_height', 'joint_range', 'minimum_norm', 'none'))
        if self.order not in (1, 2, 3):
            raise ConfigError(f'ik.order must be 1, 2 or 3, got {self.order!r}')
        if self.task_dim not in (3, 6):
            raise ConfigError(f'ik.task_dim must be 3 or 6, got {self.task_dim!r}')
        if not (isinstance(self.instants, int) and self.instants >= 1):
            raise ConfigError(f'ik.instants must be an integer >= 1, got {self.instants!r}')
        _positive('ik.period', self.period)
        _positive('ik.horizon', self.horizon)
        if self.horizon < self.period:
            raise ConfigError(f'ik.horizon must be >= ik.period, got {self.horizon!r}')
        w = tuple(float(x) for x in self.weights)
        if len(w) != 3 or min(w) <= 0.0:
            raise ConfigError(f'ik.weights must be three positive numbers, got {self.weights!r}')
        object.__setattr__(self, 'weights', w)
        if self.clik_gain < 0.0 or not np.isfinite(self.clik_gain):
            raise ConfigError(f'ik.clik_gain must be >= 0, got {self.clik_gain!r}')
        if not 0.0 < self.viability_rho <= 1.0:
            raise ConfigError(f'ik.viability_rho must be in (0, 1], got {self.viability_rho!r}')
        if self.smoothing < 0.0:
            raise ConfigError(f'ik.smoothing must be >= 0, got {self.smoothing!r}')
        _positive('ik.stop_time', self.stop_time)
        if not isinstance(self.torque_limits, (bool, np.bool_)):
            raise ConfigError(f'ik.torque_limits must be true or false, got '
                              f'{self.torque_limits!r}')


@dataclass(frozen=True)
@packaged_defaults('solver')
class SolverConfig:
    """QP back end and its settings (defaults: the packaged YAML's ``solver`` lines)."""

    backend: str
    eps_abs: float
    eps_rel: float
    max_iter: int
    time_limit: float
    polishing: bool
    warm_starting: bool

    def __post_init__(self):
        _choice('solver.backend', self.backend, ('osqp', 'daqp'))
        _positive('solver.eps_abs', self.eps_abs)
        _positive('solver.eps_rel', self.eps_rel)
        if self.max_iter < 1:
            raise ConfigError(f'solver.max_iter must be >= 1, got {self.max_iter!r}')
        if self.time_limit < 0.0:
            raise ConfigError(f'solver.time_limit must be >= 0, got {self.time_limit!r}')


@dataclass(frozen=True)
class SimConfig:
    """MuJoCo plant and P-PI torque loop (Section IV)."""

    timestep: float = 1e-3
    outer_bandwidth: float = 4.0
    inner_bandwidth: float = 11.0
    tau_max: Tuple[float, ...] = ()
    payload_mass: float = 0.0
    inertia_error: float = 0.0
    position_noise: float = 0.0
    velocity_noise: float = 0.0

    def __post_init__(self):
        _positive('sim.timestep', self.timestep)
        _positive('sim.outer_bandwidth', self.outer_bandwidth)
        _positive('sim.inner_bandwidth', self.inner_bandwidth)
        object.__setattr__(self, 'tau_max', _vec('sim.tau_max', self.tau_max))
        for name in ('payload_mass', 'position_noise', 'velocity_noise'):
            if getattr(self, name) < 0.0:
                raise ConfigError(f'sim.{name} must be >= 0, got {getattr(self, name)!r}')


@dataclass(frozen=True)
class Config:
    """Everything in one file."""

    robot: RobotConfig
    ik: IKConfig
    solver: SolverConfig
    sim: SimConfig

    def with_ik(self, **changes) -> 'Config':
        """Return a copy with some ik fields changed (validated)."""
        return replace(self, ik=replace(self.ik, **changes))

    def with_solver(self, **changes) -> 'Config':
        """Return a copy with some solver fields changed (validated)."""
        return replace(self, solver=replace(self.solver, **changes))


def _section(cls, data: Mapping[str, Any], name: str):
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f'unknown field {name}.{unknown[0]} = {data[unknown[0]]!r}')
    try:
        return cls(**data)
    except TypeError as exc:
        raise ConfigError(f'{name}: {exc}') from exc


def config_from_parameters(params: Mapping[str, Any]) -> Config:
    """Build a validated Config from a nested parameter mapping."""
    sections = {'robot': RobotConfig, 'ik': IKConfig, 'solver': SolverConfig, 'sim': SimConfig}
    unknown = sorted(set(params) - set(sections))
    if unknown:
        raise ConfigError(f'unknown section {unknown[0]!r} in the parameters')
    if 'robot' not in params:
        raise ConfigError('the parameters have no robot section')
    return Config(**{name: _section(cls, dict(params.get(name, {})), name)
                     for name, cls in sections.items()})


def load_config(path=None) -> Config:
    """Load and validate a config file (default: the packaged config/predictive_ik.yaml)."""
    return config_from_parameters(parameters_from_yaml(path or default_config_path()))
