"""The secondary task acts while the path runs (issue 13).

The elbow is raised above the local method's: w4, which stops self-motion after the path,
does not cancel the elbow's move.
"""
from predictive_ik.core.controller import PredictiveIK
from predictive_ik.evaluation.experiment import run, RunSpec


def _z_elb(method):
    """z_elb,mean over sigma < T_tot on nominal X1 at 4 s (s ~ 1), weighted form [m]."""
    return run(RunSpec('X1', 4.0, method, 0, formulation='weighted')).metrics['z_elb_mean']


def test_weighted_elbow_rises_above_the_local_methods(monkeypatch):
    """Measured: local 1.332 m; shipped 1.421 m; with w4 on the elbow's move too 1.195 m.

    With w4 at its former weight 1 (before stop 25): shipped 1.392 m, elbow's move damped 1.335 m.
    """
    local = _z_elb('local')
    assert _z_elb('shipped') - local >= 0.06
    monkeypatch.setattr(PredictiveIK, 'frees_elbow', False)
    assert _z_elb('shipped') - local <= 0.0


def test_the_local_method_keeps_its_w4():
    """ik.smoothing and the free task velocity are the predictive method's.

    The baseline keeps w4 at weight 1 on the whole joint velocity, as it has been measured.
    """
    from predictive_ik import load_config
    from predictive_ik.core import make_controller
    from predictive_ik.robot.kinematics import default_kinematics
    cfg = load_config().with_ik(formulation='weighted')
    kin = default_kinematics(cfg)
    assert cfg.ik.smoothing == cfg.ik.weights[2] == 10.0
    predictive = make_controller(kin, cfg.robot, cfg.ik, cfg.solver)
    assert predictive.weights['smoothing'] == 10.0 and predictive.qp.frees_task
    local_cfg = cfg.with_ik(method='local')
    local = make_controller(kin, local_cfg.robot, local_cfg.ik, local_cfg.solver)
    assert local.weights['smoothing'] == 1.0 and not local.qp.frees_task
