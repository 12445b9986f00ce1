#!/usr/bin/env python3
r"""The elbow request with feedback on the height it has lost (issue 13, an experiment).

The paper's secondary task asks the elbow's height to rise at xd_2 = |d eta / d sigma| (per
nominal second; the core scales it by the planned s_i). Integrated from the start of the path
it is a reference height z_ref(sigma) = z_e(0) + eta(sigma) (1 m). A velocity request cannot
win back what the path took: after a dip the elbow goes on rising at the nominal rate from
the lower height. This script adds a one-sided feedback on the deficit, shaped by the
request itself so that it ends with the path and stops with s:

    xd_2,i = s_i |d eta / d sigma|(sigma_i) (1 m + c max(0, z_ref(sigma0) - z_e(q0)))

so that, followed exactly, dz / d eta = 1 m + c e: the deficit e decays as exp(-c eta) along
the path whatever T_tot. c = 0 is the shipped request. The script patches the core for the
run, then runs ``predictive-ik-eval`` or ``scripts/evaluate_pathset.py``:

    .venv/bin/python docs/experiments/elbow_feedback.py 5 eval --paths X1 --methods shipped \
        --formulation weighted --seeds 10 --no-figures --out out/fb5
"""
from pathlib import Path
import sys

import numpy as np

from predictive_ik.core import controller
from predictive_ik.core.local import LocalIK

sys.path.insert(0, str(Path(__file__).resolve().parent))
from patched_run import run_patched  # noqa: E402, I100  (a sibling script, by path)

_TERMS = controller.PredictiveIK._task_terms


def unpatch() -> None:
    """Give the core its own elbow request back."""
    controller.PredictiveIK._task_terms = _TERMS


def patch(c: float) -> None:
    """Add the feedback of gain c [1/m] to the predictive method's elbow request."""
    c = float(c)
    if not c >= 0.0:
        raise ValueError(f'the gain c must be >= 0 [1/m], got {c!r}')

    def task_terms(self, measured_tcp):
        _TERMS(self, measured_tcp)
        if isinstance(self, LocalIK) or self.cfg.secondary_task != 'elbow_height':
            return
        sigma, z_e = self.cmd.sigma, float(self.kin.xe[0, 2])
        if getattr(self, '_fb_traj', None) is not self.trajectory or sigma == 0.0:
            self._fb_traj, self._fb_sigma, self._fb_zref = self.trajectory, sigma, z_e
        rate = float(np.linalg.norm(self._xd_des[0])) * self._inv_length
        self._fb_zref += rate * (sigma - self._fb_sigma)
        self._fb_sigma = sigma
        self._elbow_rate *= 1.0 + c * max(0.0, self._fb_zref - z_e)

    controller.PredictiveIK._task_terms = task_terms


def main(argv=None) -> int:
    """elbow_feedback.py C {eval|pathset} ARGS...: patch, then run the command with ARGS."""
    return run_patched(argv, patch, unpatch, __doc__)


if __name__ == '__main__':
    sys.exit(main())
