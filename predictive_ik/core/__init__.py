"""Predictive IK core (ROS-free): horizon (14)-(16), QP (18)-(26), controllers, closed loop."""
from predictive_ik.core.closed_loop import run_closed_loop, RunLog  # noqa: F401
from predictive_ik.core.controller import Command, PredictiveIK  # noqa: F401
from predictive_ik.core.horizon import Horizon, Integrator, make_horizon  # noqa: F401
from predictive_ik.core.horizon import parabolic_instants  # noqa: F401
from predictive_ik.core.limits import braking_input, JointLimits  # noqa: F401
from predictive_ik.core.local import LocalIK, make_controller  # noqa: F401
from predictive_ik.core.qp import DaqpBackend, OsqpBackend, QPData, QPResult  # noqa: F401
