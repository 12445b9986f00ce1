#!/usr/bin/env python3
"""Picture of the robot at a path's start pose: stick figure from pinocchio FK, with X1 and X2.

The start pose is the evaluation's (static IK, elbow up, seeded at ``q_home``, of the path's
first point). Two views: 3D and the side view y-z. Prints the start configuration, the elbow
and the TCP.

    .venv/bin/python scripts/robot_picture.py [--path X1] [--out docs/robot_start_X1.png]
"""
import argparse
import os
from pathlib import Path
import sys

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from predictive_ik import load_config  # noqa: E402
from predictive_ik.paths import paper_path  # noqa: E402
from predictive_ik.robot.kinematics import default_kinematics  # noqa: E402
from predictive_ik.robot.static_ik import static_ik  # noqa: E402

#: Frames joined by the stick figure, base to tool tip.
CHAIN = ('planar_link_1', 'planar_link_2', 'iiwa_link_0', 'iiwa_link_2', 'elbow',
         'iiwa_link_6', 'flange', 'tcp')
SAMPLES = 400


def frame_positions(kin, q) -> np.ndarray:
    """World positions [m] of the CHAIN frames at q (joint order of the config)."""
    q_pin = np.zeros(kin.n)
    q_pin[kin._to_pin] = q
    data = kin.model.createData()
    pin.framesForwardKinematics(kin.model, data, q_pin)
    return np.array([data.oMf[kin.model.getFrameId(name)].translation for name in CHAIN])


def main(argv=None) -> int:
    """Solve the start pose, draw it, print it."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--path', default='X1')
    p.add_argument('--out', default='docs/robot_start_X1.png')
    args = p.parse_args(argv)
    config = load_config()
    kin = default_kinematics(config)
    path = paper_path(args.path)
    q0 = static_ik(kin, config.robot, path.start)
    pts = frame_positions(kin, q0)
    print(f'{args.path} start q [rad]: {np.round(q0, 3).tolist()}')
    print(f'elbow {np.round(kin.elbow(q0), 3).tolist()} m, '
          f'tcp {np.round(kin.tcp(q0), 3).tolist()} m')
    top = np.array([pts[0][0], pts[0][1], pts[0][2]])
    chain = np.vstack([top + (0.0, 0.0, 0.1), pts])
    curves = {}
    for name in ('X1', 'X2'):
        geo = paper_path(name)
        curves[name] = np.zeros((SAMPLES, 3))
        geo.evaluate_into(np.linspace(0.0, geo.length, SAMPLES), curves[name])
    fig = plt.figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1, projection='3d')
    side = fig.add_subplot(1, 2, 2)
    elbow = kin.elbow(q0)
    for name, c in curves.items():
        ax.plot(c[:, 0], c[:, 1], c[:, 2], lw=1, label=name)
        side.plot(c[:, 1], c[:, 2], lw=1, label=name)
    ax.plot(chain[:, 0], chain[:, 1], chain[:, 2], 'o-', color='k', lw=3, ms=4)
    ax.scatter(*elbow, color='r', s=40, label='elbow')
    side.plot(chain[:, 1], chain[:, 2], 'o-', color='k', lw=3, ms=4)
    side.scatter(elbow[1], elbow[2], color='r', s=40, label='elbow')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.set_box_aspect(np.ptp(np.vstack([chain, *curves.values()]), axis=0))
    side.set_xlabel('y [m] (view along -x)')
    side.set_ylabel('z [m]')
    side.set_aspect('equal')
    side.grid(True, lw=0.3)
    side.legend(loc='lower left', fontsize=8)
    fig.suptitle(f'start pose on {args.path} (static IK from q_home), planar base '
                 f'({pts[0][0]:.2f}, {pts[0][1]:.2f}, {pts[0][2]:.2f}) m')
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
