#!/usr/bin/env python3
"""How fast can this robot's TCP move along a path? An upper bound of s_mean from the speed.

At a configuration q the fastest TCP speed along the unit tangent t that the joint velocity
bounds allow is the LP

    v_cap(q) = max v   s.t.   J(q) qd = v t,   |qd_j| <= Qd_j.

Turning at that speed takes the normal acceleration v^2 kappa (kappa the path curvature); the
largest one the acceleration bounds give at q (without the velocity term Jdot qd) is the same
LP with Qdd and the unit normal, a_cap(q), so also v <= sqrt(a_cap(q) / kappa).

The configurations that reach a path point form a 6-dimensional self-motion set; the script
samples it (static IK from random seeds, elbow up and free) and keeps, per point, the largest
v_cap found. With the nominal speed v(sigma) = L eta'(sigma) of (27), the scaling can be at
most s(sigma) = min(1, v_cap / v(sigma)), the time to run the path at least
int_0^T dsigma / s(sigma), and so

    s_mean <= T_tot / int_0^T_tot dsigma / s(sigma)

(the tangential acceleration, Jdot qd and viability lower it further). The sampled
maximum is a lower estimate of the true maximum of v_cap, so the bound is an estimate too.

    .venv/bin/python scripts/speed_capability.py [--path X1] [--t-tot 2] [--points 60]
"""
import argparse
import os
from pathlib import Path
import sys

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402
from scipy.optimize import linprog  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from predictive_ik import load_config  # noqa: E402
from predictive_ik.errors import UnreachableError  # noqa: E402
from predictive_ik.paths import paper_path, Trajectory  # noqa: E402
from predictive_ik.robot.kinematics import default_kinematics  # noqa: E402
from predictive_ik.robot.static_ik import static_ik  # noqa: E402


def speed_cap(J: np.ndarray, t: np.ndarray, qd_max: np.ndarray) -> float:
    """v_cap = max v s.t. J qd = v t, |qd| <= Qd (LP over [qd, v]) [m/s]; also for qdd, a."""
    n = J.shape[1]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_eq = np.hstack([J, -t[:, None]])
    bounds = [(-q, q) for q in qd_max] + [(0.0, None)]
    res = linprog(c, A_eq=A_eq, b_eq=np.zeros(3), bounds=bounds, method='highs')
    return float(res.x[-1]) if res.status == 0 else 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--path', default='X1')
    ap.add_argument('--t-tot', type=float, default=2.0)
    ap.add_argument('--points', type=int, default=60)
    ap.add_argument('--samples', type=int, default=40, help='random seeds per point')
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args(argv)
    cfg = load_config()
    robot = cfg.robot
    kin = default_kinematics(cfg)
    path = paper_path(args.path)
    traj = Trajectory(path, args.t_tot)
    rng = np.random.default_rng(args.seed)
    ells = np.linspace(0.0, path.length, args.points, endpoint=False)
    pts = path.points(ells)
    tangents = path.tangents(ells)
    kappa_vec = path.curvature_vectors(ells)
    kappa = np.linalg.norm(kappa_vec, axis=1)
    normals = kappa_vec / np.maximum(kappa, 1e-12)[:, None]
    qdd_max = np.broadcast_to(robot.qdd_max, (kin.n,))

    def cap(q, k):
        J = kin.tcp_jacobian(q)
        v = speed_cap(J, tangents[k], robot.qd_max)
        if kappa[k] > 1e-9:
            v = min(v, np.sqrt(speed_cap(J, normals[k], qdd_max) / kappa[k]))
        return v
    cap_home, cap_best = np.zeros(args.points), np.zeros(args.points)
    q_prev = None
    for k, x in enumerate(pts):
        q0 = static_ik(kin, robot, x, q_prev)          # the start configurations' family
        q_prev = q0
        cap_home[k] = cap(q0, k)
        best = cap_home[k]
        for _ in range(args.samples):
            seed = rng.uniform(robot.q_min, robot.q_max)
            try:
                q = static_ik(kin, robot, x, seed, elbow_up=bool(rng.integers(2)))
            except UnreachableError:
                continue
            best = max(best, cap(q, k))
        cap_best[k] = best
    sig = np.linspace(0.0, args.t_tot, 4001)
    v_req = path.length * traj.deta(sig)
    ell_sig = path.length * traj.eta(sig)
    for name, cap in (('elbow-up static IK', cap_home), ('best sampled', cap_best)):
        v_cap = np.interp(ell_sig, np.append(ells, path.length), np.append(cap, cap[0]))
        with np.errstate(divide='ignore'):
            s = np.minimum(1.0, v_cap / np.maximum(v_req, 1e-12))
        duration = np.trapezoid(1.0 / s, sig)
        print(f'{name:20s}: v_cap {cap.min():.2f}-{cap.max():.2f} m/s along {args.path}, '
              f's_mean <= {args.t_tot / duration:.3f} at T_tot {args.t_tot} s '
              f'(peak speed asked {v_req.max():.2f} m/s)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
