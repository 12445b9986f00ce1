"""One evaluation run: a path at a nominal duration, one IK method, one plant (Section IV).

Every run starts at rest in the static-IK (elbow-up) configuration of the path's first point.

* ``plant='ideal'``: :func:`predictive_ik.core.run_closed_loop`, the joints follow the
  reference exactly; the executed TCP is x(q_ref).
* ``plant='mujoco'``: the IK integrates its own reference every 1 ms tick (``ctl.step()``) and
  the MuJoCo robot under the P-PI torque loop tracks it (``plant.step(cmd.q, cmd.qd,
  cmd.qdd)``); the executed TCP and elbow are the plant's. The CLIK term (19) uses the
  reference TCP (``clik_feedback='reference'``) or the plant's (``'measured'``).

A run ends ``settle`` seconds after the controller's ``done`` (``end='done'``, the default):
the nominal time has reached T_tot and the reference is at rest, so that the whole-run metrics
(``predictive_ik.evaluation.metrics``) see the whole motion, the settling on the end point and
any null-space motion after the task included; or at ``t_max``. With ``end='task'`` it ends
``settle`` seconds after the nominal time has reached T_tot, at rest or not (the run then
counts as finished only if it came to rest within that time).
"""
from dataclasses import dataclass, replace
import os
from pathlib import Path
import time
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
import yaml

from predictive_ik.config import load_config
from predictive_ik.core import make_controller, run_closed_loop
from predictive_ik.core.closed_loop import default_t_max
from predictive_ik.errors import ConfigError, InputError
from predictive_ik.evaluation.metrics import compute_metrics, reference_torque
from predictive_ik.paths import (paper_path, PAPER_T_TOT, parse_path_file,
                                 PERTURBATION_AMPLITUDE, SplinePath, Trajectory)

#: Method name -> IKConfig changes (paper, Section IV: local (9), predictive p = c = 3 and 5
#: with r = 2; Fig. 4: r = 3, p = 3).
METHODS: Dict[str, dict] = {
    'local': {'method': 'local'},
    'shipped': {},          # the configuration file's IK as it is (only the formulation set)
    'predictive-p3': {'method': 'predictive', 'instants': 3},
    'predictive-p5': {'method': 'predictive', 'instants': 5},
    'predictive-p3-r3': {'method': 'predictive', 'order': 3, 'instants': 3},
}
#: Methods of Table I.
DEFAULT_METHODS: Tuple[str, ...] = ('local', 'predictive-p3', 'predictive-p5')
#: Paper, Section IV: X1 with the hierarchical approach (20), X2 with the weighted one (21).
PAPER_FORMULATION = {'X1': 'hierarchical', 'X2': 'weighted'}
DEFAULT_FORMULATION = 'hierarchical'
FORMULATIONS = ('hierarchical', 'weighted')
PLANTS = ('ideal', 'mujoco')
CLIK_FEEDBACK = ('reference', 'measured')
ENDS = ('task', 'done')
#: Default end of a run: at rest after the task (module doc).
DEFAULT_END = 'done'
#: Time simulated after the nominal time reached T_tot [s].
DEFAULT_SETTLE = 0.2


#: How a path file's entry is perturbed for seed k >= 1 (key ``perturbation``):
#: 'default' = the path's own ``perturbed`` (the paper's: every parameter, and every point of a
#: points path, shifted by U(-0.05, 0.05) m), 'points' = the same for a points path, 'shift' =
#: the whole path shifted by one U(-0.05, 0.05) m draw per coordinate, its shape kept (a densely
#: sampled shape whose points were shifted one by one would become a rough one).
PERTURBATIONS = ('default', 'points', 'shift')


@dataclass(frozen=True)
class PathCase:
    """A path to evaluate: name, geometry, formulation, nominal durations [s], perturbation."""

    name: str
    path: object
    formulation: str
    t_tot: Tuple[float, ...]
    perturbation: str = 'default'


def load_eval_path_file(file) -> Dict[str, PathCase]:
    """Load a YAML path file (``predictive_ik.paths.path_file`` format) -> {name: PathCase}.

    Each entry may also carry ``formulation: hierarchical|weighted`` (without it the paper's
    choice for X1/X2, else hierarchical) and ``perturbation`` (one of :data:`PERTURBATIONS`);
    both are removed before the entry is parsed.
    """
    p = Path(file)
    try:
        data = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f'path file {str(p)!r} cannot be read: {exc}') from exc
    extra = {'formulation': {}, 'perturbation': {}}
    allowed = {'formulation': FORMULATIONS, 'perturbation': PERTURBATIONS}
    if isinstance(data, dict) and isinstance(data.get('paths'), list):
        entries = []
        for i, entry in enumerate(data['paths']):
            if isinstance(entry, dict):
                entry = dict(entry)
                for key, seen in extra.items():
                    if key in entry:
                        value = entry.pop(key)
                        if value not in allowed[key]:
                            raise ConfigError(f'paths[{i}].{key} must be one of '
                                              f'{allowed[key]}, got {value!r}')
                        seen[entry.get('name')] = value
            entries.append(entry)
        data = dict(data, paths=entries)
    specs = parse_path_file(data, f'path file {str(p)!r}')
    forms, perts = extra['formulation'], extra['perturbation']
    return {s.name: PathCase(s.name, s.path, forms.get(s.name, _default_formulation(s.name)),
                             s.t_tot, perts.get(s.name, 'default')) for s in specs}


def perturbed_case(case: PathCase, seed: int) -> PathCase:
    """Return the case with its path perturbed by seed (0: unchanged), as ``case.perturbation``.

    Raises:
        InputError: 'shift' or 'points' on a path that is not a points path.
    """
    if seed <= 0:
        return case
    rng = np.random.default_rng(seed)
    if case.perturbation == 'default':
        return replace(case, path=case.path.perturbed(rng))
    if not isinstance(case.path, SplinePath):
        raise InputError(f'perturbation {case.perturbation!r} needs a points path, '
                         f'{case.name!r} is a {type(case.path).__name__}')
    if case.perturbation == 'points':
        return replace(case, path=case.path.perturbed(rng))
    shift = rng.uniform(-PERTURBATION_AMPLITUDE, PERTURBATION_AMPLITUDE, size=3)
    return replace(case, path=SplinePath(case.path.control_points + shift))


def _default_formulation(name: str) -> str:
    return PAPER_FORMULATION.get(str(name).upper(), DEFAULT_FORMULATION)


@dataclass(frozen=True)
class RunSpec:
    """What to run (picklable, for worker processes).

    Attributes:
        path_name: 'X1', 'X2' or a name of ``path_file``.
        t_tot: nominal duration T_tot [s].
        method: a key of :data:`METHODS`.
        seed: 0 = the nominal path, k >= 1 = random perturbation k (``paper_path(name, k)``,
            or ``path.perturbed(default_rng(k))`` for a file's path); also seeds the plant noise.
        plant: 'ideal' or 'mujoco'.
        path_file: YAML path file holding ``path_name`` (None: the paper's paths).
        formulation: override of the path's formulation (None: the path's).
        t_max: longest simulated time [s] (None: ``default_t_max(t_tot)``).
        settle: time simulated after the end of the task [s].
        clik_feedback: 'reference' or 'measured' (mujoco only).
        end: 'done' (the task's nominal time reached T_tot and the reference at rest) or
            'task' (nominal time reached T_tot).
        config_file: package config file (None: the packaged one).
        ik_overrides: ((field, value), ...) applied to the ik config of every method.
        paced: each tick starts a period after the last (``run_closed_loop``), for timing.
    """

    path_name: str
    t_tot: float
    method: str
    seed: int
    plant: str = 'ideal'
    path_file: Optional[str] = None
    formulation: Optional[str] = None
    t_max: Optional[float] = None
    settle: float = DEFAULT_SETTLE
    clik_feedback: str = 'reference'
    end: str = DEFAULT_END
    config_file: Optional[str] = None
    ik_overrides: tuple = ()
    paced: bool = False

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError(f'method must be one of {tuple(METHODS)}, got {self.method!r}')
        if self.plant not in PLANTS:
            raise InputError(f'plant must be one of {PLANTS}, got {self.plant!r}')
        if self.clik_feedback not in CLIK_FEEDBACK:
            raise InputError(f'clik_feedback must be one of {CLIK_FEEDBACK}, '
                             f'got {self.clik_feedback!r}')
        if self.end not in ENDS:
            raise InputError(f'end must be one of {ENDS}, got {self.end!r}')
        if self.formulation is not None and self.formulation not in FORMULATIONS:
            raise InputError(f'formulation must be one of {FORMULATIONS}, '
                             f'got {self.formulation!r}')
        if not (isinstance(self.t_tot, (int, float)) and self.t_tot > 0.0):
            raise InputError(f't_tot must be > 0 [s], got {self.t_tot!r}')
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise InputError(f'seed must be an integer >= 0, got {self.seed!r}')
        if self.t_max is not None and not self.t_max > 0.0:
            raise InputError(f't_max must be > 0 [s], got {self.t_max!r}')
        if not self.settle >= 0.0:
            raise InputError(f'settle must be >= 0 [s], got {self.settle!r}')

    @property
    def run_id(self) -> str:
        """File-name-safe id, e.g. ``X1_T2_predictive-p3_s0_ideal`` (+ ``_<formulation>``)."""
        rid = f'{self.path_name}_T{self.t_tot:g}_{self.method}_s{self.seed}_{self.plant}'
        return rid if self.formulation is None else f'{rid}_{self.formulation}'


@dataclass
class RunResult:
    """A finished run: its spec, per-tick arrays (``np.savez``-able) and metrics."""

    spec: RunSpec
    log: Dict[str, np.ndarray]
    metrics: dict
    formulation: str
    statuses: dict


def resolve_path(spec: RunSpec) -> PathCase:
    """Return the (perturbed) path of a spec, with its formulation."""
    if spec.path_file is None:
        key = spec.path_name.upper()
        if key not in PAPER_T_TOT:
            raise InputError(f'path_name must be X1 or X2 without path_file, '
                             f'got {spec.path_name!r}')
        case = PathCase(key, paper_path(key, seed=spec.seed if spec.seed > 0 else None),
                        _default_formulation(key), PAPER_T_TOT[key])
    else:
        cases = load_eval_path_file(spec.path_file)
        if spec.path_name not in cases:
            raise InputError(f'path_name {spec.path_name!r} is not in {spec.path_file} '
                             f'(has {sorted(cases)})')
        case = perturbed_case(cases[spec.path_name], spec.seed)
    if spec.formulation is not None:
        case = replace(case, formulation=spec.formulation)
    return case


_CONFIGS: Dict[Optional[str], object] = {}
_KINEMATICS: Dict[Optional[str], object] = {}


def _config_and_kinematics(config_file: Optional[str]):
    """Return the package config and one Kinematics per process (stateless between calls)."""
    from predictive_ik.robot.kinematics import default_kinematics
    if config_file not in _CONFIGS:
        _CONFIGS[config_file] = load_config(config_file)
        _KINEMATICS[config_file] = default_kinematics(_CONFIGS[config_file])
    return _CONFIGS[config_file], _KINEMATICS[config_file]


def method_config(config, method: str, formulation: str, ik_overrides=()):
    """Return config with the overrides, then the IK changes of ``method`` and the formulation."""
    if method not in METHODS:
        raise InputError(f'method must be one of {tuple(METHODS)}, got {method!r}')
    if ik_overrides:
        config = config.with_ik(**dict(ik_overrides))
    return config.with_ik(formulation=formulation, **METHODS[method])


class _EndAtTask:
    """Controller proxy whose ``done`` is also true once the nominal time reached T_tot."""

    def __init__(self, controller):
        self._ctl = controller

    def __getattr__(self, name):
        return getattr(self._ctl, name)

    @property
    def done(self) -> bool:
        ctl = self._ctl
        return ctl.done or (ctl.trajectory is not None
                            and ctl.cmd.sigma >= ctl.trajectory.duration)


def run(spec: RunSpec, config=None, kinematics=None) -> RunResult:
    """Execute one run as in the module doc and compute its metrics."""
    from predictive_ik.robot.static_ik import static_ik
    if config is None or kinematics is None:
        config, kinematics = _config_and_kinematics(spec.config_file)
    case = resolve_path(spec)
    cfg = method_config(config, spec.method, case.formulation, spec.ik_overrides)
    traj = Trajectory(case.path, float(spec.t_tot))
    q0 = static_ik(kinematics, cfg.robot, case.path.start)
    ctl = make_controller(kinematics, cfg.robot, cfg.ik, cfg.solver)
    t_max = default_t_max(spec.t_tot) if spec.t_max is None else spec.t_max
    tau_max = None
    if spec.plant == 'ideal':
        proxy = ctl if spec.end == 'done' else _EndAtTask(ctl)
        log = run_closed_loop(proxy, traj, q0, t_max=t_max, settle=spec.settle,
                              paced=spec.paced).as_dict()
    else:
        log, tau_max = _run_mujoco(spec, cfg, ctl, traj, q0, t_max)
    tau_ref = reference_torque(kinematics.inverse_dynamics, log['q'], log['qd'], log['qdd'])
    metrics = compute_metrics(log, case.path, spec.t_tot, ctl.limits.lower, ctl.limits.upper,
                              ctl.T, tau_max, ctl.stats.failures, tau_ref=tau_ref,
                              tau_limit=np.asarray(cfg.sim.tau_max, dtype=float))
    return RunResult(spec, log, metrics, case.formulation, dict(ctl.stats.statuses))


def _run_mujoco(spec: RunSpec, cfg, ctl, traj, q0, t_max):
    """Run the 1 kHz loop IK -> P-PI -> MuJoCo (module doc); return (log, tau_max)."""
    from predictive_ik.sim import robot_plant
    plant = robot_plant(cfg, q0=q0, seed=spec.seed)
    proxy = ctl if spec.end == 'done' else _EndAtTask(ctl)
    extras = {'q_meas': lambda: plant.q, 'qd_meas': lambda: plant.qd, 'tau': lambda: plant.tau}
    log = run_closed_loop(proxy, traj, q0, t_max=t_max, settle=spec.settle,
                          plant=plant,
                          measured_feedback=spec.clik_feedback == 'measured',
                          extras=extras, paced=spec.paced).as_dict()
    log['tau_max'] = np.array(plant.tau_max, dtype=float)
    return log, log['tau_max']


#: Per-tick arrays written to runs/<id>.npz.
NPZ_KEYS = ('t', 'q', 'qd', 'qdd', 's', 'sigma', 'tcp', 'tcp_des', 'elbow_z', 'solve_time',
            'q_meas', 'qd_meas', 'tau', 'tau_max')


def save_run(result: RunResult, runs_dir) -> str:
    """Write ``runs_dir/<run_id>.npz`` (arrays of :data:`NPZ_KEYS` present); returns the name."""
    runs_dir = Path(runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    name = f'{result.spec.run_id}.npz'
    arrays = {k: result.log[k] for k in NPZ_KEYS if k in result.log}
    np.savez(runs_dir / name, **arrays)
    return name


def result_record(result: RunResult, file: str) -> dict:
    """One object of results.json: the spec's identity, the metrics, and the npz file."""
    sp = result.spec
    rec = {'path': sp.path_name, 't_tot': float(sp.t_tot), 'method': sp.method,
           'seed': int(sp.seed), 'plant': sp.plant}
    rec.update(result.metrics)
    rec.update(formulation=result.formulation, clik_feedback=sp.clik_feedback,
               path_file=sp.path_file, statuses=result.statuses, file=file)
    return rec


def run_and_save(spec: RunSpec, runs_dir) -> dict:
    """Worker entry: run, write the npz, return the results.json record (errors recorded).

    The record's ``wall_time`` [s] is the run's wall-clock time (set-up and metrics included).
    """
    t0 = time.monotonic()
    try:
        result = run(spec)
    except Exception as exc:  # noqa: BLE001 - one failed run must not stop a sweep
        return {'path': spec.path_name, 't_tot': float(spec.t_tot), 'method': spec.method,
                'seed': int(spec.seed), 'plant': spec.plant, 'formulation': spec.formulation,
                'error': f'{type(exc).__name__}: {exc}', 'file': None,
                'wall_time': time.monotonic() - t0}
    rec = result_record(result, os.path.join('runs', save_run(result, runs_dir)))
    rec['wall_time'] = time.monotonic() - t0
    return rec


def expand_specs(cases: Sequence[PathCase], methods: Sequence[str], seeds: Sequence[int],
                 plant: str, t_tots: Optional[Sequence[float]] = None, **options):
    """All RunSpecs of a sweep, path x T_tot x method x seed (``options`` go to RunSpec)."""
    specs = []
    for case in cases:
        for t_tot in (t_tots if t_tots else case.t_tot):
            for method in methods:
                for seed in seeds:
                    specs.append(RunSpec(case.name, float(t_tot), method, int(seed), plant,
                                         **options))
    return specs
