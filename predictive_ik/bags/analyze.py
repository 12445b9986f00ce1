"""``analyze BAG``: the paper's metrics (Tables I-II) of a recorded ROS run, without rclpy.

What is read (topics found by name, any namespace: the single topic ending in the suffix):

* ``/joint_states`` (measured q [rad], qd [rad/s], effort [N m] of the sim);
* ``/predictive_ik/joint_command`` (q, qd, qdd reference; ``time_from_start`` = sigma [s]);
* ``/predictive_ik/scaling`` (s), ``/mujoco_sim/tcp_pose`` (the simulated TCP [m]),
  ``/predictive_ik/status`` (state, T_tot, step times) and ``/predictive_ik/path`` (the
  geometric path: a C^2 spline through its poses; T_tot = last stamp - first stamp).

The motion (the paper's ``sigma < T_tot`` window): the command stream is cut into segments
where sigma drops (``ctl.start``/``ctl.follow`` reset it: the IK node's approach segment, then
the path). The run analysed is the last segment whose status says ``tracking`` (without a
status: the last one whose sigma reaches T_tot); its ticks with ``sigma < T_tot`` are the
motion. The metrics are computed by :func:`predictive_ik.evaluation.compute_metrics` on the
timeline of the measured joint states of that segment (each state paired with the latest
command received before it, both as stamped by the recorder on receipt):

* ``e_k`` = distance of the TCP of the measured q (forward kinematics) to the path [m]
  (``e_max``, ``e_mean`` over the whole segment, ``e_max_paper``, ``e_mean_paper`` over the
  motion); the same from the sim's TCP pose (100 Hz) over the motion as a cross-check
  (``e_max_tcp_pose``, ``e_mean_tcp_pose``); ``chatter``, ``jerk_rms`` and ``finished`` as
  defined in :mod:`predictive_ik.evaluation.metrics`, from the commanded accelerations;
* ``s_mean``, ``z_elb_mean`` (elbow height of the measured q [m]), ``duration`` [s];
* time: the joint states' and TCP poses' header stamps (the sim's clock). Commands and the
  scaling carry no stamp: they are paired with the states by the recorder's receive times,
  which lag their publication when the recorder falls behind (``recorder_lag_p50/max``,
  receive time - stamp of the joint states [s], tells how much); the commands and the states
  wait in the same recorder, so the pairing holds while the lags are alike;
* ``limit_violations`` (ticks of the segment where the reference or the measured q leaves
  its bounds by more than ``LIMIT_TOL``), plus over the whole bag
  ``command_limit_violations`` (commands with q, qd or qdd out of bounds),
  ``q_meas_violations`` and ``qd_meas_violations`` (measured states out of bounds);
* step times from the IK node's status (10 Hz windows): ``t_solve_mean`` (mean of the window
  means), ``t_solve_max``, ``deadline_misses`` over the segment; ``t_solve_p99`` is the 99th
  percentile of the window maxima (an upper bound of the per-tick p99).

Outputs in ``--out``: ``metrics.json``, ``path.png`` (desired vs measured TCP),
``joints.png`` (measured q, qd and commanded qdd vs limits), ``scaling.png`` (s over time).
"""
import argparse
import json
from pathlib import Path
import sys
from typing import Dict, List, NamedTuple, Optional, Sequence

import numpy as np

from predictive_ik.bags.arrays import (float64_arrays, joint_state_arrays, NS_PER_S,
                                       pose_arrays, trajectory_point_arrays)
from predictive_ik.bags.reader import bag_topics, read_bag
from predictive_ik.errors import InputError, PredictiveIKError

#: Topic suffixes of the streams (``predictive_ik.ros.topics``, kept here: no rclpy import).
TOPICS = {
    'joint_states': '/joint_states',
    'command': '/predictive_ik/joint_command',
    'scaling': '/predictive_ik/scaling',
    'tcp_pose': '/mujoco_sim/tcp_pose',
    'status': '/predictive_ik/status',
    'path': '/predictive_ik/path',
}
REQUIRED = ('joint_states', 'command')
#: A drop of sigma larger than this starts a new segment [s] (sigma never decreases within
#: one trajectory; rounding in the message stays far below).
SIGMA_RESET = 1e-9
#: Consecutive path poses closer than this are merged [m] (as the IK node does).
DUPLICATE_DISTANCE = 1e-6
#: Tolerance on "sigma reached T_tot" [s] (a float sum of T s per tick).
SIGMA_TOL = 1e-9
#: Figures: resolution [dpi] and the number of desired-path samples drawn.
DPI = 90
PATH_SAMPLES = 2000
#: Metrics printed by the table, with their units.
TABLE_ROWS = (('e_max', 'm'), ('e_mean', 'm'), ('e_max_paper', 'm'), ('e_mean_paper', 'm'),
              ('e_max_tcp_pose', 'm'), ('e_mean_tcp_pose', 'm'), ('s_mean', '-'),
              ('z_elb_mean', 'm'), ('chatter', '-'), ('jerk_rms', 'rad/s^3'),
              ('duration', 's'), ('completed', ''), ('finished', ''), ('t_tot', 's'),
              ('limit_violations', ''),
              ('command_limit_violations', ''), ('q_meas_violations', ''),
              ('qd_meas_violations', ''), ('t_solve_mean', 's'), ('t_solve_p99', 's'),
              ('t_solve_max', 's'), ('deadline_misses', ''), ('ticks', ''),
              ('recorder_lag_p50', 's'), ('recorder_lag_max', 's'), ('path_source', ''))


class Analysis(NamedTuple):
    """The result of :func:`analyze_bag`: metrics and the arrays the figures draw."""

    metrics: dict
    path: object                   #: the GeometricPath used
    t_tot: float                   #: nominal duration T_tot [s]
    log: Dict[str, np.ndarray]     #: the compute_metrics log (joint-state timeline)
    window: np.ndarray             #: (K,) mask of the motion ticks in ``log``
    tcp_pose: Optional[np.ndarray]  #: (M, 3) sim TCP of the segment [m], or None
    scaling_t: np.ndarray          #: times of the scaling messages [s] from the motion start
    scaling: np.ndarray            #: s of those messages
    limits: Dict[str, np.ndarray]  #: q, qd, qdd upper bounds (symmetric) for the figures


def find_topics(bag) -> Dict[str, str]:
    """Stream name -> topic of the bag (the one topic ending in each suffix of TOPICS).

    Raises:
        InputError: a required stream is missing, or a suffix matches several topics.
    """
    info = bag_topics(bag)
    found = {}
    for key, suffix in TOPICS.items():
        matches = sorted(t for t in info if t == suffix or t.endswith(suffix))
        if len(matches) > 1:
            raise InputError(f'bag {str(bag)!r}: topics {matches} all end in {suffix!r}')
        if matches and info[matches[0]].count > 0:
            found[key] = matches[0]
    missing = [TOPICS[k] for k in REQUIRED if k not in found]
    if missing:
        raise InputError(f'bag {str(bag)!r} holds no messages on {missing} '
                         f'(topics: {sorted(info)})')
    return found


def _read_streams(bag, topics: Dict[str, str]) -> Dict[str, list]:
    """One pass over the bag: stream name -> its messages in time order."""
    by_topic = {topic: key for key, topic in topics.items()}
    out: Dict[str, list] = {key: [] for key in topics}
    for m in read_bag(bag, topics=list(by_topic)):
        out[by_topic[m.topic]].append(m)
    return out


def status_records(messages) -> List[dict]:
    """diagnostic_msgs/DiagnosticArray status messages -> dicts (with ``t_ns``)."""
    out = []
    for m in messages:
        for st in m.msg.status:
            rec = {kv.key: kv.value for kv in st.values}
            rec['t_ns'] = m.t_ns
            out.append(rec)
    return out


def path_points(messages):
    """(points (N, 3) [m], relative stamps (N,) [s]) of the last nav_msgs/Path recorded."""
    msg = messages[-1].msg
    pts = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                    for p in msg.poses], dtype=float).reshape(-1, 3)
    st = np.array([p.header.stamp.sec * NS_PER_S + p.header.stamp.nanosec
                   for p in msg.poses], dtype=np.int64)
    return pts, (st - st[0]) / NS_PER_S if st.size else np.zeros(0)


def path_from_points(points: np.ndarray):
    """Return the geometric path through recorded poses: a straight line or a C^2 spline."""
    from predictive_ik.paths import SplinePath
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        raise InputError(f'the recorded path has {len(points)} poses, needs >= 2')
    keep = np.concatenate(([True], np.linalg.norm(np.diff(points, axis=0), axis=1)
                           > DUPLICATE_DISTANCE))
    return SplinePath(points[keep])


def resolve_path_arg(spec: str, t_tot: Optional[float]):
    """(geometric path, T_tot or None) of ``X1``, ``X2`` or ``file.yaml[:name]``."""
    from predictive_ik.paths import load_path_file, paper_path, PAPER_T_TOT
    if spec.upper() in PAPER_T_TOT and not Path(spec).exists():
        return paper_path(spec.upper()), t_tot
    file, _, name = spec.partition(':') if not Path(spec).exists() else (spec, '', '')
    specs = load_path_file(file)
    chosen = next((s for s in specs if s.name == name), None) if name else specs[0]
    if chosen is None:
        raise InputError(f'--path {spec!r}: no entry {name!r} in {file}')
    if t_tot is None and chosen.t_tot:
        t_tot = float(max(chosen.t_tot))
    return chosen.path, t_tot


def segments(sigma: np.ndarray) -> List[slice]:
    """Index ranges of the command stream in which sigma does not decrease."""
    cuts = np.flatnonzero(np.diff(sigma) < -SIGMA_RESET) + 1
    edges = np.concatenate(([0], cuts, [sigma.size]))
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def pick_segment(segs: Sequence[slice], sigma: np.ndarray, t_ns: np.ndarray, t_tot: float,
                 status: Sequence[dict]) -> slice:
    """Pick the segment of the path run (module doc)."""
    def count(seg, state):
        lo, hi = t_ns[seg.start], t_ns[seg.stop - 1]
        return sum(1 for r in status if r.get('state') == state and lo <= r['t_ns'] <= hi)

    if status:
        tracked = [s for s in segs if count(s, 'tracking') > count(s, 'approach')]
        if tracked:
            return tracked[-1]
    reached = [s for s in segs if sigma[s.stop - 1] >= t_tot - SIGMA_TOL]
    if reached:
        return reached[-1]
    moving = [s for s in segs if sigma[s.stop - 1] > 0.0]
    if not moving:
        raise InputError('the command stream never advances sigma: no motion in the bag')
    return moving[-1]


def _out_of_bounds(values: np.ndarray, bound: np.ndarray, lower=None) -> np.ndarray:
    from predictive_ik.evaluation import LIMIT_TOL
    lo = -bound if lower is None else lower
    v = np.nan_to_num(values, nan=0.0)
    return np.any((v > bound + LIMIT_TOL) | (v < lo - LIMIT_TOL), axis=1)


def _float(rec: dict, key: str) -> float:
    try:
        return float(rec[key])
    except (KeyError, ValueError):
        return float('nan')


def _status_timing(status: Sequence[dict], lo_ns: int, hi_ns: int) -> dict:
    """Step-time figures of the IK node's status over [lo_ns, hi_ns] (module doc)."""
    inside = [r for r in status if lo_ns <= r['t_ns'] <= hi_ns]
    if not inside:
        return {'t_solve_mean': None, 't_solve_p99': None, 't_solve_max': None,
                'deadline_misses': None}
    means = np.array([_float(r, 'solve_time_mean') for r in inside])
    maxima = np.array([_float(r, 'solve_time_max') for r in inside])
    before = [r for r in status if r['t_ns'] < lo_ns]
    misses0 = _float(before[-1], 'deadline_misses') if before else 0.0
    misses = _float(inside[-1], 'deadline_misses') - misses0
    return {'t_solve_mean': float(np.nanmean(means)),
            't_solve_p99': float(np.nanpercentile(maxima, 99.0)),
            't_solve_max': float(np.nanmax(maxima)),
            'deadline_misses': int(misses) if np.isfinite(misses) else None}


def analyze_bag(bag, path_spec: Optional[str] = None, t_tot: Optional[float] = None,
                config=None) -> Analysis:
    """Metrics of the run recorded in ``bag`` (module doc).

    Args:
        bag: bag directory.
        path_spec: ``X1``, ``X2`` or a path file (``file.yaml`` or ``file.yaml:name``); it
            overrides the recorded ``predictive_ik/path`` (which is used when None).
        t_tot: nominal duration T_tot [s]; default: the IK status's T_tot of the segment
            (differs from the path's for a path resumed after a stop), else from the recorded
            path's stamps or the path file.
        config: package configuration (limits, kinematics); ``load_config()`` when None.

    Raises:
        InputError: missing streams, no path, no T_tot, or no motion in the bag.
    """
    from predictive_ik.config import load_config
    from predictive_ik.evaluation import compute_metrics, motion_window
    from predictive_ik.paths import distance_to_path
    from predictive_ik.robot.kinematics import default_kinematics

    config = load_config() if config is None else config
    robot = config.robot
    t_tot_arg = t_tot
    topics = find_topics(bag)
    streams = _read_streams(bag, topics)
    js = joint_state_arrays(streams['joint_states'], robot.joints)
    cmd = trajectory_point_arrays(streams['command'])
    if cmd.positions.shape[1] != robot.n:
        raise InputError(f'joint commands have {cmd.positions.shape[1]} positions, the robot '
                         f'{robot.n} joints')
    sc = float64_arrays(streams['scaling']) if 'scaling' in topics else None
    tp = pose_arrays(streams['tcp_pose']) if 'tcp_pose' in topics else None
    status = status_records(streams['status']) if 'status' in topics else []

    if path_spec is not None:
        path, t_tot = resolve_path_arg(path_spec, t_tot)
        source = f'--path {path_spec}'
    elif 'path' in topics:
        pts, rel = path_points(streams['path'])
        path = path_from_points(pts)
        if t_tot is None and rel.size and rel[-1] > 0.0:
            t_tot = float(rel[-1])
        source = f'{topics["path"]} ({len(pts)} poses)'
    else:
        raise InputError(f'bag {str(bag)!r} has no {TOPICS["path"]}: pass --path X1|X2|file')
    if t_tot is None:
        totals = [_float(r, 't_tot') for r in status if r.get('state') == 'tracking']
        t_tot = totals[-1] if totals and totals[-1] > 0.0 else None
    if t_tot is None or not t_tot > 0.0:
        raise InputError(f'T_tot unknown for bag {str(bag)!r}: pass --t-tot')

    sigma = cmd.time_from_start
    seg = pick_segment(segments(sigma), sigma, cmd.t_ns, t_tot, status)
    lo_ns = int(cmd.t_ns[seg.start])
    hi_ns = int(cmd.t_ns[seg.stop]) if seg.stop < sigma.size else int(max(
        cmd.t_ns[-1], js.t_ns[-1]))
    # a path resumed after a stop runs its remaining part with its own T_tot (the status's)
    path_t_tot = float(t_tot)
    seg_totals = [_float(r, 't_tot') for r in status
                  if r.get('state') == 'tracking' and lo_ns <= r['t_ns'] <= hi_ns]
    if t_tot_arg is None and seg_totals and seg_totals[-1] > 0.0:
        t_tot = seg_totals[-1]
    jsel = np.flatnonzero((js.t_ns >= lo_ns) & (js.t_ns <= hi_ns))
    if jsel.size == 0:
        raise InputError('no joint state was recorded during the motion')
    c = np.searchsorted(cmd.t_ns, js.t_ns[jsel], side='right') - 1
    c = np.clip(c, seg.start, seg.stop - 1)
    q_meas = js.position[jsel]
    kin = default_kinematics(config)
    tcp = np.array([kin.tcp(q) for q in q_meas])
    elbow_z = np.array([kin.elbow(q)[2] for q in q_meas])
    if sc is not None and sc.data.size:
        ks = np.clip(np.searchsorted(sc.t_ns, js.t_ns[jsel], side='right') - 1, 0, None)
        s = sc.data[ks]
    else:
        s = np.full(jsel.size, np.nan)
    # time axis: the sim's header stamps (exact); receive times only when there are none
    js_time = js.stamp if np.all(js.stamp > 0.0) else js.t_ns / NS_PER_S
    log = {'t': js_time[jsel] - js_time[jsel[0]], 'q': cmd.positions[c],
           'qd': np.nan_to_num(cmd.velocities[c]), 'qdd': np.nan_to_num(cmd.accelerations[c]),
           's': s, 'sigma': sigma[c], 'tcp': tcp, 'elbow_z': elbow_z,
           'solve_time': np.zeros(jsel.size), 'q_meas': q_meas,
           'qd_meas': js.velocity[jsel], 'tau': js.effort[jsel]}
    lower = np.stack([robot.q_min, -robot.qd_max, -robot.qdd_max])
    upper = np.stack([robot.q_max, robot.qd_max, robot.qdd_max])
    metrics = compute_metrics(log, path, t_tot, lower, upper, config.ik.period)
    metrics.update(_status_timing(status, lo_ns, hi_ns))
    win = motion_window(log['sigma'], t_tot)
    stamp_win = js.stamp[jsel][win]
    lag = (js.t_ns / NS_PER_S - js.stamp) if np.all(js.stamp > 0.0) else np.zeros(1)

    tcp_seg = None
    metrics['e_max_tcp_pose'] = metrics['e_mean_tcp_pose'] = None
    if tp is not None:
        # by header stamp: the same clock as the joint states' (receive times lag unequally)
        inside = (tp.stamp >= stamp_win[0]) & (tp.stamp <= stamp_win[-1])
        seg_stamps = js.stamp[jsel]
        tcp_seg = tp.position[(tp.stamp >= seg_stamps[0]) & (tp.stamp <= seg_stamps[-1])]
        if inside.any():
            e_tp = distance_to_path(path, tp.position[inside])
            metrics['e_max_tcp_pose'] = float(np.max(e_tp))
            metrics['e_mean_tcp_pose'] = float(np.mean(e_tp))
    cmd3 = np.concatenate([cmd.positions, np.nan_to_num(cmd.velocities),
                           np.nan_to_num(cmd.accelerations)], axis=1)
    metrics['command_limit_violations'] = int(np.count_nonzero(_out_of_bounds(
        cmd3, upper.reshape(-1), lower.reshape(-1))))
    metrics['q_meas_violations'] = int(np.count_nonzero(_out_of_bounds(
        js.position, robot.q_max, robot.q_min)))
    metrics['qd_meas_violations'] = int(np.count_nonzero(_out_of_bounds(
        js.velocity, robot.qd_max)))
    metrics.update(t_tot=float(t_tot), path_t_tot=path_t_tot, path_source=source, bag=str(bag),
                   motion_start=lo_ns / NS_PER_S, motion_ticks=int(np.count_nonzero(win)),
                   joint_states=int(js.t_ns.size), commands=int(cmd.t_ns.size),
                   segments=len(segments(sigma)),
                   recorder_lag_p50=float(np.median(lag)), recorder_lag_max=float(np.max(lag)))
    if sc is not None:
        keep = (sc.t_ns >= lo_ns) & (sc.t_ns <= hi_ns)
        s_t, s_v = (sc.t_ns[keep] - lo_ns) / NS_PER_S, sc.data[keep]
    else:
        s_t, s_v = np.zeros(0), np.zeros(0)
    limits = {'q': robot.q_max, 'qd': robot.qd_max, 'qdd': robot.qdd_max}
    return Analysis(metrics, path, float(t_tot), log, win, tcp_seg, s_t, s_v, limits)


def format_table(metrics: dict) -> str:
    """Format the metrics as a two-column text table."""
    lines = [f'{"metric":<26} value']
    for key, unit in TABLE_ROWS:
        value = metrics.get(key)
        if isinstance(value, float):
            text = f'{value:.4g}'
        else:
            text = 'n/a' if value is None else str(value)
        lines.append(f'{key:<26} {text}{" " + unit if unit and value is not None else ""}')
    return '\n'.join(lines)


def _plane(pts: np.ndarray):
    a, b = sorted(np.argsort(np.ptp(pts, axis=0))[-2:])
    return int(a), int(b)


def write_figures(analysis: Analysis, out_dir) -> List[Path]:
    """path.png, joints.png, scaling.png (module doc) in ``out_dir``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from predictive_ik.paths import Trajectory

    out_dir = Path(out_dir)
    log, win = analysis.log, analysis.window
    desired = Trajectory(analysis.path, analysis.t_tot).x(
        np.linspace(0.0, analysis.t_tot, PATH_SAMPLES))
    a, b = _plane(desired)
    axis = 'xyz'
    fig, ax = plt.subplots(figsize=(6.0, 5.0))
    ax.plot(desired[:, a], desired[:, b], 'k:', lw=1.5, label='desired path')
    ax.plot(log['tcp'][win, a], log['tcp'][win, b], 'r--', lw=1.0,
            label='measured TCP (kinematics of q)')
    if analysis.tcp_pose is not None and len(analysis.tcp_pose):
        ax.plot(analysis.tcp_pose[:, a], analysis.tcp_pose[:, b], '.', ms=2, color='tab:blue',
                label='sim TCP pose (whole segment)')
    ax.set_xlabel(f'{axis[a]} [m]')
    ax.set_ylabel(f'{axis[b]} [m]')
    ax.set_aspect('equal', adjustable='datalim')
    m = analysis.metrics
    ax.set_title(f'T_tot = {analysis.t_tot:g} s: e_max = {m["e_max"]:.3g} m, '
                 f's_mean = {m["s_mean"]:.3g}', fontsize=9)
    ax.legend(fontsize=7, loc='lower left')
    files = [out_dir / 'path.png']
    fig.tight_layout()
    fig.savefig(files[-1], dpi=DPI)
    plt.close(fig)

    quantities = (('q_meas', 'q measured [rad]', 'q'), ('qd_meas', 'qd measured [rad/s]', 'qd'),
                  ('qdd', 'qdd command [rad/s^2]', 'qdd'))
    n = log['q'].shape[1]
    fig, axes = plt.subplots(n, 3, figsize=(9.6, 1.2 * n), sharex=True, squeeze=False)
    for col, (key, label, lim) in enumerate(quantities):
        for j in range(n):
            ax = axes[j, col]
            ax.plot(log['t'], log[key][:, j], 'k-', lw=0.8)
            bound = analysis.limits[lim][j]
            ax.axhline(bound, color='tab:blue', ls='--', lw=0.8)
            ax.axhline(-bound, color='tab:blue', ls='--', lw=0.8)
            ax.tick_params(labelsize=6)
            if col == 0:
                ax.set_ylabel(f'joint {j + 1}', fontsize=7)
            if j == 0:
                ax.set_title(label, fontsize=8)
        axes[-1, col].set_xlabel('t [s] from the motion start', fontsize=7)
    files.append(out_dir / 'joints.png')
    fig.tight_layout()
    fig.savefig(files[-1], dpi=DPI)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.0, 3.0))
    ax.plot(analysis.scaling_t, analysis.scaling, 'r-', lw=1.0, label='s')
    if win.any():
        ax.axvspan(log['t'][win][0], log['t'][win][-1], color='0.9', label='sigma < T_tot')
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel('t [s] from the motion start')
    ax.set_ylabel('scaling s [-]')
    ax.legend(fontsize=7)
    files.append(out_dir / 'scaling.png')
    fig.tight_layout()
    fig.savefig(files[-1], dpi=DPI)
    plt.close(fig)
    return files


def write_outputs(analysis: Analysis, out_dir, figures: bool = True) -> List[Path]:
    """metrics.json (and the figures) in ``out_dir`` (created); returns the files."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [out_dir / 'metrics.json']
    files[0].write_text(json.dumps(analysis.metrics, indent=2), encoding='utf-8')
    if figures:
        files += write_figures(analysis, out_dir)
    return files


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of ``analyze``."""
    p = argparse.ArgumentParser(prog='analyze', description=__doc__.split('\n')[0])
    p.add_argument('bag', help='bag directory (mcap or sqlite3)')
    p.add_argument('--out', default=None, help='output folder (default: BAG_analysis)')
    p.add_argument('--path', default=None, metavar='X1|X2|file.yaml[:name]',
                   help='the desired path (default: the recorded predictive_ik/path)')
    p.add_argument('--t-tot', type=float, default=None, metavar='T',
                   help='nominal duration T_tot [s] (default: recorded)')
    p.add_argument('--no-figures', action='store_true', help='metrics.json only')
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``analyze``; 0 ok, 2 bad input."""
    args = build_parser().parse_args(argv)
    out = Path(args.out) if args.out else Path(str(Path(args.bag)) + '_analysis')
    try:
        analysis = analyze_bag(args.bag, args.path, args.t_tot)
        files = write_outputs(analysis, out, figures=not args.no_figures)
    except (PredictiveIKError, OSError) as exc:
        print(f'analyze: error: {exc}', file=sys.stderr)
        return 2
    print(format_table(analysis.metrics))
    print('wrote ' + ', '.join(str(f) for f in files))
    return 0


if __name__ == '__main__':
    sys.exit(main())
