"""Issue 13's acceptance measured on a path set: runs, one line per run, a verdict per run.

The runs: every entry of the path file at each of its T_tot, the shipped configuration
(method ``shipped``: the config file's IK, only the formulation set) with each formulation,
plus the local method (the path's own formulation), on seeds 0..N (0 = nominal, k = the
entry's perturbation k), ideal plant, each until rest (``end='done'``).

Verdict of a predictive run (:func:`verdict`), from the whole-run metrics
(:mod:`predictive_ik.evaluation.metrics`):

* ``finish``: sigma reached T_tot and the reference came to rest;
* ``limits``: no tick over a limit (and no run error);
* ``chatter``: chatter share <= :data:`CHATTER_MAX` (0.5 % of the ticks until rest);
* ``vs local``: whole-run e_max <= e_max(local) / :data:`LOCAL_RATIO` (3) where the local
  method's whole-run e_max on the same path, T_tot and seed is above :data:`LOCAL_FLOOR`
  (1e-4 m);
* ``slow``: at the entry's slowest T_tot (the largest of two or more), whole-run
  e_max <= :data:`SLOW_E_MAX` (1e-3 m).
"""
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

from predictive_ik.config import config_file
from predictive_ik.evaluation.experiment import (FORMULATIONS, load_eval_path_file, PathCase,
                                                 RunSpec)

CHATTER_MAX = 0.005
LOCAL_RATIO = 3.0
LOCAL_FLOOR = 1e-4
SLOW_E_MAX = 1e-3
LOCAL = 'local'
SHIPPED = 'shipped'


def path_set_file():
    """Return config/path_set.yaml (scripts/make_path_set.py writes it)."""
    return config_file('path_set.yaml')


@dataclass(frozen=True)
class Selection:
    """What to run.

    Attributes:
        paths: entry names (None = all).
        t_tots: nominal durations [s] (None = each entry's own).
        formulations: of the shipped configuration's runs.
        n_perturbed: seeds 0..n_perturbed (0 = nominal).
        local: also run the local method.
    """

    paths: Optional[Tuple[str, ...]] = None
    t_tots: Optional[Tuple[float, ...]] = None
    formulations: Tuple[str, ...] = FORMULATIONS
    n_perturbed: int = 0
    local: bool = True


def select_cases(path_file, paths: Optional[Sequence[str]] = None) -> List[PathCase]:
    """Return the entries of the path file, only ``paths`` (in file order) when given.

    Raises:
        ValueError: a name that is not in the file.
    """
    cases = load_eval_path_file(path_file)
    if paths is None:
        return list(cases.values())
    unknown = [p for p in paths if p not in cases]
    if unknown:
        raise ValueError(f'--paths: {unknown[0]!r} is not in {path_file} (has {sorted(cases)})')
    return [c for c in cases.values() if c.name in set(paths)]


def pathset_specs(path_file, sel: Selection, **options) -> List[RunSpec]:
    """Return the RunSpecs of a selection (``options`` go to every RunSpec)."""
    specs = []
    for case in select_cases(path_file, sel.paths):
        for t_tot in (sel.t_tots or case.t_tot):
            for seed in range(sel.n_perturbed + 1):
                common = dict(path_file=str(path_file), **options)
                for form in sel.formulations:
                    specs.append(RunSpec(case.name, float(t_tot), SHIPPED, seed,
                                         formulation=form, **common))
                if sel.local:
                    specs.append(RunSpec(case.name, float(t_tot), LOCAL, seed, **common))
    return specs


def slow_t_tot(cases: Sequence[PathCase]) -> Dict[str, Optional[float]]:
    """Path name -> its slowest T_tot [s] (None for an entry with fewer than two)."""
    return {c.name: (max(c.t_tot) if len(c.t_tot) >= 2 else None) for c in cases}


def _key(r: dict) -> Tuple[str, float, int]:
    return (r['path'], round(float(r['t_tot']), 9), int(r['seed']))


#: Levels of the hierarchy (20) as the controller names them in a failed level's status.
LEVELS = ('task', 'scaling', 'secondary', 'smoothing')


def failed_levels(rec: dict) -> int:
    """Ticks on which a level of the hierarchy (20) failed (statuses ``<level>:<status>``)."""
    return int(sum(n for status, n in (rec.get('statuses') or {}).items()
                   if status.split(':', 1)[0] in LEVELS))


def verdict(rec: dict, local: Optional[dict], slow: Optional[float]) -> List[str]:
    """Return the failed criteria of one predictive run (module doc); [] = it passes.

    Args:
        rec: the run's results.json record.
        local: the local method's record on the same path, T_tot and seed (None: not run).
        slow: the entry's slowest T_tot [s] (None: no slow case).
    """
    if rec.get('error'):
        return ['error']
    fails = []
    if not rec['finished']:
        fails.append('finish')
    if rec['limit_violations']:
        fails.append('limits')
    if rec['chatter'] > CHATTER_MAX:
        fails.append('chatter')
    if local is not None and not local.get('error') and local['e_max'] > LOCAL_FLOOR \
            and rec['e_max'] > local['e_max'] / LOCAL_RATIO:
        fails.append('vs local')
    if slow is not None and abs(float(rec['t_tot']) - slow) < 1e-9 \
            and rec['e_max'] > SLOW_E_MAX:
        fails.append('slow')
    return fails


HEAD = (f'{"path":<9}{"T_tot":>6} {"method":<22}{"seed":>4} {"fin":>3} {"s_mean":>6} '
        f'{"e_max":>9} {"e_paper":>9} {"chat%":>6} {"jerk":>8} {"swg/s":>6} {"z_elb":>5} '
        f'{"viol":>4} {"fail":>5} {"lvl":>5} {"wall":>6}  verdict')


def method_label(rec: dict) -> str:
    """'shipped/weighted', 'local', ...: the method and, when set, the formulation."""
    if rec['method'] == LOCAL:
        return LOCAL
    return f"{rec['method']}/{rec.get('formulation')}"


def line(rec: dict, fails: Optional[List[str]]) -> str:
    """One compact line of a run (:data:`HEAD`); ``fails`` None = no verdict (local)."""
    lead = f"{rec['path']:<9}{float(rec['t_tot']):>6g} {method_label(rec):<22}{rec['seed']:>4} "
    if rec.get('error'):
        return lead + f"ERROR {rec['error']}"
    v = '' if fails is None else ('PASS' if not fails else 'FAIL ' + ','.join(fails))
    return lead + (f"{'yes' if rec['finished'] else 'no':>3} {rec['s_mean']:>6.3f} "
                   f"{rec['e_max']:>9.2e} {rec['e_max_paper']:>9.2e} "
                   f"{100 * rec['chatter']:>6.2f} {rec['jerk_rms']:>8.3g} "
                   f"{rec.get('swing_rate', float('nan')):>6.1f} "
                   f"{rec['z_elb_mean']:>5.2f} {rec['limit_violations']:>4d} "
                   f"{rec['solver_failures']:>5d} {failed_levels(rec):>5d} "
                   f"{rec.get('wall_time', float('nan')):>6.1f}  {v}")


def report(records: Sequence[dict], cases: Sequence[PathCase]) -> Tuple[List[str], int, int]:
    """Return (lines, predictive runs, passing runs), sorted by path, T_tot, seed, method."""
    slow = slow_t_tot(cases)
    locals_ = {_key(r): r for r in records if r['method'] == LOCAL}
    order = {c.name: i for i, c in enumerate(cases)}
    rows = sorted(records, key=lambda r: (order.get(r['path'], len(order)), float(r['t_tot']),
                                          int(r['seed']), r['method'] == LOCAL,
                                          str(r.get('formulation'))))
    lines, n, ok = [HEAD], 0, 0
    for r in rows:
        if r['method'] == LOCAL:
            lines.append(line(r, None))
            continue
        fails = verdict(r, locals_.get(_key(r)), slow.get(r['path']))
        n += 1
        ok += not fails
        lines.append(line(r, fails))
    return lines, n, ok
