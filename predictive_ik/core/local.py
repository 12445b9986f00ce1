"""The local method (9) at acceleration level, the paper's baseline (Flacco et al. [19]).

The same tasks, priorities, limits and viability as the predictive method, imposed at the current
instant only: one prediction instant tau_1 = T, so the task (5) is asked of qd(T) = qd0 + T qdd
and the Jacobians are those of q(T). It is ``PredictiveIK`` with p = c = 1.
"""
from predictive_ik.config import IKConfig, RobotConfig, SolverConfig
from predictive_ik.core.controller import PredictiveIK


class LocalIK(PredictiveIK):
    """Task-priority IK with scaling on the current instant (no horizon)."""

    #: the paper's baseline as published: no bound on the move's rate
    bounds_move_rate = False
    #: nor the braking curve of the CLIK term: K e_c as (19)
    brakes_correction = False
    #: and w4 damps every joint velocity, the elbow's move and the task's included
    frees_elbow = False
    frees_task = False
    #: and w4 keeps the weight 1 of (21) it has been measured with, whatever ik.smoothing
    smoothing = 1.0
    #: and (20)'s secondary level is strict, w3 + 1e-5 w4 (LEVEL_PROXIMAL)
    weighs_secondary = False
    #: and bounds no torque (ik.torque_limits)
    limits_torque = False
    #: and previews as (19) (ik.preview 'blended' aside)
    blends_preview = False
    #: and leaves s uncapped by the bends ahead (REACH_CAP)
    caps_reach = False

    def __init__(self, kin, robot: RobotConfig, ik: IKConfig, solver: SolverConfig):
        super().__init__(kin, robot, ik, solver, instants=[ik.period])


def make_controller(kin, robot: RobotConfig, ik: IKConfig, solver: SolverConfig):
    """Make the controller ik.method names: 'predictive' or 'local'."""
    cls = LocalIK if ik.method == 'local' else PredictiveIK
    return cls(kin, robot, ik, solver)
