"""Tables I-III in the paper's layout ("ours (paper)"), and the whole-run table.

Ours are means over the seeds of the same (path, T_tot, method, plant). Table I and III use the
ideal-plant runs, Table II the MuJoCo runs of the nominal paths (seed 0) of Fig. 2a-d; their
path errors are the paper's window (sigma < T_tot, ``e_max_paper``), as the paper's. The
ratio columns give e_max(local) / e_max(predictive), computed from the means. The whole-run
table gives what the user sees until rest: the finish, e_max / e_mean over the whole run, the
chatter share and the RMS jerk (``predictive_ik.evaluation.metrics``).
"""
import math
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from predictive_ik.evaluation.metrics import LIMIT_TOL
from predictive_ik.evaluation.paper import (paper_table1, paper_table2, paper_table3,
                                            TABLE2_CASES, TABLE2_METHODS)

NA = 'n/a'
TABLE1_METHODS = ('local', 'predictive-p3', 'predictive-p5')
_SHORT = {'local': 'Local', 'predictive-p3': 'p = 3', 'predictive-p5': 'p = 5',
          'predictive-p3-r3': 'p = 3, r = 3'}
_METRICS1 = (('e_max_paper', 'e_max (sigma < T_tot) [m]'),
             ('e_mean_paper', 'e_mean (sigma < T_tot) [m]'), ('s_mean', 's_mean'),
             ('z_elb_mean', 'z_elb,mean [m]'))
_METRICS2 = (('e_max_paper', 'e_max (sigma < T_tot) [m]'),
             ('e_mean_paper', 'e_mean (sigma < T_tot) [m]'), ('s_mean', 's_mean'))
_AVERAGED = ('e_max', 'e_mean', 'e_max_paper', 'e_mean_paper', 's_mean', 'z_elb_mean',
             'chatter', 'qdd_jump_max', 'jerk_rms', 'swing_rate', 't_solve_mean', 't_solve_p99',
             't_solve_max', 'duration', 't_finish')
_SUMMED = ('deadline_misses', 'limit_violations', 'solver_failures', 'ticks', 'chatter_ticks')
#: Summed over the seeds where every run has them (None: n/a, e.g. no plant, older records).
_SUMMED_OPTIONAL = ('torque_over_ticks', 'torque_saturated_ticks')
#: Largest over the seeds, besides the mean.
_MAXIMA = ('e_max', 'chatter', 'swing_rate', 'torque_demand')

Key = Tuple[str, float, str, str]


def aggregate(records: Iterable[dict]) -> Dict[Key, dict]:
    """(path, t_tot, method, plant) -> means (and sums of the counters) over seeds.

    Each aggregate also has ``n`` (runs), ``seeds`` and ``t_solve_max_all`` (max of maxima);
    records with an ``error`` are skipped but counted in ``errors``.
    """
    groups: Dict[Key, List[dict]] = {}
    errors: Dict[Key, int] = {}
    for r in records:
        key = (str(r['path']), float(r['t_tot']), str(r['method']), str(r['plant']))
        if r.get('error'):
            errors[key] = errors.get(key, 0) + 1
            continue
        groups.setdefault(key, []).append(r)
    out = {}
    for key in set(groups) | set(errors):
        rs = groups.get(key, [])
        agg = {'n': len(rs), 'errors': errors.get(key, 0),
               'seeds': sorted(int(r['seed']) for r in rs)}
        if rs:
            for m in _AVERAGED:
                agg[m] = _mean([r.get(m) for r in rs])
            for m in _SUMMED:
                agg[m] = int(sum(int(r.get(m) or 0) for r in rs))
            for m in _SUMMED_OPTIONAL:
                vals = [r.get(m) for r in rs]
                agg[m] = None if None in vals else int(sum(int(v) for v in vals))
            for m in _MAXIMA:
                vals = [r[m] for r in rs if r.get(m) is not None]
                agg[f'{m}_worst'] = float(max(vals)) if vals else None
            agg['t_solve_max_all'] = float(max(r['t_solve_max'] for r in rs))
            agg['completed'] = int(sum(bool(r.get('completed', True)) for r in rs))
            agg['finished'] = int(sum(bool(r.get('finished', False)) for r in rs))
        out[key] = agg
    return out


def _count(value: Optional[int]) -> str:
    """Format a summed counter, or n/a when a run lacks it."""
    return NA if value is None else str(int(value))


def _mean(values) -> Optional[float]:
    """Mean of the values that are not None (records of older versions lack some keys)."""
    vals = [float(v) for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def _paper_key(metric: str) -> str:
    """Our metric name -> the paper table's column (the paper's window has no suffix)."""
    return metric[:-len('_paper')] if metric.endswith('_paper') else metric


def fmt(value: Optional[float], kind: str = 'e') -> str:
    """Format a number as in the paper.

    Kinds: 'e' -> 1.23e-02, 's' -> 0.964, 'z' -> 1.59, 't' -> 1.2e-04, 'r' -> 3 digits,
    'p' -> 12.34 (percent).
    """
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return NA
    if kind == 'e':
        return f'{value:.2e}'
    if kind == 's':
        return f'{value:.3f}'
    if kind == 'z':
        return f'{value:.2f}'
    if kind == 'r':
        return f'{value:.3g}'
    if kind == 'p':
        return f'{value:.2f}'
    return f'{value:.2e}'


def cell(ours: Optional[float], paper: Optional[float], kind: str = 'e') -> str:
    """'ours (paper)'."""
    return f'{fmt(ours, kind)} ({fmt(paper, kind)})'


def _kind(metric: str) -> str:
    return {'s_mean': 's', 'z_elb_mean': 'z'}.get(metric, 'e')


def _ratio(a: Optional[float], b: Optional[float]) -> Optional[float]:
    if a is None or b is None or not b > 0.0:
        return None
    return a / b


def _get(agg: Dict[Key, dict], key: Key, metric: str) -> Optional[float]:
    a = agg.get(key)
    if a is None or a.get('n', 0) == 0:
        return None
    return a.get(metric)


def _row(cells: Sequence[str]) -> str:
    return '| ' + ' | '.join(cells) + ' |'


def table1(agg: Dict[Key, dict], paths: Sequence[str], t_tots: Dict[str, Sequence[float]],
           methods: Sequence[str] = TABLE1_METHODS, plant: str = 'ideal') -> str:
    """Table I (means over seeds) with e_max ratios local / predictive."""
    preds = [m for m in methods if m != 'local']
    head = ['T_tot [s]']
    for _, label in _METRICS1:
        head += [f'{label} {_SHORT.get(m, m)}' for m in methods]
    if 'local' in methods:
        head += [f'e_max ratio Local / {_SHORT.get(m, m)}' for m in preds]
    head.append('runs')
    lines = [_row(head), _row(['---'] * len(head))]
    for path in paths:
        lines.append(_row([f'**Path {path}**'] + [''] * (len(head) - 1)))
        for t in t_tots[path]:
            cells = [f'{t:g}']
            for metric, _ in _METRICS1:
                for m in methods:
                    ours = _get(agg, (path, t, m, plant), metric)
                    pap = paper_table1(path, t, m)
                    cells.append(cell(ours, None if pap is None else pap[_paper_key(metric)],
                                      _kind(metric)))
            if 'local' in methods:
                for m in preds:
                    ours = _ratio(_get(agg, (path, t, 'local', plant), 'e_max_paper'),
                                  _get(agg, (path, t, m, plant), 'e_max_paper'))
                    pl, pm = paper_table1(path, t, 'local'), paper_table1(path, t, m)
                    pap = None if pl is None or pm is None else _ratio(pl['e_max'], pm['e_max'])
                    cells.append(cell(ours, pap, 'r'))
            cells.append('/'.join(str(agg.get((path, t, m, plant), {}).get('n', 0))
                                  for m in methods))
            lines.append(_row(cells))
    return '\n'.join(lines)


#: The checks of the comparison table (issue 13's acceptance): e_max at most the paper's,
#: s_mean at least the paper's minus S_MEAN_SLACK, the elbow's margin over the local method
#: at least MARGIN_SHARE of the paper's margin.
S_MEAN_SLACK = 0.05
MARGIN_SHARE = 0.5


def _checked(value: Optional[float], ok: bool, kind: str) -> str:
    """Format a value, marked '(miss)' when its check fails."""
    return fmt(value, kind) if value is None or ok else f'{fmt(value, kind)} (miss)'


def paper_comparison(agg: Dict[Key, dict], paths: Sequence[str],
                     t_tots: Dict[str, Sequence[float]],
                     methods: Sequence[str] = TABLE1_METHODS, plant: str = 'ideal') -> str:
    """Compare Table I's predictive rows with the paper's: e_max ratio, s_mean gap, margin share.

    margin = z_elb,mean(method) - z_elb,mean(local), ours and the paper's; share = ours / paper's.
    Returns '' when no row has a paper value (a path file's paths).
    """
    head = ['path', 'T_tot [s]', 'method', 'e_max / paper', 's_mean - paper',
            'elbow margin over Local [m] (paper)', 'margin / paper margin']
    lines = [_row(head), _row(['---'] * len(head))]
    for path in paths:
        for t in t_tots[path]:
            pl = paper_table1(path, t, 'local')
            z_loc = _get(agg, (path, t, 'local', plant), 'z_elb_mean')
            for m in methods:
                pm = paper_table1(path, t, m)
                if m == 'local' or pm is None or (path, t, m, plant) not in agg:
                    continue
                ratio = _ratio(_get(agg, (path, t, m, plant), 'e_max_paper'), pm['e_max'])
                s = _get(agg, (path, t, m, plant), 's_mean')
                ds = None if s is None else s - pm['s_mean']
                z = _get(agg, (path, t, m, plant), 'z_elb_mean')
                margin = None if z is None or z_loc is None else z - z_loc
                paper_margin = None if pl is None else pm['z_elb_mean'] - pl['z_elb_mean']
                share = None if margin is None or paper_margin is None or paper_margin <= 0.0 \
                    else margin / paper_margin
                lines.append(_row([
                    path, f'{t:g}', _SHORT.get(m, m),
                    _checked(ratio, ratio is not None and ratio <= 1.0, 'r'),
                    _checked(ds, ds is not None and ds >= -S_MEAN_SLACK, 's'),
                    cell(margin, paper_margin, 's'),
                    _checked(share, share is not None and share >= MARGIN_SHARE, 'r')]))
    return '\n'.join(lines) if len(lines) > 2 else ''


def table2(agg: Dict[Key, dict], plant: str = 'mujoco', methods=TABLE2_METHODS) -> str:
    """Table II: the Fig. 2a-d cases on the simulated plant, nominal paths."""
    head = ['Figure', 'path', 'T_tot [s]']
    for _, label in _METRICS2:
        head += [f'{label} {_SHORT.get(m, m)}' for m in methods]
    head += ['e_max ratio Local / p = 3', 'limit violations', 'runs']
    lines = [_row(head), _row(['---'] * len(head))]
    for label, (path, t) in TABLE2_CASES.items():
        cells = [label, path, f'{t:g}']
        for metric, _ in _METRICS2:
            for m in methods:
                pap = paper_table2(label, m)
                cells.append(cell(_get(agg, (path, t, m, plant), metric),
                                  None if pap is None else pap[_paper_key(metric)],
                                  _kind(metric)))
        pl, pp = paper_table2(label, 'local'), paper_table2(label, 'predictive-p3')
        cells.append(cell(_ratio(_get(agg, (path, t, 'local', plant), 'e_max_paper'),
                                 _get(agg, (path, t, 'predictive-p3', plant), 'e_max_paper')),
                          None if pl is None or pp is None else _ratio(pl['e_max'], pp['e_max']),
                          'r'))
        cells.append('/'.join(str(agg.get((path, t, m, plant), {}).get('limit_violations', NA))
                              for m in methods))
        cells.append('/'.join(str(agg.get((path, t, m, plant), {}).get('n', 0))
                              for m in methods))
        lines.append(_row(cells))
    return '\n'.join(lines)


def table3(records: Iterable[dict], methods: Sequence[str] = TABLE1_METHODS,
           path: str = 'X1', plant: str = 'ideal') -> str:
    """Table III: step time over all ticks of all runs of ``path`` [s], with p99 and misses."""
    rs = [r for r in records if not r.get('error') and r['path'] == path and r['plant'] == plant]
    head = ['Method', 't_max [s]', 't_mean [s]', 't_p99 (ours, mean over runs) [s]',
            'deadline misses (> 1 ms) / ticks', 'runs', 'timed under']
    lines = [_row(head), _row(['---'] * len(head))]
    for m in methods:
        mine = [r for r in rs if r['method'] == m]
        pap = paper_table3(m)
        if mine:
            ticks = sum(int(r['ticks']) for r in mine)
            t_mean = float(np.sum([r['t_solve_mean'] * r['ticks'] for r in mine]) / ticks)
            t_max = float(max(r['t_solve_max'] for r in mine))
            p99 = float(np.mean([r['t_solve_p99'] for r in mine]))
            misses = f"{sum(int(r['deadline_misses']) for r in mine)} / {ticks}"
        else:
            t_mean = t_max = p99 = None
            misses = NA
        timing = '; '.join(sorted({r.get('timing', NA) for r in mine})) or NA
        lines.append(_row([_SHORT.get(m, m), cell(t_max, None if pap is None else pap['t_max']),
                           cell(t_mean, None if pap is None else pap['t_mean']),
                           fmt(p99), misses, str(len(mine)), timing]))
    return '\n'.join(lines)


TABLE1_NOTE = (
    'Ideal plant (the joints follow the IK reference). Means over the seeds of each case '
    '(seed 0 = nominal path, k >= 1 = random perturbation k). e = distance of the executed TCP '
    'to the closest point of the geometric path; e_max, e_mean, s_mean, z_elb,mean over the '
    'ticks with nominal time sigma < T_tot, as the paper (the whole run is in the whole-run '
    'table). The paper gives no planar-arm geometry; ours was identified from its own '
    'local-method results on X1 (docs/robot.md).')
COMPARISON_NOTE = (
    'Each predictive row of Table I against the same row of the paper: e_max (sigma < T_tot) '
    "over the paper's; s_mean minus the paper's; the elbow's margin over the local method "
    "(z_elb,mean of the method minus that of the local method, ours and the paper's) and its "
    "share of the paper's margin. (miss) marks e_max above the paper's, s_mean more than "
    f"{S_MEAN_SLACK:g} below it, or a margin below {MARGIN_SHARE:g} of the paper's (the checks "
    'of docs/motion_quality.md). The robots differ: the paper gives no planar-arm geometry.')
WHOLE_RUN_NOTE = (
    'The whole run, from the start of the path until rest (sigma >= T_tot and |qd| < 1e-4 '
    'rad/s) and the settle time after it. finished = runs that came to rest after the task / '
    'runs; e_max, e_mean over the whole run (mean over seeds; worst = largest seed); chatter = '
    "share of the ticks until rest on which some joint's applied acceleration jumps by more "
    'than half its range (6 rad/s^2) in one tick; jerk = RMS over joints and ticks of the '
    "one-tick difference of the applied acceleration / T; swings = excursions of a joint's "
    'applied acceleration from one bound to the other and back within 50 ms (at 0.8 of each '
    'bound), per second until rest (mean, worst seed): an oscillation that the one-tick '
    'chatter does not see once the rate of the move is bounded; t_finish = time of rest [s]. '
    'Torque: the inverse dynamics M(q) qdd + h(q, qd) of the reference (the torque that '
    'following it exactly needs) over sim.tau_max; demand worst = its largest ratio over the '
    'ticks until rest, joints and seeds (above 1 the reference is not torque-feasible: the '
    'paper bounds only the accelerations); over-torque ticks = ticks with some joint above '
    f'its limit by more than {LIMIT_TOL:g} N m (a move on its torque row sits there to the '
    'accuracy of the solver); '
    'saturated-torque ticks = MuJoCo ticks whose applied torque sat at its limit (n/a on the '
    'ideal plant).')
TABLE2_NOTE = (
    'MuJoCo plant with the P-PI torque loop (outer / inner bandwidth 4 / 11 Hz), nominal paths; '
    'e includes the tracking error of the controlled robot (measured TCP). The paper used '
    'Gazebo.')
TABLE3_NOTE = (
    'Step time of the whole controller tick (Python, DAQP) over every tick of the Path X1 '
    'runs on this machine (2 shared cores); the paper: qpOASES in MATLAB on an Intel '
    'i5-2520M. timed under = the scheduling policy, the CPUs and the parallel runs of the '
    'process that took the times: runs beside each other on shared cores, at normal priority, '
    'are slowed by each other and by the host. `predictive-ik-eval --table3` times one run at '
    'a time; under `chrt -f 40 taskset -c 1` it takes them as the 1 kHz loop runs.')


def tables_markdown(records: Sequence[dict], paths: Sequence[str],
                    t_tots: Dict[str, Sequence[float]], methods: Sequence[str]) -> str:
    """table.md: the tables that have runs (Table I/III: ideal, Table II: mujoco)."""
    records = list(records)
    agg = aggregate(records)
    plants = {r['plant'] for r in records}
    out = ['# Results: ours (paper)', '',
           'Each cell is "ours (paper)"; n/a = no run / no paper value.', '']
    t1_methods = [m for m in TABLE1_METHODS if m in methods] or list(methods)
    if 'ideal' in plants:
        out += ['## Table I: local vs predictive method', '', TABLE1_NOTE, '',
                table1(agg, paths, t_tots, t1_methods), '']
        comparison = paper_comparison(agg, paths, t_tots, t1_methods)
        if comparison:      # rows of the paper's paths only
            out += ['## Table I against the paper', '', COMPARISON_NOTE, '', comparison, '']
    out += ['## Whole run: finish, path error until rest, chatter, jerk', '', WHOLE_RUN_NOTE, '',
            whole_run_table(agg, paths, t_tots, methods), '']
    if 'mujoco' in plants:
        out += ['## Table II: closed-loop simulation, Fig. 2 cases', '', TABLE2_NOTE, '',
                table2(agg), '']
    for plant in sorted(plants):
        if any(r['path'] == 'X1' and r['plant'] == plant for r in records):
            out += [f'## Table III: computation time, Path X1 ({plant} plant)', '',
                    TABLE3_NOTE, '', table3(records, t1_methods, plant=plant), '']
    r3 = [r for r in records if r['method'] == 'predictive-p3-r3' and not r.get('error')]
    if r3:
        out += ['## r = 3 (jerk level, Fig. 4 runs)', '', _extra_methods(agg, r3), '']
    bad = [r for r in records if r.get('error')]
    if bad:
        out += ['## Failed runs', ''] + [f"- {r['path']} T_tot {r['t_tot']:g} {r['method']} "
                                         f"seed {r['seed']} {r['plant']}: {r['error']}"
                                         for r in bad] + ['']
    return '\n'.join(out)


def whole_run_table(agg: Dict[Key, dict], paths: Sequence[str],
                    t_tots: Dict[str, Sequence[float]], methods: Sequence[str]) -> str:
    """One row per path, T_tot, method and plant that ran: the whole-run metrics."""
    head = ['path', 'T_tot [s]', 'method', 'plant', 'finished', 'e_max [m]', 'e_max worst [m]',
            'e_mean [m]', 'e_max (sigma < T_tot) [m]', 'chatter [%]', 'chatter worst [%]',
            'jerk RMS [rad/s^3]', 'largest jump [rad/s^2]', 'swings [1/s]', 'swings worst [1/s]',
            't_finish [s]', 'limit violations',
            'solver failures', 'torque demand worst [-]', 'over-torque ticks',
            'saturated-torque ticks']
    lines = [_row(head), _row(['---'] * len(head))]
    plants = sorted({key[3] for key in agg})
    for path in paths:
        for t in t_tots[path]:
            for m in methods:
                for plant in plants:
                    a = agg.get((path, t, m, plant))
                    if a is None or a.get('n', 0) == 0:
                        continue
                    pct = [None if a.get(k) is None else 100.0 * a[k]
                           for k in ('chatter', 'chatter_worst')]
                    lines.append(_row([
                        path, f'{t:g}', _SHORT.get(m, m), plant, f"{a['finished']}/{a['n']}",
                        fmt(a.get('e_max')), fmt(a.get('e_max_worst')), fmt(a.get('e_mean')),
                        fmt(a.get('e_max_paper')), fmt(pct[0], 'p'), fmt(pct[1], 'p'),
                        fmt(a.get('jerk_rms'), 'r'), fmt(a.get('qdd_jump_max'), 'r'),
                        fmt(a.get('swing_rate'), 'r'), fmt(a.get('swing_rate_worst'), 'r'),
                        fmt(a.get('t_finish'), 'r'), str(a['limit_violations']),
                        str(a['solver_failures']), fmt(a.get('torque_demand_worst'), 'r'),
                        _count(a.get('torque_over_ticks')),
                        _count(a.get('torque_saturated_ticks'))]))
    return '\n'.join(lines)


def _extra_methods(agg: Dict[Key, dict], records: Sequence[dict]) -> str:
    head = ['path', 'T_tot [s]', 'plant', 'e_max [m]', 'e_mean [m]', 's_mean', 'z_elb,mean [m]',
            'runs']
    lines = [_row(head), _row(['---'] * len(head))]
    for key in sorted({(r['path'], float(r['t_tot']), r['method'], r['plant'])
                       for r in records}):
        a = agg[key]
        lines.append(_row([key[0], f'{key[1]:g}', key[3], fmt(a['e_max']), fmt(a['e_mean']),
                           fmt(a['s_mean'], 's'), fmt(a['z_elb_mean'], 'z'), str(a['n'])]))
    return '\n'.join(lines)
