#!/usr/bin/env python3
"""Per-tick cost of the whole IK step on path X1, T_tot = 1 s, ideal plant.

The step is kinematics at p + 1 configurations, QP update, solve and bookkeeping; the
results are mean, p99, max and ticks over 1 ms.

    .venv/bin/python scripts/benchmark_ik.py [--ticks 3000] [--cases p3-weighted-daqp ...]
        [--paced]

A case is <method>-<formulation>-<backend>, method in local, p3, p5 (and p3r3). The garbage
collector is off during the timed loop, as in the closed-loop runner and the ROS node.

Run under ``chrt -f 40 taskset -c 1`` for the loop's own figures. The ticks run back to back
by default; a process that computes without a pause under SCHED_FIFO is then stopped by the
kernel for 50 ms once a second (real-time throttling, ``sched_rt_runtime_us`` 950000 of
1000000): one tick of 47-52 ms in a case's max (it adds about 0.017 ms to a 3000-tick mean).
``--paced`` starts each tick a period T after the last, as the node's loop does: no throttling,
and the mean of a loop that sleeps between ticks (slower: colder caches).
"""
import argparse
import gc
import os
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')   # before numpy: see scripts/env.sh

import numpy as np  # noqa: E402

from predictive_ik import load_config  # noqa: E402
from predictive_ik.core import make_controller  # noqa: E402
from predictive_ik.paths import path_x1, Trajectory  # noqa: E402
from predictive_ik.robot.kinematics import default_kinematics  # noqa: E402
from predictive_ik.robot.static_ik import static_ik  # noqa: E402

DEFAULT_CASES = ('local-weighted-daqp', 'p3-weighted-daqp', 'p5-weighted-daqp',
                 'local-hierarchical-daqp', 'p3-hierarchical-daqp', 'p5-hierarchical-daqp',
                 'p3-weighted-osqp', 'p3-hierarchical-osqp')


def config_for(case: str):
    method, formulation, backend = case.split('-')
    cfg = load_config().with_solver(backend=backend)
    ik = {'formulation': formulation}
    if method == 'local':
        ik['method'] = 'local'
    else:
        ik.update(method='predictive', instants=int(method[1]), order=3 if 'r3' in method else 2)
    return cfg.with_ik(**ik)


def run(case: str, ticks: int, t_tot: float, paced: bool = False) -> dict:
    cfg = config_for(case)
    kin = default_kinematics(cfg)
    path = path_x1()
    ctl = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    ctl.start(Trajectory(path, t_tot), static_ik(kin, cfg.robot, path.start))
    times = np.zeros(ticks)
    for _ in range(50):                       # warm-up: first set-ups
        ctl.step()
    gc.collect()
    gc.disable()
    try:
        next_start = time.perf_counter()
        for k in range(ticks):
            wait = next_start - time.perf_counter()
            if paced and wait > 0.0:
                time.sleep(wait)
            t0 = time.perf_counter()
            next_start = max(next_start + ctl.T, t0)
            ctl.step()
            times[k] = time.perf_counter() - t0
    finally:
        gc.enable()
    return {'case': case, 'mean': times.mean(), 'p99': np.percentile(times, 99),
            'max': times.max(), 'over_1ms': int(np.sum(times > 1e-3)),
            'failures': ctl.stats.failures, 'brakes': ctl.stats.brakes}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--ticks', type=int, default=3000)
    ap.add_argument('--t-tot', type=float, default=1.0)
    ap.add_argument('--cases', nargs='+', default=list(DEFAULT_CASES))
    ap.add_argument('--paced', action='store_true',
                    help='start each tick a period after the last (as the 1 kHz loop)')
    args = ap.parse_args(argv)
    print(f'X1, T_tot = {args.t_tot} s, {args.ticks} ticks per case (times in ms)'
          f'{", paced at T" if args.paced else ", back to back"}')
    print(f'{"case":28s} {"mean":>7s} {"p99":>7s} {"max":>7s} {">1ms":>6s} {"fail":>5s}')
    rows = []
    for case in args.cases:
        r = run(case, args.ticks, args.t_tot, args.paced)
        rows.append(r)
        print(f'{case:28s} {1e3 * r["mean"]:7.3f} {1e3 * r["p99"]:7.3f} {1e3 * r["max"]:7.3f} '
              f'{r["over_1ms"]:6d} {r["failures"]:5d}', flush=True)
    by = {r['case']: r for r in rows}
    for form in ('weighted', 'hierarchical'):
        a, b = by.get(f'p3-{form}-daqp'), by.get(f'local-{form}-daqp')
        if a and b:
            print(f'ratio p3 / local ({form}, daqp), mean: {a["mean"] / b["mean"]:.2f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
