#!/usr/bin/env python3
"""Measure issue 13's acceptance on a path set: one line per run and a verdict.

Runs the shipped configuration (config/predictive_ik.yaml, or --config) with both formulations
plus the local method on every entry and T_tot of the path file (default config/path_set.yaml),
seeds 0..--seeds (0 = nominal; the acceptance asks --seeds 3), ideal plant, until rest.
Criteria and columns: predictive_ik/evaluation/pathset.py. Columns: fin = finished (at rest
after T_tot), s_mean and e_paper over sigma < T_tot, e_max [m] over the whole run, chat% =
chatter share [%], jerk = RMS jerk [rad/s^3], swg/s = swings of the applied acceleration
between its bounds per second (metrics.py), z_elb = mean elbow height [m], viol = ticks over
a limit, fail = solver failures (braking), lvl = ticks with a failed later level of (20),
wall = wall time of the run [s].

Examples::

    scripts/evaluate_pathset.py --jobs 1                           # nominal, everything
    scripts/evaluate_pathset.py --paths square X1 --formulations weighted --seeds 3
    scripts/evaluate_pathset.py --ik smoothing=10 --no-local --out out/pathset_s10

Writes --out/results.json, runs/*.npz, table.md (predictive-ik-eval's tables) and pathset.txt
(the lines below). Exit status: 0 all predictive runs pass, 1 some fail, 2 bad arguments.
"""
import argparse
from pathlib import Path
import sys
import time


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line interface."""
    from predictive_ik.evaluation.experiment import FORMULATIONS
    from predictive_ik.evaluation.pathset import path_set_file
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument('--path-file', default=str(path_set_file()), metavar='FILE.yaml')
    p.add_argument('--paths', nargs='+', metavar='NAME', help='only these entries')
    p.add_argument('--ttot', nargs='+', type=float, metavar='T',
                   help="only these T_tot [s] (default: each entry's)")
    p.add_argument('--formulations', nargs='+', choices=FORMULATIONS,
                   default=list(FORMULATIONS))
    p.add_argument('--no-local', action='store_true',
                   help='skip the local method (no "vs local" criterion)')
    p.add_argument('--seeds', type=int, default=0, metavar='N',
                   help='seeds 0..N: the nominal path and N perturbations')
    p.add_argument('--jobs', type=int, default=1, help='worker processes')
    p.add_argument('--ik', nargs='+', default=[], metavar='FIELD=VALUE',
                   help='override ik config fields of every run (also the local method)')
    p.add_argument('--config', default=None, metavar='FILE', help='package config file')
    p.add_argument('--t-max', type=float, default=None, metavar='S',
                   help='cut every run at S simulated seconds (default 20 T_tot + 2)')
    p.add_argument('--out', default='out/pathset', metavar='DIR', help='output folder')
    return p


def main(argv=None) -> int:
    """Entry point; returns the exit status."""
    from predictive_ik.errors import PredictiveIKError
    from predictive_ik.evaluation.cli import parse_ik_overrides, report as write_tables
    from predictive_ik.evaluation.pathset import (pathset_specs, report, select_cases,
                                                  Selection)
    from predictive_ik.evaluation.sweep import run_specs

    args = build_parser().parse_args(argv)
    if args.seeds < 0:
        print('evaluate_pathset: --seeds must be >= 0', file=sys.stderr)
        return 2
    try:
        cases = select_cases(args.path_file, args.paths)
        sel = Selection(paths=tuple(args.paths) if args.paths else None,
                        t_tots=tuple(args.ttot) if args.ttot else None,
                        formulations=tuple(args.formulations), n_perturbed=args.seeds,
                        local=not args.no_local)
        config = str(Path(args.config).resolve()) if args.config else None
        specs = pathset_specs(Path(args.path_file).resolve(), sel, t_max=args.t_max,
                              config_file=config, ik_overrides=parse_ik_overrides(args.ik))
    except (PredictiveIKError, OSError, ValueError) as exc:
        print(f'evaluate_pathset: error: {exc}', file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f'{len(specs)} runs, --jobs {args.jobs}, ik overrides {args.ik or "none"}',
          file=sys.stderr)
    t0 = time.monotonic()
    records = run_specs(specs, out, jobs=args.jobs, progress=True)
    lines, n, ok = report(records, cases)
    summary = (f'{ok}/{n} predictive runs pass issue 13 (finish, limits, chatter <= 0.5 %, '
               f'e_max <= local / 3, slow T_tot e_max <= 1e-3 m); '
               f'{time.monotonic() - t0:.0f} s wall')
    text = '\n'.join(lines + [summary]) + '\n'
    (out / 'pathset.txt').write_text(text)
    write_tables(out, records, figures=False)
    print(text, end='')
    return 0 if ok == n else 1


if __name__ == '__main__':
    sys.exit(main())
