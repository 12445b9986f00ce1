"""predictive_ik.sim: MuJoCo plant under a cascade P-PI torque loop (paper, Section IV).

No rclpy here. ``build_mj_model`` / ``render_png`` (the robot's MuJoCo model) come from
``predictive_ik.sim.model``.
"""
from predictive_ik.sim.controller import (min_inertia_ratio, ppi_gains, PPIController,
                                          PPIGains)
from predictive_ik.sim.model import build_mj_model, render_png
from predictive_ik.sim.plant import add_point_mass, MujocoPlant, robot_plant
from predictive_ik.sim.render import render_frames

__all__ = ['PPIController', 'PPIGains', 'ppi_gains', 'min_inertia_ratio', 'MujocoPlant',
           'add_point_mass', 'robot_plant', 'render_frames', 'build_mj_model', 'render_png']
