"""Closed-loop run at period T: the IK, then a plant (ideal by default, or e.g. MuJoCo)."""
from dataclasses import dataclass, field
import gc
import time

import numpy as np


@dataclass
class RunLog:
    """Per-tick arrays of a run (SI units); row k is the state after tick k."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    s: np.ndarray
    sigma: np.ndarray
    tcp: np.ndarray
    tcp_des: np.ndarray
    elbow_z: np.ndarray
    solve_time: np.ndarray
    ok: np.ndarray
    braking: np.ndarray
    status: list
    extras: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Return the arrays by name (for np.savez), the extras included."""
        out = {k: getattr(self, k) for k in (
            't', 'q', 'qd', 'qdd', 's', 'sigma', 'tcp', 'tcp_des', 'elbow_z', 'solve_time',
            'ok', 'braking')}
        out.update(self.extras)
        return out


def default_t_max(t_tot: float) -> float:
    """Time allowed for a run [s]: 20 T_tot + 2, a timing law scaled to s_mean 0.05, settled.

    A timing law scaled to s_mean takes T_tot / s_mean; Table I's fastest rows have s_mean 0.08
    in the paper, and 12 T_tot + 1 cut a run of s_mean 0.071 that came to rest after 7 s.
    """
    return 20.0 * t_tot + 2.0


class IdealPlant:
    """The joints follow the reference exactly (the paper's Table I): measured = commanded."""

    def __init__(self, kin):
        """Keep the kinematics used to place the TCP and the elbow of the reference."""
        self.kin = kin

    def step(self, q, qd, qdd) -> None:
        """Take the reference of the next tick as the joint state [rad, rad/s, rad/s^2]."""
        self.kin.evaluate(q[None, :])

    def tcp_position(self, out) -> np.ndarray:
        """Write the TCP position of the last state [m] into out (as MujocoPlant does)."""
        out[:] = self.kin.x[0]
        return out

    def elbow_position(self, out) -> np.ndarray:
        """Write the secondary-frame position of the last state [m] into out."""
        out[:] = self.kin.xe[0]
        return out


def run_closed_loop(controller, trajectory, q0, t_max=None, qd0=None, settle=0.05, plant=None,
                    measured_feedback=False, extras=None, paced=False) -> RunLog:
    """Run controller on trajectory from rest at q0 until done (+ settle [s]) or t_max [s].

    Each tick: ``cmd = controller.step()`` (with ``measured_tcp`` from the plant when
    ``measured_feedback``), then ``plant.step(cmd.q, cmd.qd, cmd.qdd)``; the TCP and elbow come
    from the plant (default :class:`IdealPlant`; e.g. ``predictive_ik.sim.MujocoPlant``).
    ``extras`` maps names to callables whose
    (n,) value is logged every tick after the plant step (e.g. measured joint states); they are
    returned in ``RunLog.extras``. The garbage collector is off during the run, so that its
    pauses stay off the 1 ms path, and the controller is warmed up first (its kernels
    compiled), so that the first tick's solve time is a tick's. ``paced``: each tick starts a
    period T after the last one (a late tick starts at once), as in the 1 kHz loop; unpaced,
    the run is as fast as it computes (a busy real-time process is then throttled by the
    kernel, ``sched_rt_runtime_us``: 50 ms in every second, measured as 50 ms ticks).
    """
    T = controller.T
    t_max = default_t_max(trajectory.duration) if t_max is None else t_max
    k_max = int(round(t_max / T))
    n = controller.n
    plant = IdealPlant(controller.kin) if plant is None else plant
    extras = extras or {}
    log = {name: np.zeros((k_max, n)) for name in ('q', 'qd', 'qdd', *extras)}
    s, sigma, solve_time, ez = (np.zeros(k_max) for _ in range(4))
    tcp, tcp_des = np.zeros((k_max, 3)), np.zeros((k_max, 3))
    ok, braking = np.zeros(k_max, dtype=bool), np.zeros(k_max, dtype=bool)
    status = []
    controller.warm_up(q0)            # compile / load the kernels before the timed ticks
    controller.start(trajectory, q0, qd0)
    xd_buf, sig_buf, meas, elbow = np.zeros((1, 3)), np.zeros(1), np.zeros(3), np.zeros(3)
    k_end, settle_ticks = k_max, int(round(settle / T))
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        done_at = None
        next_start = time.perf_counter()
        for k in range(k_max):
            if paced:
                wait = next_start - time.perf_counter()
                if wait > 0.0:
                    time.sleep(wait)
            t0 = time.perf_counter()
            next_start = max(next_start + T, t0)
            if measured_feedback:
                plant.tcp_position(out=meas)
                cmd = controller.step(measured_tcp=meas)
            else:
                cmd = controller.step()
            solve_time[k] = time.perf_counter() - t0
            plant.step(cmd.q, cmd.qd, cmd.qdd)
            log['q'][k], log['qd'][k], log['qdd'][k] = cmd.q, cmd.qd, cmd.qdd
            for name, value in extras.items():
                log[name][k] = value()
            s[k], sigma[k], ok[k], braking[k] = cmd.s, cmd.sigma, cmd.ok, cmd.braking
            status.append(cmd.status)
            plant.tcp_position(out=tcp[k])
            plant.elbow_position(out=elbow)
            ez[k] = elbow[2]
            sig_buf[0] = cmd.sigma
            trajectory.evaluate(sig_buf, tcp_des[k:k + 1], xd_buf)
            if done_at is None and controller.done:
                done_at = k
            if done_at is not None and k - done_at >= settle_ticks:
                k_end = k + 1
                break
    finally:
        if gc_was_enabled:
            gc.enable()
    cut = slice(0, k_end)
    return RunLog(t=T * np.arange(1, k_end + 1), q=log['q'][cut], qd=log['qd'][cut],
                  qdd=log['qdd'][cut], s=s[cut], sigma=sigma[cut], tcp=tcp[cut],
                  tcp_des=tcp_des[cut], elbow_z=ez[cut], solve_time=solve_time[cut],
                  ok=ok[cut], braking=braking[cut], status=status[:k_end],
                  extras={name: log[name][cut] for name in extras})
