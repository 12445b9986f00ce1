"""predictive_ik.sim: MuJoCo plant under a cascade P-PI torque loop (paper, Section IV).

No rclpy here. ``build_mj_model`` / ``render_png`` (the robot's MuJoCo model) come from
``predictive_ik.sim.model``.
"""
from predictive_ik.sim.controller import (min_inertia_ratio, PPIController, PPIGains,
                                          ppi_gains)
from predictive_ik.sim.plant import add_point_mass, MujocoPlant, robot_plant

try:  # the model module is written in parallel; the plant works with any MjModel
    from predictive_ik.sim.model import build_mj_model, render_png
except ImportError:  # pragma: no cover - only before predictive_ik/sim/model.py exists
    pass

__all__ = ['PPIController', 'PPIGains', 'ppi_gains', 'min_inertia_ratio', 'MujocoPlant', 'add_point_mass',
           'robot_plant', 'build_mj_model', 'render_png']
