#!/usr/bin/env python3
"""Applied acceleration of one path, weighted (21) and hierarchical (20), before and after.

    .venv/bin/python scripts/plot_applied_acceleration.py --save-npz out/after.npz
    .venv/bin/python scripts/plot_applied_acceleration.py --npz out/after.npz \
        --before out/before.npz --out docs/results/applied_acceleration_square.png

A run: the path ``--path`` of config/path_set.yaml at ``--ttot``, ideal plant, from rest until
rest; the saved arrays are qdd (K, n) per formulation. ``--before`` is the same file written
by this script's run function on an older checkout (its PYTHONPATH), for the comparison.
"""
import argparse
from pathlib import Path
import sys

import numpy as np

FORMULATIONS = ('weighted', 'hierarchical')
JOINTS = ('iiwa_2', 'iiwa_4', 'iiwa_6')


def run(path_name: str, t_tot: float, config_file=None) -> dict:
    """Return {formulation: qdd (K, n)} of the shipped configuration on one path [rad/s^2]."""
    from predictive_ik.config import config_file as packaged, load_config
    from predictive_ik.core import make_controller, run_closed_loop
    from predictive_ik.evaluation.experiment import load_eval_path_file
    from predictive_ik.paths import Trajectory
    from predictive_ik.robot.kinematics import default_kinematics
    from predictive_ik.robot.static_ik import static_ik
    cfg = load_config(config_file)
    kin = default_kinematics(cfg)
    path = load_eval_path_file(packaged('path_set.yaml'))[path_name].path
    q0 = static_ik(kin, cfg.robot, path.start)
    out = {}
    for form in FORMULATIONS:
        c = cfg.with_ik(formulation=form)
        ctl = make_controller(kin, c.robot, c.ik, c.solver)
        log = run_closed_loop(ctl, Trajectory(path, t_tot), q0)
        out[form] = log.qdd
    return out


def chatter(qdd: np.ndarray, qdd_max: float = 12.0) -> float:
    """Share of ticks whose applied acceleration jumps by more than qdd_max / 2 [-]."""
    return float(np.mean(np.abs(np.diff(qdd, axis=0)).max(axis=1) > 0.5 * qdd_max))


def swings_per_second(qdd: np.ndarray, qdd_max: float = 12.0, period: float = 1e-3) -> float:
    """Swings between the bounds per second of the run (evaluation/metrics.py) [1/s]."""
    from predictive_ik.evaluation.metrics import swing_count, SWING_WINDOW
    bound = np.full(qdd.shape[1], qdd_max)
    count = swing_count(qdd, -bound, bound, int(round(SWING_WINDOW / period)))
    return count / (qdd.shape[0] * period)


def plot(after: dict, before: dict, out: Path, title: str, joint_names,
         labels=('before', 'after')) -> None:
    """Two rows (before, after) x two columns (formulations) of three joints' qdd."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    rows = [(labels[0], before), (labels[1], after)] if before else [(labels[1], after)]
    fig, axes = plt.subplots(len(rows), 2, figsize=(11, 3.2 * len(rows)), sharey=True,
                             squeeze=False)
    for r, (label, runs) in enumerate(rows):
        for c, form in enumerate(FORMULATIONS):
            ax, qdd = axes[r, c], runs[form]
            t = 1e-3 * np.arange(1, qdd.shape[0] + 1)
            for name in JOINTS:
                ax.plot(t, qdd[:, joint_names.index(name)], lw=0.7, label=name)
            ax.set_title(f'{form}, {label}: chatter {100 * chatter(qdd):.1f} % of ticks, '
                         f'{swings_per_second(qdd):.1f} swings/s', fontsize=9)
            ax.axhline(12.0, color='b', ls='--', lw=0.6)
            ax.axhline(-12.0, color='b', ls='--', lw=0.6)
            ax.set_xlabel('t [s]')
        axes[r, 0].set_ylabel('applied qdd [rad/s^2]')
    axes[0, 0].legend(fontsize=8, loc='upper right')
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main(argv=None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--path', default='square')
    p.add_argument('--ttot', type=float, default=1.2)
    p.add_argument('--config', default=None)
    p.add_argument('--save-npz', default=None, help='run and save {formulation: qdd}')
    p.add_argument('--npz', default=None, help='the after runs, saved by --save-npz')
    p.add_argument('--before', default=None, help='the before runs, saved by --save-npz')
    p.add_argument('--out', default=None, help='PNG to write')
    p.add_argument('--labels', nargs=2, default=('before', 'after'),
                   help='names of the two rows (before, after)')
    args = p.parse_args(argv)
    if args.save_npz:
        runs = run(args.path, args.ttot, args.config)
        np.savez(args.save_npz, **runs)
        for form, qdd in runs.items():
            print(f'{form}: {qdd.shape[0]} ticks, chatter {100 * chatter(qdd):.2f} %, '
                  f'{swings_per_second(qdd):.1f} swings/s')
    if args.out:
        after = dict(np.load(args.npz)) if args.npz else run(args.path, args.ttot, args.config)
        before = dict(np.load(args.before)) if args.before else None
        names = ['planar_1', 'planar_2'] + [f'iiwa_{i}' for i in range(1, 8)]
        plot(after, before, Path(args.out),
             f'{args.path}, T_tot {args.ttot:g} s, ideal plant, shipped configuration',
             names, tuple(args.labels))
        print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
