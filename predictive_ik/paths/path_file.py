"""YAML path files: a list of named paths, each with the nominal durations to run it at.

Format (keys are checked strictly: unknown, missing or extra keys are errors)::

    paths:
      - {name: X1, kind: circle, center: [0.35, -0.3, 1.3], radius: 0.25, normal: [1, 0, 0],
         start_angle: 0.0, turns: 2, ref_dir: [0, 1, 0], t_tot: [0.5, 1, 2, 4]}
      - {name: X2, kind: sine, start: [0.5, 0.1, 1.2], end: [0.0, 0.1, 1.2], amplitude: 0.2,
         cycles: 2, phase: 0.0, lateral: [0, 0, 1], t_tot: [0.8, 1.2, 1.6, 2.0]}
      - {name: P, kind: points, points: [[0.3, 0, 1.2], [0.4, 0.1, 1.3], ...], t_tot: [2.0]}

Required keys: ``name``, ``kind`` and, per kind, circle: center, radius, normal; sine: start,
end, amplitude, cycles; points: points. Optional: circle: start_angle (0), turns (1), ref_dir
(default of CirclePath); sine: phase (0), lateral ([0, 0, 1]); all: t_tot (list of durations
[s], default [] = the caller's default). Lengths in metres, angles in radians.
"""
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Mapping, Tuple

import yaml

from predictive_ik.errors import ConfigError, InputError
from predictive_ik.paths.circle import CirclePath
from predictive_ik.paths.geometric import GeometricPath
from predictive_ik.paths.sine import DEFAULT_LATERAL, SinePath
from predictive_ik.paths.spline import MIN_POINT_DISTANCE, SplinePath
from predictive_ik.paths.validation import (check_points, check_positive, check_real,
                                            check_unit, check_vector)

_COMMON_REQUIRED = ('name', 'kind')
_COMMON_OPTIONAL = ('t_tot',)
# kind -> (required keys, optional keys)
_KINDS = {
    'circle': (('center', 'radius', 'normal'), ('start_angle', 'turns', 'ref_dir')),
    'sine': (('start', 'end', 'amplitude', 'cycles'), ('phase', 'lateral')),
    'points': (('points',), ()),
}


@dataclass(frozen=True)
class PathSpec:
    """One entry of a path file.

    Attributes:
        name: the path's name (unique in its file).
        path: the geometric path.
        t_tot: nominal durations T_tot [s] to run it at; empty = the caller's default.
    """

    name: str
    path: GeometricPath
    t_tot: Tuple[float, ...]


def _circle(e: Mapping[str, Any], w: str) -> CirclePath:
    ref = e.get('ref_dir')
    return CirclePath(check_vector(e['center'], f'{w}.center', 3, ConfigError),
                      check_positive(e['radius'], f'{w}.radius', ConfigError),
                      check_unit(e['normal'], f'{w}.normal', ConfigError),
                      check_real(e.get('start_angle', 0.0), f'{w}.start_angle', ConfigError),
                      check_positive(e.get('turns', 1.0), f'{w}.turns', ConfigError),
                      None if ref is None else check_unit(ref, f'{w}.ref_dir', ConfigError))


def _sine(e: Mapping[str, Any], w: str) -> SinePath:
    return SinePath(check_vector(e['start'], f'{w}.start', 3, ConfigError),
                    check_vector(e['end'], f'{w}.end', 3, ConfigError),
                    check_real(e['amplitude'], f'{w}.amplitude', ConfigError),
                    check_positive(e['cycles'], f'{w}.cycles', ConfigError),
                    check_real(e.get('phase', 0.0), f'{w}.phase', ConfigError),
                    check_unit(e.get('lateral', DEFAULT_LATERAL), f'{w}.lateral', ConfigError))


def _points(e: Mapping[str, Any], w: str) -> SplinePath:
    return SplinePath(check_points(e['points'], f'{w}.points', ConfigError, MIN_POINT_DISTANCE))


_BUILDERS = {'circle': _circle, 'sine': _sine, 'points': _points}


def parse_path_entry(entry: Any, where: str = 'path') -> PathSpec:
    """One mapping of a path file -> PathSpec; ConfigError names ``where.field`` and value."""
    if not isinstance(entry, Mapping):
        raise ConfigError(f'{where} must be a mapping, got {entry!r}')
    for key in _COMMON_REQUIRED:
        if key not in entry:
            raise ConfigError(f'{where}.{key} is missing (keys: {sorted(entry)})')
    name = entry['name']
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f'{where}.name must be a non-empty string, got {name!r}')
    kind = entry['kind']
    if kind not in _KINDS:
        raise ConfigError(f'{where}.kind must be one of {tuple(_KINDS)}, got {kind!r}')
    required, optional = _KINDS[kind]
    for key in required:
        if key not in entry:
            raise ConfigError(f'{where}.{key} is missing for kind {kind} '
                              f'(required: {list(_COMMON_REQUIRED + required)})')
    allowed = set(_COMMON_REQUIRED + _COMMON_OPTIONAL + required + optional)
    extra = sorted(str(k) for k in entry if k not in allowed)
    if extra:
        raise ConfigError(f'{where}.{extra[0]} is not a key of kind {kind} '
                          f'(allowed: {sorted(allowed)}), got {entry[extra[0]]!r}')
    t_raw = entry.get('t_tot', [])
    if t_raw is None:
        t_raw = []
    if isinstance(t_raw, (str, bytes)) or not isinstance(t_raw, (list, tuple)):
        raise ConfigError(f'{where}.t_tot must be a list of durations [s], got {t_raw!r}')
    t_tot = tuple(check_positive(v, f'{where}.t_tot[{i}]', ConfigError)
                  for i, v in enumerate(t_raw))
    try:
        path = _BUILDERS[kind](entry, where)
    except InputError as exc:  # a combination the field checks cannot see (e.g. end = start)
        raise ConfigError(f'{where}: {exc}') from exc
    return PathSpec(name, path, t_tot)


def parse_path_file(data: Any, source: str = 'path file') -> List[PathSpec]:
    """Return the PathSpec list of a path file's parsed YAML (see the module docstring)."""
    if not isinstance(data, Mapping) or 'paths' not in data:
        raise ConfigError(f'{source} must be a mapping with the key "paths", got {data!r:.200}')
    extra = sorted(str(k) for k in data if k != 'paths')
    if extra:
        raise ConfigError(f'{source}: unknown top-level key {extra[0]!r} (allowed: paths)')
    entries = data['paths']
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f'paths must be a non-empty list, got {entries!r:.200}')
    specs = []
    seen = {}
    for i, entry in enumerate(entries):
        spec = parse_path_entry(entry, f'paths[{i}]')
        if spec.name in seen:
            raise ConfigError(f'paths[{i}].name duplicates paths[{seen[spec.name]}].name, '
                              f'got {spec.name!r}')
        seen[spec.name] = i
        specs.append(spec)
    return specs


def load_path_file(path) -> List[PathSpec]:
    """Read a YAML path file -> list of PathSpec, in file order.

    Raises:
        ConfigError: missing/unreadable file, bad YAML, or a bad field (named with its value,
            e.g. "paths[1].radius must be > 0, got -0.2").
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f'path file {str(p)!r} cannot be read: {exc}') from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f'path file {str(p)!r} is not valid YAML: {exc}') from exc
    return parse_path_file(data, f'path file {str(p)!r}')
