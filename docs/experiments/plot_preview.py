#!/usr/bin/env python3
"""The path error and s of one case with the paper's preview (19) and the shipped blended one.

Runs the case (ideal plant, until rest) with ``ik.preview: nominal`` and ``blended`` in both
formulations and plots, over the wall time, the distance of the TCP to the path (log scale)
and the applied s:

    .venv/bin/python docs/experiments/plot_preview.py X2 2 1 --out docs/results/preview_X2_T2.png

Arguments: path (X1, X2 or a name of config/path_set.yaml), T_tot [s], seed. Prints each run's
e_max (whole run) and s_mean. Findings: docs/motion_quality.md, *The preview's rate*.
"""
import argparse
import sys

import numpy as np

from predictive_ik.config import config_file
from predictive_ik.evaluation.experiment import resolve_path, run, RunSpec
from predictive_ik.paths import distance_to_path

PREVIEWS = ('nominal', 'blended')
FORMS = ('weighted', 'hierarchical')


def measure(path: str, t_tot: float, seed: int) -> dict:
    """{(form, preview): (t [s], e [m], s [-], metrics)} of the four runs."""
    path_file = None if path in ('X1', 'X2') else str(config_file('path_set.yaml'))
    out = {}
    for form in FORMS:
        for preview in PREVIEWS:
            spec = RunSpec(path, t_tot, 'shipped', seed, formulation=form, path_file=path_file,
                           ik_overrides=(('preview', preview),))
            result = run(spec)
            log = result.log
            e = distance_to_path(resolve_path(spec).path, np.asarray(log['tcp']))
            out[form, preview] = (np.asarray(log['t']), e, np.asarray(log['s']), result.metrics)
    return out


def plot(runs: dict, title: str, out: str) -> None:
    """Two rows (e, s), a column per formulation, both previews in each panel."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, len(FORMS), figsize=(11, 6), sharex=True)
    styles = {'nominal': dict(color='0.55', lw=1.0), 'blended': dict(color='C0', lw=1.2)}
    for col, form in enumerate(FORMS):
        for preview in PREVIEWS:
            t, e, s, m = runs[form, preview]
            label = f"{preview}: e_max {m['e_max']:.1e} m, s_mean {m['s_mean']:.3f}"
            axes[0, col].semilogy(t, np.maximum(e, 1e-9), label=label, **styles[preview])
            axes[1, col].plot(t, s, **styles[preview])
        axes[0, col].set_title(f'{form}')
        axes[0, col].legend(fontsize=8)
        axes[1, col].set_xlabel('t [s]')
    axes[0, 0].set_ylabel('distance to the path [m]')
    axes[1, 0].set_ylabel('s [-]')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    """Entry point; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('path')
    ap.add_argument('ttot', type=float)
    ap.add_argument('seed', type=int)
    ap.add_argument('--out', default=None, help='PNG to write (none: print only)')
    args = ap.parse_args(argv)
    runs = measure(args.path, args.ttot, args.seed)
    for (form, preview), (_, _, _, m) in runs.items():
        print(f"{form:12s} {preview:8s} e_max {m['e_max']:.2e} m  s_mean {m['s_mean']:.3f}  "
              f"z_elb {m['z_elb_mean']:.3f} m  finished {m['finished']}", flush=True)
    if args.out:
        plot(runs, f'{args.path} at T_tot = {args.ttot:g} s, seed {args.seed}: the preview (19) '
                   'against the blended one', args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
