#!/usr/bin/env python3
r"""The preview's rate between (19) and the scaled preview (issue 13).

The paper's (19) previews x' at sigma0 + tau_i, where the plan would be at s = 1; the scaled
preview (``ik.preview: scaled``) at sigma0 + s tau_i, where it goes at the applied s. This
script previews the predictive method at

    sigma_i = sigma0 + s^a_i tau_i,    s = max(s_applied, PREVIEW_MIN_S),    0 <= a_i <= 1,

whatever ``ik.preview`` says, with a_i from the first argument A:
- a number a in [0, 1]: a_i = a, so 0 is (19) and 1 the scaled preview;
- ``linear``: a_i = 1 - tau_i / tau_p, the first instants where the plan goes, the last one
  where (19) aims;
- ``window:TC``: a_i = max(0, 1 - tau_i / TC) [s]; the shipped ``ik.preview: blended`` is
  ``window:0.015``.

The local method is left as published. The script patches the core for the run (worker
processes fork and keep the patch), then runs ``predictive-ik-eval`` or
``scripts/evaluate_pathset.py`` with the remaining arguments:

    .venv/bin/python docs/experiments/preview_rate.py 0.5 eval --paths X2 --methods shipped \
        --formulation weighted --seeds 10 --no-figures --out out/preview_a0.5
    .venv/bin/python docs/experiments/preview_rate.py window:0.026 pathset --seeds 3 \
        --out out/ps_w26

Findings: docs/motion_quality.md, *The preview's rate*.
"""
from pathlib import Path
import sys

import numpy as np

from predictive_ik.core import controller
from predictive_ik.core.local import LocalIK

sys.path.insert(0, str(Path(__file__).resolve().parent))
from patched_run import run_patched  # noqa: E402, I100  (a sibling script, by path)

_INIT = controller.PredictiveIK.__init__


def exponents(a, tau: np.ndarray) -> np.ndarray:
    """a_i of the instants tau_i [s] for the argument a (module doc)."""
    if a == 'linear':
        return 1.0 - tau / tau[-1]
    if isinstance(a, str) and a.startswith('window:'):
        return np.clip(1.0 - tau / float(a[len('window:'):]), 0.0, 1.0)
    return np.full(tau.shape, float(a))


def parse(text: str):
    """Check the argument A: 'linear', 'window:TC', or a number in [0, 1]."""
    if text == 'linear':
        return text
    if text.startswith('window:'):
        if not float(text[len('window:'):]) > 0.0:
            raise ValueError(f'the window must be > 0 [s], got {text!r}')
        return text
    a = float(text)
    if not 0.0 <= a <= 1.0:
        raise ValueError(f"the exponent a must be in [0, 1], 'linear' or 'window:TC', "
                         f'got {text!r}')
    return a


def unpatch() -> None:
    """Give the core its own preview back."""
    controller.PredictiveIK.__init__ = _INIT


def patch(a) -> None:
    """Preview at sigma0 + s^a_i tau_i from now on (a as :func:`parse` returns it).

    The controller's own blended branch does the work: each new predictive controller gets
    the exponents a_i in place of the shipped window's (a = 0: s^0 = 1, (19); a = 1: s, the
    scaled preview, to the bit).
    """
    a = parse(str(a))

    def init(self, *args, **kwargs):
        _INIT(self, *args, **kwargs)
        if not (isinstance(self, LocalIK) or self._scaled_preview):
            self._blend = exponents(a, self.horizon.tau)   # local as published; r = 3 scaled

    controller.PredictiveIK.__init__ = init


def main(argv=None) -> int:
    """preview_rate.py A {eval|pathset} ARGS...: patch, then run the command with ARGS."""
    return run_patched(argv, patch, unpatch, __doc__)


if __name__ == '__main__':
    sys.exit(main())
