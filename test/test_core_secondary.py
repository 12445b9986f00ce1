"""The secondary task acts while the path runs (issue 13).

The elbow is raised above the local method's: w4, which stops self-motion after the path,
does not cancel the elbow's move.
"""
import pytest

from predictive_ik.core.controller import PredictiveIK
from predictive_ik.evaluation.experiment import run, RunSpec


def _z_elb(method):
    """z_elb,mean over sigma < T_tot on nominal X1 at 4 s (s ~ 1), weighted form [m]."""
    return run(RunSpec('X1', 4.0, method, 0, formulation='weighted')).metrics['z_elb_mean']


def test_weighted_elbow_rises_above_the_local_methods(monkeypatch):
    """Measured: local 1.332 m; shipped 1.392 m; with w4 on the whole of qd 1.335 m."""
    local = _z_elb('local')
    assert _z_elb('shipped') - local >= 0.04
    monkeypatch.setattr(PredictiveIK, 'frees_elbow', False)
    assert _z_elb('shipped') - local == pytest.approx(0.0, abs=0.02)
