"""Benchmark of :meth:`Kinematics.evaluate` (prints figures; ``python -m ...benchmark``)."""
import sys
import timeit

import numpy as np

from predictive_ik.config import load_config
from predictive_ik.robot.kinematics import default_kinematics

BATCHES = (1, 3, 5, 8)      # configurations per call: p = 3 and p = 5 of the paper
REPEAT = 5                  # timeit repetitions (the best is reported)
NUMBER = 2000               # calls per repetition


def main(argv=None) -> int:
    """Print the time of one ``evaluate`` call for each batch size [us]."""
    config = load_config()
    kin = default_kinematics(config)
    rng = np.random.default_rng(0)
    for k in BATCHES:
        Q = rng.uniform(config.robot.q_min, config.robot.q_max, size=(k, kin.n))
        best = min(timeit.repeat(lambda: kin.evaluate(Q), repeat=REPEAT, number=NUMBER))
        per_call = best / NUMBER * 1e6
        print(f'evaluate k={k}: {per_call:7.1f} us per call, {per_call / k:5.1f} us per q')
    return 0


if __name__ == '__main__':
    sys.exit(main())
