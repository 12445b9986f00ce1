#!/usr/bin/env python3
r"""Identify the planar arm's geometry from the paper's own local-method results (Table I, X1).

The paper gives the limits of its 9-dof robot but not the planar arm. For every candidate
geometry (iiwa base height through the ceiling height and the drops, the two link lengths, the
planar base x, y in the world) this script writes a URDF (``make_urdf.build_urdf``) and a
config file pointing at it, runs the local method (9) on X1 for the perturbed paths (seeds
1..N), every T_tot and the ideal plant through the evaluation harness (the same runs as
``predictive-ik-eval --config FILE --paths X1 --methods local --seeds N``), and prints

    S = mean_T |s_mean(T) - s_paper(T)| + mean_T |z_elb,mean(T) - z_paper(T)|

with the per-T_tot differences (e_max: the paper's window sigma < T_tot). Scored candidates
are cached in ``OUT/scores.json`` (keyed by geometry, q_home and seeds), so refining a grid
only runs the new points.

    .venv/bin/python scripts/identify_geometry.py --seeds 3 \\
        --ceiling 1.7 1.8 1.9 --base-x -0.6 --base-y 0 --l1 0.8 --l2 0.6
    .venv/bin/python scripts/identify_geometry.py --seeds 10 --candidate 1.8 -0.6 0 0.8 0.6
"""
import argparse
import itertools
import json
import os
from pathlib import Path
import sys

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402
import yaml  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from predictive_ik.config import default_config_path  # noqa: E402
from predictive_ik.evaluation.experiment import expand_specs, PathCase  # noqa: E402
from predictive_ik.evaluation.paper import paper_table1  # noqa: E402
from predictive_ik.evaluation.sweep import run_specs  # noqa: E402
from predictive_ik.paths import PAPER_T_TOT  # noqa: E402
from predictive_ik.robot import make_urdf  # noqa: E402

PATH = 'X1'
METHOD = 'local'
DEFAULT_OUT = 'out/identify_geometry'


def _key(geometry: make_urdf.PlanarGeometry, q_home, seeds: int) -> str:
    g = geometry
    vals = (g.ceiling_z, g.drop, *g.base_xy, *g.lengths)
    home = ','.join(f'{v:.4f}' for v in q_home)
    return ' '.join(f'{v:.4f}' for v in vals) + f' | {home} | {seeds}'


def write_candidate(folder: Path, geometry: make_urdf.PlanarGeometry, q_home) -> Path:
    """Write ``folder/robot.urdf`` and ``folder/config.yaml`` (package config, that URDF)."""
    folder.mkdir(parents=True, exist_ok=True)
    urdf = folder / 'robot.urdf'
    urdf.write_text(make_urdf.build_urdf(geometry), encoding='utf-8')
    data = yaml.safe_load(default_config_path().read_text())
    robot = data['predictive_ik']['ros__parameters']['robot']
    robot['urdf'] = str(urdf.resolve())
    robot['q_home'] = [float(v) for v in q_home]
    cfg = folder / 'config.yaml'
    cfg.write_text(yaml.safe_dump(data, sort_keys=False))
    return cfg


def score(records, t_tots):
    """Per-T_tot means over the seeds and the differences to the paper; S (module doc)."""
    rows, ds, dz = [], [], []
    for t in t_tots:
        recs = [r for r in records if abs(r['t_tot'] - t) < 1e-9]
        bad = [r for r in recs if r.get('error')]
        paper = paper_table1(PATH, t, METHOD)
        if bad or not recs:
            rows.append({'t_tot': t, 'error': bad[0]['error'] if bad else 'no runs'})
            ds.append(np.inf)
            dz.append(np.inf)
            continue
        s = float(np.mean([r['s_mean'] for r in recs]))
        z = float(np.mean([r['z_elb_mean'] for r in recs]))
        e = float(np.mean([r.get('e_max_paper', r['e_max']) for r in recs]))
        rows.append({'t_tot': t, 's_mean': s, 'z_elb_mean': z, 'e_max': e,
                     'ds': s - paper['s_mean'], 'dz': z - paper['z_elb_mean'],
                     'finished': sum(bool(r.get('finished', r.get('completed', True)))
                                     for r in recs),
                     'runs': len(recs)})
        ds.append(abs(s - paper['s_mean']))
        dz.append(abs(z - paper['z_elb_mean']))
    return float(np.mean(ds) + np.mean(dz)), rows


def evaluate(geometry, q_home, seeds: int, out: Path, index: int, jobs: int):
    """Run the local method on X1 for one candidate; return (S, rows)."""
    folder = out / f'candidate_{index:03d}'
    cfg = write_candidate(folder, geometry, q_home)
    case = PathCase(PATH, None, 'hierarchical', PAPER_T_TOT[PATH])
    specs = expand_specs([case], [METHOD], list(range(1, seeds + 1)), 'ideal',
                         config_file=str(cfg.resolve()))
    records = run_specs(specs, folder, jobs=jobs, progress=False)
    return score(records, PAPER_T_TOT[PATH])


def _fmt_row(geometry, s_total, rows) -> str:
    g = geometry
    head = (f'| {g.ceiling_z:.3f} | {g.iiwa_base_z:.3f} | {g.base_xy[0]:+.3f} | '
            f'{g.base_xy[1]:+.3f} | {g.lengths[0]:.3f} | {g.lengths[1]:.3f} | {s_total:.3f} |')
    cells = []
    for r in rows:
        if 'error' in r:
            cells.append(' unreachable |')
        else:
            cells.append(f" {r['s_mean']:.3f} ({r['ds']:+.3f}) / {r['z_elb_mean']:.2f} "
                         f"({r['dz']:+.2f}) / {r['e_max']:.1e} |")
    return head + ''.join(cells)


def candidates(args):
    """Return the explicit ``--candidate`` list, else the grid of the parameter lists."""
    if args.candidate:
        return [make_urdf.PlanarGeometry(base_xy=(c[1], c[2]), ceiling_z=c[0],
                                         lengths=(c[3], c[4]), drop=args.drop)
                for c in args.candidate]
    grid = itertools.product(args.ceiling, args.base_x, args.base_y, args.l1, args.l2)
    return [make_urdf.PlanarGeometry(base_xy=(bx, by), ceiling_z=c, lengths=(l1, l2),
                                     drop=args.drop) for c, bx, by, l1, l2 in grid]


def build_parser() -> argparse.ArgumentParser:
    """Command line (see the module doc)."""
    default = make_urdf.PlanarGeometry()
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--ceiling', nargs='+', type=float, default=[default.ceiling_z],
                   help='planar joint 1 heights [m]')
    p.add_argument('--base-x', nargs='+', type=float, default=[default.base_xy[0]])
    p.add_argument('--base-y', nargs='+', type=float, default=[default.base_xy[1]])
    p.add_argument('--l1', nargs='+', type=float, default=[default.lengths[0]])
    p.add_argument('--l2', nargs='+', type=float, default=[default.lengths[1]])
    p.add_argument('--drop', type=float, default=default.drop,
                   help='drop at each planar joint [m] (iiwa base z = ceiling - 2 drop)')
    p.add_argument('--candidate', nargs=5, type=float, action='append', default=None,
                   metavar=('CEILING', 'BX', 'BY', 'L1', 'L2'),
                   help='explicit candidate (repeatable); replaces the grid')
    p.add_argument('--q-home', nargs=9, type=float, default=None,
                   help='static-IK seed [rad] (default: the package config q_home)')
    p.add_argument('--seeds', type=int, default=10, help='perturbed paths 1..N')
    p.add_argument('--jobs', type=int, default=1)
    p.add_argument('--out', default=DEFAULT_OUT)
    p.add_argument('--rerun', action='store_true', help='ignore the cached scores')
    return p


def main(argv=None) -> int:
    """Score every candidate, print the table, best first at the end."""
    args = build_parser().parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cache_file = out / 'scores.json'
    cache = {} if args.rerun or not cache_file.is_file() else json.loads(cache_file.read_text())
    if args.q_home is None:
        data = yaml.safe_load(default_config_path().read_text())
        q_home = data['predictive_ik']['ros__parameters']['robot']['q_home']
    else:
        q_home = args.q_home
    t_tots = PAPER_T_TOT[PATH]
    paper = [paper_table1(PATH, t, METHOD) for t in t_tots]
    print(f'local method, {PATH}, seeds 1..{args.seeds}, ideal plant, q_home {q_home}')
    print('paper: ' + ', '.join(f"T {t:g}: s {p['s_mean']:.3f} z {p['z_elb_mean']:.2f}"
                                for t, p in zip(t_tots, paper)))
    header = ('| ceiling [m] | iiwa base z [m] | base x [m] | base y [m] | l1 [m] | l2 [m] '
              '| S | ' + ' | '.join(f's (diff) / z_elb (diff) / e_max, T {t:g} s'
                                    for t in t_tots) + ' |')
    print(header)
    print('|' + ' --- |' * (7 + len(t_tots)), flush=True)
    scored = []
    for geometry in candidates(args):
        key = _key(geometry, q_home, args.seeds)
        if key in cache:
            s_total, rows = cache[key]['S'], cache[key]['rows']
        else:
            s_total, rows = evaluate(geometry, q_home, args.seeds, out, len(cache), args.jobs)
            cache[key] = {'S': s_total, 'rows': rows}
            cache_file.write_text(json.dumps(cache, indent=1))
        scored.append((s_total, geometry, rows))
        print(_fmt_row(geometry, s_total, rows), flush=True)
    best = min(scored, key=lambda item: item[0])
    g = best[1]
    print(f'best: S {best[0]:.3f} at ceiling {g.ceiling_z} m (iiwa base z {g.iiwa_base_z:.3f}), '
          f'base ({g.base_xy[0]}, {g.base_xy[1]}) m, links {g.lengths} m')
    return 0


if __name__ == '__main__':
    sys.exit(main())
