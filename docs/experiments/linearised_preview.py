#!/usr/bin/env python3
"""The task's preview linearised in s (issue 13): measured, not kept (docs/motion_quality.md).

With the paper's preview (19), x'(sigma0 + tau_i), a lower s shrinks the velocity asked at each
instant but does not move a bend later in the plan. Here the plan's nominal time is the one
the scalings give, sigma_i = sigma0 + sum_{j<=i} s_j dtau_j (dtau_j = tau_j - tau_{j-1}), and
the task's target is expanded about the last plan's scalings s_bar (at least PREVIEW_MIN_S):

    s_i x'(sigma_i) ~ x'(sb_i) s_i + s_bar_i x''(sb_i) sum_{j<=i} dtau_j (s_j - s_bar_j),

with sb_i = sigma0 + sum_{j<=i} s_bar_j dtau_j. Every task row then has entries on the earlier
s_j. The script patches the core for the run (the weighted form; the local method is left as
it is) and prints one line per case, against the shipped preview:

    .venv/bin/python docs/experiments/linearised_preview.py X2:0.8:1 square:1.2:0

A case is name:T_tot:seed (X1, X2, or a name of config/path_set.yaml; a fourth field 'h'
takes the name from config/path_set_holdout.yaml).
"""
import sys

import numpy as np

from predictive_ik.config import config_file
from predictive_ik.core import controller
from predictive_ik.core.formulation import PredictiveQP
from predictive_ik.core.local import LocalIK
from predictive_ik.evaluation.experiment import run, RunSpec

_TASK_TERMS = controller.PredictiveIK._task_terms
_UPDATE = PredictiveQP.update


def _linearised_task_terms(self, measured_tcp):
    """Compute the shipped terms, then x', x'' at the previews sb_i of the last plan."""
    _TASK_TERMS(self, measured_tcp)
    if isinstance(self, LocalIK):
        self.qp.linearised = None
        return
    dtau = np.diff(np.concatenate(([0.0], self.horizon.tau)))
    s_bar = np.maximum(self._s_plan, controller.PREVIEW_MIN_S)
    sig = self._sig_all
    sig[1:] = sig[0] + np.cumsum(s_bar * dtau)
    xdd = np.zeros((self.horizon.p + 1, 3))
    self._table.evaluate(sig, self._xdes, self._xd_des, xdd)
    if self.cfg.secondary_task == 'elbow_height':
        controller.kernels.elbow_rate(self._xd_des, self._s_plan, self._inv_length,
                                      self._elbow_rate)
    self.qp.linearised = (s_bar, dtau, xdd[1:])


def _linearised_update(self, z0, J, v, *rest):
    """Write the shipped rows, then the task rows' s columns and targets of the expansion."""
    _UPDATE(self, z0, J, v, *rest)
    lin = getattr(self, 'linearised', None)
    if lin is None:
        return
    s_bar, dtau, xdd = lin
    rows = self.level_rows['task']
    p, m = self.p, self.m
    gain = np.zeros((p, m))
    gain[:, :3] = s_bar[:, None] * xdd                    # s_bar_i x''(sb_i)
    lower = np.tril(np.ones((p, p))) * dtau               # [i, j] = dtau_j for j <= i
    cols = -np.einsum('ia,ij->iaj', gain, lower).reshape(p * m, p)
    cols[np.arange(p * m), np.repeat(np.arange(p), m)] -= v.reshape(-1)
    self.R[rows, self.nu:self.nu + p] = cols
    self.b[rows] -= (gain * (lower @ s_bar)[:, None]).reshape(-1)


def measure(case: str, linearised: bool) -> str:
    """Run one case (weighted form, shipped configuration) and return its line."""
    parts = case.split(':')
    name, t_tot, seed = parts[0], float(parts[1]), int(parts[2])
    file = 'path_set_holdout.yaml' if parts[3:] == ['h'] else 'path_set.yaml'
    path_file = None if name in ('X1', 'X2') else str(config_file(file))
    controller.PredictiveIK._task_terms = _linearised_task_terms if linearised else _TASK_TERMS
    PredictiveQP.update = _linearised_update if linearised else _UPDATE
    try:
        m = run(RunSpec(name, t_tot, 'shipped', seed, formulation='weighted',
                        path_file=path_file)).metrics
    finally:
        controller.PredictiveIK._task_terms = _TASK_TERMS
        PredictiveQP.update = _UPDATE
    return (f"{case:22s} {'linearised' if linearised else 'shipped':10s} "
            f"e_max {m['e_max']:.2e} m  s_mean {m['s_mean']:.3f}  finished {m['finished']}  "
            f"chatter {100 * m['chatter']:.2f} %")


def main(argv=None) -> int:
    cases = (sys.argv[1:] if argv is None else argv) or ['X2:0.8:1', 'square:1.2:0']
    for case in cases:
        for linearised in (False, True):
            print(measure(case, linearised), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
