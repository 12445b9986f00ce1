"""``predictive-ik-eval``: reproduce Tables I-III and Figs. 2-4 of the paper (Section IV).

Examples::

    predictive-ik-eval --out out/table1                       # Table I sweep, 10 seeds
    predictive-ik-eval --seeds 0 --paths X1 --ttot 4 --methods local predictive-p3 --t-max 1
    predictive-ik-eval --table2 --out out/table2              # Fig. 2a-d on the MuJoCo plant
    chrt -f 40 taskset -c 1 predictive-ik-eval --table3 --out out/table3   # Table III timing
    predictive-ik-eval --report-only --out out/table1         # tables/figures from results.json

Writes into ``--out``: results.json, runs/<id>.npz, table.md and the figures (PNG).
"""
import argparse
from dataclasses import fields, replace
import json
import os
from pathlib import Path
import sys
import time
from typing import List, Optional, Sequence

import yaml

from predictive_ik.config import IKConfig
from predictive_ik.errors import PredictiveIKError
from predictive_ik.evaluation.experiment import (CLIK_FEEDBACK, DEFAULT_END,
                                                 DEFAULT_METHODS, DEFAULT_SETTLE, ENDS,
                                                 expand_specs,
                                                 FORMULATIONS, load_eval_path_file, METHODS,
                                                 PathCase, PLANTS, RunSpec)
from predictive_ik.evaluation.paper import TABLE2_CASES, TABLE2_METHODS
from predictive_ik.evaluation.sweep import run_specs
from predictive_ik.evaluation.tables import TABLE1_METHODS, tables_markdown
from predictive_ik.paths import PAPER_PERTURBATIONS, PAPER_T_TOT

DEFAULT_OUT = 'out/eval'


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line interface."""
    p = argparse.ArgumentParser(prog='predictive-ik-eval', description=__doc__.split('\n')[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    src = p.add_mutually_exclusive_group()
    src.add_argument('--paths', nargs='+', metavar='NAME', default=None,
                     help='paper paths X1 and/or X2 (default: both)')
    src.add_argument('--path-file', metavar='FILE.yaml',
                     help='YAML path file (paths/path_file.py format, + optional formulation)')
    p.add_argument('--ttot', nargs='+', type=float, metavar='T', default=None,
                   help="nominal durations T_tot [s] (default: each path's paper values)")
    p.add_argument('--methods', nargs='+', choices=list(METHODS), default=list(DEFAULT_METHODS))
    p.add_argument('--seeds', type=int, default=PAPER_PERTURBATIONS, metavar='N',
                   help='N random perturbations per path (seeds 1..N); 0 = nominal path only')
    p.add_argument('--plant', choices=PLANTS, default='ideal')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 1, help='worker processes')
    p.add_argument('--out', default=DEFAULT_OUT, metavar='DIR', help='output folder')
    mode = p.add_mutually_exclusive_group()
    mode.add_argument('--table2', action='store_true',
                      help='run the Fig. 2a-d cases (local vs p = 3, nominal, MuJoCo plant) '
                           'and write Table II')
    mode.add_argument('--table3', action='store_true',
                      help="time Table III: Path X1 at the paper's T_tot, local, p = 3 and "
                           'p = 5, ideal plant, one run at a time (--jobs ignored), each tick '
                           'a period after the last (real time), no figures; run it under '
                           'real-time scheduling on a core of its own')
    p.add_argument('--t-max', type=float, default=None, metavar='S',
                   help='cut every run at S simulated seconds (default 20 T_tot + 2)')
    p.add_argument('--settle', type=float, default=DEFAULT_SETTLE, metavar='S',
                   help='time simulated after the end of the task [s]')
    p.add_argument('--end', choices=ENDS, default=DEFAULT_END,
                   help="end a run when sigma reaches T_tot ('task') or when the controller "
                        "is at rest ('done')")
    p.add_argument('--clik-feedback', choices=CLIK_FEEDBACK, default='reference',
                   help='TCP used by the CLIK term (19) on the MuJoCo plant')
    p.add_argument('--formulation', choices=FORMULATIONS, default=None,
                   help='override the per-path formulation (default: X1 hierarchical, '
                        'X2 weighted as the paper; path files may set it)')
    p.add_argument('--config', default=None, metavar='FILE', help='package config file')
    p.add_argument('--ik', nargs='+', default=[], metavar='FIELD=VALUE',
                   help='override ik config fields for every run, e.g. --ik preview=scaled')
    p.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    p.add_argument('--report-only', action='store_true',
                   help='no runs: tables and figures from DIR/results.json')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return p


def _cases(args) -> List[PathCase]:
    if args.path_file:
        return list(load_eval_path_file(args.path_file).values())
    names = [n.upper() for n in (args.paths or list(PAPER_T_TOT))]
    bad = [n for n in names if n not in PAPER_T_TOT]
    if bad:
        raise PredictiveIKError(f'--paths must name X1 or X2, got {bad[0]!r}')
    from predictive_ik.evaluation.experiment import PAPER_FORMULATION
    return [PathCase(n, None, PAPER_FORMULATION[n], PAPER_T_TOT[n]) for n in names]


def _options(args) -> dict:
    return dict(path_file=os.path.abspath(args.path_file) if args.path_file else None,
                t_max=args.t_max, settle=args.settle, clik_feedback=args.clik_feedback,
                end=args.end, formulation=args.formulation,
                config_file=os.path.abspath(args.config) if args.config else None,
                ik_overrides=parse_ik_overrides(args.ik))


def parse_ik_overrides(items) -> tuple:
    """('field=value', ...) -> ((field, value), ...), values read as YAML scalars; checked."""
    known = {f.name for f in fields(IKConfig)}
    pairs = []
    for item in items:
        key, sep, text = item.partition('=')
        if not sep or key not in known:
            raise PredictiveIKError(f'--ik expects FIELD=VALUE with FIELD in {sorted(known)}, '
                                    f'got {item!r}')
        pairs.append((key, yaml.safe_load(text)))
    replace(IKConfig(), **dict(pairs))          # validates the values now
    return tuple(pairs)


def table2_specs(args) -> List[RunSpec]:
    """Return the Fig. 2a-d runs: local and p = 3, nominal path (seed 0), MuJoCo plant."""
    opts = _options(args)
    opts['path_file'] = None
    return [RunSpec(path, t, m, 0, 'mujoco', **opts)
            for path, t in TABLE2_CASES.values() for m in TABLE2_METHODS]


def table3_specs(args) -> List[RunSpec]:
    """Return the Table III runs: X1 at its T_tot, local / p = 3 / p = 5, ideal plant."""
    args = argparse.Namespace(**dict(vars(args), paths=['X1'], path_file=None,
                                     methods=list(TABLE1_METHODS), plant='ideal'))
    return [replace(spec, paced=True) for spec in sweep_specs(args)]


def sweep_specs(args) -> List[RunSpec]:
    """Return the runs path x T_tot x method x seed from the arguments."""
    seeds = [0] if args.seeds <= 0 else list(range(1, args.seeds + 1))
    return expand_specs(_cases(args), args.methods, seeds, args.plant, args.ttot,
                        **_options(args))


def _summary(records: Sequence[dict], wall: float) -> str:
    ok = [r for r in records if not r.get('error')]
    viol = sum(int(r['limit_violations']) for r in ok)
    fails = sum(int(r['solver_failures']) for r in ok)
    unfinished = sum(not r.get('finished', False) for r in ok)
    return (f'predictive-ik-eval: {len(records)} runs ({len(records) - len(ok)} errors, '
            f'{unfinished} not finished (at rest after T_tot)) in {wall:.1f} s wall; '
            f'limit violations {viol} ticks, solver failures {fails}')


def report(out_dir, records: Sequence[dict], figures: bool = True) -> List[Path]:
    """Write table.md (and table2.md when there are MuJoCo runs) and the figures."""
    out_dir = Path(out_dir)
    paths = sorted({r['path'] for r in records})
    t_tots = {p: sorted({float(r['t_tot']) for r in records if r['path'] == p}) for p in paths}
    methods = sorted({r['method'] for r in records}, key=lambda m: list(METHODS).index(m)
                     if m in METHODS else len(METHODS))
    md = tables_markdown(records, paths, t_tots, methods)
    (out_dir / 'table.md').write_text(md)
    written = [out_dir / 'table.md']
    if figures:
        from predictive_ik.evaluation.figures import make_figures
        written += make_figures(records, out_dir)
    return written


def _warn_unless_real_time() -> None:
    if os.sched_getscheduler(0) in (os.SCHED_FIFO, os.SCHED_RR):
        return
    print('predictive-ik-eval: --table3 at normal priority: the step times include what else '
          "runs on these CPUs (for the loop's own figures: chrt -f 40 taskset -c 1 "
          'predictive-ik-eval --table3 ...)', file=sys.stderr)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point; returns the exit status (0 ok, 1 failed runs, 2 bad arguments)."""
    args = build_parser().parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    try:
        if args.report_only:
            records = json.loads((out / 'results.json').read_text())
        else:
            if args.table3:
                specs, jobs = table3_specs(args), 1
                _warn_unless_real_time()
            else:
                specs = table2_specs(args) if args.table2 else sweep_specs(args)
                jobs = args.jobs
            records = run_specs(specs, out, jobs=jobs, progress=not args.quiet)
    except (PredictiveIKError, OSError, ValueError) as exc:
        print(f'predictive-ik-eval: error: {exc}', file=sys.stderr)
        return 2
    written = report(out, records, figures=not (args.no_figures or args.table3))
    wall = time.monotonic() - t0
    print(_summary(records, wall), file=sys.stderr)
    print('wrote ' + ', '.join(str(w) for w in written), file=sys.stderr)
    return 1 if any(r.get('error') for r in records) else 0


if __name__ == '__main__':
    sys.exit(main())
