"""Figures in the style of the paper's Figs. 2-4, plus the scaling factor over time (PNG, Agg).

* ``fig2_<path>_T<T>_<plant>.png``: desired path (dotted black), local (dash-dotted blue) and
  predictive p = 3 (dashed red) executed TCP, y-z plane for X1, x-z for X2 (else the plane of
  the two widest extents), with a zoomed inset around the worst deviation;
* ``fig3_X1_T2_<plant>.png``: q, qd, qdd (and the torque on the MuJoCo plant) of joints 1-8,
  p = 3 (black) vs local (grey) vs limits (dashed blue);
* ``fig4_X1_T2_<plant>.png``: qdd of p = 3, r = 3 vs local vs bounds (when that method ran);
* ``scaling_<path>_T<T>_<plant>.png``: s(t) of every method that ran.

Each figure uses the lowest seed available (0 = nominal); a missing method is left out and a
figure without any of its methods is skipped.
"""
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from predictive_ik.config import load_config  # noqa: E402
from predictive_ik.evaluation.experiment import resolve_path, RunSpec  # noqa: E402
from predictive_ik.evaluation.paper import TABLE2_CASES  # noqa: E402
from predictive_ik.paths import distance_to_path, Trajectory  # noqa: E402

#: Resolution of the saved figures [dots per inch] (keeps the PNGs well below 300 kB).
DPI = 90
#: Resolution of the joint-signal grids (Figs. 3-4), which hold many dense curves [dpi].
GRID_DPI = 72
#: Samples of the desired path drawn [-].
PATH_SAMPLES = 2000
#: Half-width of the zoomed inset: this many times the worst deviation, at least MIN_ZOOM [m].
ZOOM_FACTOR = 2.0
MIN_ZOOM = 5e-3
#: Joints drawn in Figs. 3-4 (the paper omits the ninth, which does not move the TCP).
N_JOINTS_DRAWN = 8
#: Plane axes per path name (x = 0, y = 1, z = 2): X1 lies in x = 0.35 m, X2 in y = 0.1 m.
PLANES = {'X1': (1, 2), 'X2': (0, 2)}
_AXIS = 'xyz'
_STYLE = {'local': dict(color='tab:blue', ls='-.', lw=1.2, label='local'),
          'predictive-p3': dict(color='tab:red', ls='--', lw=1.2, label='predictive p = 3'),
          'predictive-p5': dict(color='tab:green', ls=':', lw=1.2, label='predictive p = 5'),
          'predictive-p3-r3': dict(color='tab:purple', ls='-', lw=1.0,
                                   label='predictive p = 3, r = 3')}
FIG3_CASE = ('X1', 2.0)


def _pick(records: Sequence[dict], path: str, t_tot: float, method: str,
          plant: str) -> Optional[dict]:
    """Pick the record with the lowest seed for a case, or None."""
    rs = [r for r in records if not r.get('error') and r.get('file') and r['path'] == path
          and abs(float(r['t_tot']) - t_tot) < 1e-9 and r['method'] == method
          and r['plant'] == plant]
    return min(rs, key=lambda r: r['seed']) if rs else None


def _load(out_dir: Path, rec: dict) -> Dict[str, np.ndarray]:
    with np.load(out_dir / rec['file']) as z:
        return {k: z[k] for k in z.files}


def _spec_of(rec: dict) -> RunSpec:
    return RunSpec(rec['path'], float(rec['t_tot']), rec['method'], int(rec['seed']),
                   rec['plant'], path_file=rec.get('path_file'))


def _plane(name: str, pts: np.ndarray) -> Tuple[int, int]:
    if name in PLANES:
        return PLANES[name]
    ext = np.ptp(pts, axis=0)
    a, b = sorted(np.argsort(ext)[-2:])
    return int(a), int(b)


def fig2(records: Sequence[dict], out_dir: Path, path: str, t_tot: float,
         plant: str) -> Optional[Path]:
    """Fig. 2-style path plot with a zoomed inset on the worst deviation."""
    runs = {m: _pick(records, path, t_tot, m, plant) for m in ('local', 'predictive-p3')}
    runs = {m: r for m, r in runs.items() if r is not None}
    if not runs:
        return None
    first = next(iter(runs.values()))
    case = resolve_path(_spec_of(first))
    traj = Trajectory(case.path, t_tot)
    desired = traj.x(np.linspace(0.0, t_tot, PATH_SAMPLES))
    a, b = _plane(path, desired)
    fig, ax = plt.subplots(figsize=(6.0, 5.0))
    ax.plot(desired[:, a], desired[:, b], 'k:', lw=1.5, label='desired')
    worst, worst_e = None, -1.0
    for m, rec in runs.items():
        tcp = _load(out_dir, rec)['tcp']
        ax.plot(tcp[:, a], tcp[:, b], **_STYLE[m])
        e = distance_to_path(case.path, tcp)
        k = int(np.argmax(e))
        if e[k] > worst_e:
            worst, worst_e = tcp[k], float(e[k])
    ax.set_xlabel(f'{_AXIS[a]} [m]')
    ax.set_ylabel(f'{_AXIS[b]} [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_title(f'Path {path}, T_tot = {t_tot:g} s ({plant} plant, seed {first["seed"]})')
    ax.legend(loc='lower left', fontsize=8)
    if worst is not None:
        half = max(MIN_ZOOM, ZOOM_FACTOR * worst_e)
        ins = ax.inset_axes([0.62, 0.62, 0.36, 0.36])
        ins.plot(desired[:, a], desired[:, b], 'k:', lw=1.5)
        for m, rec in runs.items():
            tcp = _load(out_dir, rec)['tcp']
            ins.plot(tcp[:, a], tcp[:, b], **{k: v for k, v in _STYLE[m].items()
                                              if k != 'label'})
        ins.set_xlim(worst[a] - half, worst[a] + half)
        ins.set_ylim(worst[b] - half, worst[b] + half)
        ins.text(0.03, 0.92, f'worst e = {worst_e:.2e} m', fontsize=6,
                 transform=ins.transAxes)
        ins.tick_params(labelsize=6)
        ax.indicate_inset_zoom(ins, edgecolor='0.5')
    out = out_dir / f'fig2_{path}_T{t_tot:g}_{plant}.png'
    fig.tight_layout()
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out


def _joint_grid(runs: Dict[str, Dict[str, np.ndarray]], quantities, limits, title: str,
                out: Path, styles, wrap: int = 1) -> Path:
    """Grid of signals vs time with +-limit lines: one panel per (joint, quantity).

    With one quantity, ``wrap`` > 1 spreads the joints over that many columns.
    """
    nj = N_JOINTS_DRAWN
    nq = len(quantities)
    wrap = wrap if nq == 1 else 1
    rows = -(-nj // wrap)
    ncols = nq * wrap
    fig, axes = plt.subplots(rows, ncols, figsize=(3.2 * ncols, 1.3 * rows + 0.6),
                             sharex=True, squeeze=False)
    for col, (key, label) in enumerate(quantities):
        for j in range(nj):
            r, c = (j % rows, col + nq * (j // rows))
            ax = axes[r, c]
            for m, log in runs.items():
                if key in log:
                    ax.plot(log['t'], log[key][:, j], **styles[m])
            lim = limits.get(key)
            if lim is not None:
                ax.axhline(lim[j], color='tab:blue', ls='--', lw=0.8)
                ax.axhline(-lim[j], color='tab:blue', ls='--', lw=0.8)
            ax.tick_params(labelsize=6)
            ax.set_ylabel(f'joint {j + 1}', fontsize=7)
            if r == 0:
                ax.set_title(label, fontsize=8)
            if r == rows - 1:
                ax.set_xlabel('t [s]', fontsize=7)
    axes[0, 0].legend(fontsize=6, loc='lower left')
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(out, dpi=GRID_DPI)
    plt.close(fig)
    return out


_GREY = dict(color='0.55', ls='-.', lw=0.9, label='local')


def _limits(config, tau_max=None) -> dict:
    lim = {'q': config.robot.q_max, 'qd': config.robot.qd_max, 'qdd': config.robot.qdd_max,
           'q_meas': config.robot.q_max, 'qd_meas': config.robot.qd_max}
    if tau_max is not None:
        lim['tau'] = tau_max
    return lim


def fig3(records: Sequence[dict], out_dir: Path, plant: str, config) -> Optional[Path]:
    """Fig. 3-style joint signals, X1 T_tot = 2 s, p = 3 (black) vs local (grey)."""
    path, t_tot = FIG3_CASE
    recs = {m: _pick(records, path, t_tot, m, plant) for m in ('predictive-p3', 'local')}
    runs = {m: _load(out_dir, r) for m, r in recs.items() if r is not None}
    if not runs:
        return None
    styles = {'predictive-p3': dict(color='k', ls='-', lw=0.9, label='predictive p = 3'),
              'local': _GREY}
    if plant == 'mujoco':
        quantities = [('q_meas', 'q [rad]'), ('qd_meas', 'qd [rad/s]'),
                      ('qdd', 'qdd ref [rad/s^2]'), ('tau', 'torque [N m]')]
    else:
        quantities = [('q', 'q [rad]'), ('qd', 'qd [rad/s]'), ('qdd', 'qdd [rad/s^2]')]
    tau_max = next((log['tau_max'] for log in runs.values() if 'tau_max' in log), None)
    return _joint_grid(runs, quantities, _limits(config, tau_max),
                       f'Path {path}, T_tot = {t_tot:g} s ({plant} plant)',
                       out_dir / f'fig3_{path}_T{t_tot:g}_{plant}.png', styles)


def fig4(records: Sequence[dict], out_dir: Path, plant: str, config) -> Optional[Path]:
    """Fig. 4-style accelerations, r = 3 p = 3 (black) vs local (grey)."""
    path, t_tot = FIG3_CASE
    r3 = _pick(records, path, t_tot, 'predictive-p3-r3', plant)
    if r3 is None:
        return None
    runs = {'predictive-p3-r3': _load(out_dir, r3)}
    loc = _pick(records, path, t_tot, 'local', plant)
    if loc is not None:
        runs['local'] = _load(out_dir, loc)
    styles = {'predictive-p3-r3': dict(color='k', ls='-', lw=0.9,
                                       label='predictive p = 3, r = 3'), 'local': _GREY}
    return _joint_grid(runs, [('qdd', 'qdd [rad/s^2]')], _limits(config),
                       f'Path {path}, T_tot = {t_tot:g} s, r = 3 ({plant} plant)',
                       out_dir / f'fig4_{path}_T{t_tot:g}_{plant}.png', styles, wrap=2)


def fig_scaling(records: Sequence[dict], out_dir: Path, path: str, t_tot: float,
                plant: str) -> Optional[Path]:
    """s(t) of every method that ran on a case (lowest seed)."""
    recs = {m: _pick(records, path, t_tot, m, plant) for m in _STYLE}
    recs = {m: r for m, r in recs.items() if r is not None}
    if not recs:
        return None
    fig, ax = plt.subplots(figsize=(6.0, 3.0))
    for m, rec in recs.items():
        log = _load(out_dir, rec)
        ax.plot(log['t'], log['s'], **_STYLE[m])
    ax.set_xlabel('t [s]')
    ax.set_ylabel('scaling s [-]')
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(f'Path {path}, T_tot = {t_tot:g} s ({plant} plant)', fontsize=9)
    ax.legend(fontsize=7)
    out = out_dir / f'scaling_{path}_T{t_tot:g}_{plant}.png'
    fig.tight_layout()
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out


def make_figures(records: Sequence[dict], out_dir, config=None) -> List[Path]:
    """All figures that the runs in ``records`` allow; returns the files written."""
    out_dir = Path(out_dir)
    config = load_config() if config is None else config
    written: List[Optional[Path]] = []
    plants = sorted({r['plant'] for r in records if not r.get('error')})
    others = sorted({(r['path'], float(r['t_tot'])) for r in records
                     if r['path'] not in PLANES})
    for plant in plants:
        for path, t_tot in list(TABLE2_CASES.values()) + others:
            written.append(fig2(records, out_dir, path, t_tot, plant))
            written.append(fig_scaling(records, out_dir, path, t_tot, plant))
        written.append(fig3(records, out_dir, plant, config))
        written.append(fig4(records, out_dir, plant, config))
    return [w for w in written if w is not None]
