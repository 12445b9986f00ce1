"""The demo (``./scripts/demo``): grows with the package; see README.

So far: the robot model (pinocchio frames at q = 0 and at home) and a picture of it (MuJoCo).
"""
import argparse
import json
import os
from pathlib import Path
import sys

import numpy as np

DEFAULT_OUT = 'out/demo'
IMAGE_NAME = 'robot_home.png'
HEADLESS_GL = 'egl'         # MuJoCo off-screen back end without a display (notes section 2)


def robot_summary(out_dir, config=None) -> dict:
    """TCP and elbow positions [m] at q = 0 and at ``q_home``, and a PNG of the home pose.

    Args:
        out_dir: folder of the picture (created).
        config: package configuration (default: ``load_config()``).

    Returns:
        ``{'joints', 'q_home', 'tcp_zero', 'elbow_zero', 'tcp_home', 'elbow_home', 'image'}``
        (lists of floats, the image path as a string, or None if rendering failed).
    """
    os.environ.setdefault('MUJOCO_GL', HEADLESS_GL)   # read when mujoco is first imported
    from predictive_ik.config import load_config
    from predictive_ik.robot import default_kinematics

    config = load_config() if config is None else config
    kin = default_kinematics(config)
    zero, home = np.zeros(kin.n), config.robot.q_home
    summary = {'joints': list(kin.joint_names), 'q_home': home.tolist(),
               'tcp_zero': kin.tcp(zero).tolist(), 'elbow_zero': kin.elbow(zero).tolist(),
               'tcp_home': kin.tcp(home).tolist(), 'elbow_home': kin.elbow(home).tolist()}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        from predictive_ik.sim.model import build_mj_model, render_png
        image = out / IMAGE_NAME
        render_png(build_mj_model(config), home, image, joint_names=config.robot.joints)
        summary['image'] = str(image)
    except Exception as exc:  # noqa: BLE001 - no GL here: the numbers are still useful
        print(f'robot picture not rendered: {exc}', file=sys.stderr)
        summary['image'] = None
    return summary


def _print_robot(summary: dict) -> None:
    fmt = '({:.4f}, {:.4f}, {:.4f})'.format
    print('robot: ' + ', '.join(summary['joints']))
    print(f"  q = 0:    tcp {fmt(*summary['tcp_zero'])} m, elbow {fmt(*summary['elbow_zero'])} m")
    print(f"  q_home:   tcp {fmt(*summary['tcp_home'])} m, elbow {fmt(*summary['elbow_home'])} m")
    print(f"  picture:  {summary['image']}")


def main(argv=None) -> int:
    """Entry point of predictive-ik-demo."""
    parser = argparse.ArgumentParser(prog='predictive-ik-demo', description=__doc__)
    parser.add_argument('--out', default=DEFAULT_OUT, help='output folder (default: %(default)s)')
    args = parser.parse_args(argv)
    out = Path(args.out)
    summary = robot_summary(out)
    _print_robot(summary)
    (out / 'robot_summary.json').write_text(json.dumps(summary, indent=2), encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
