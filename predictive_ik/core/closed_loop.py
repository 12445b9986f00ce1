"""Closed-loop run at period T with an ideal plant: the joints follow the reference exactly."""
from dataclasses import dataclass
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

    def as_dict(self) -> dict:
        """Arrays by name (for np.savez)."""
        return {k: getattr(self, k) for k in (
            't', 'q', 'qd', 'qdd', 's', 'sigma', 'tcp', 'tcp_des', 'elbow_z', 'solve_time',
            'ok', 'braking')}


def default_t_max(t_tot: float) -> float:
    """Time allowed for a run: a scaled trajectory may take about 10 T_tot (s_mean ~ 0.1)."""
    return 12.0 * t_tot + 1.0


def run_closed_loop(controller, trajectory, q0, t_max=None, qd0=None, settle=0.05) -> RunLog:
    """Run controller on trajectory from rest at q0 until done (+ settle [s]) or t_max [s].

    The garbage collector is off during the run so that its pauses stay off the 1 ms path.
    """
    T = controller.T
    t_max = default_t_max(trajectory.duration) if t_max is None else t_max
    k_max = int(round(t_max / T))
    n = controller.n
    kin = controller.kin
    log = {name: np.zeros((k_max, n)) for name in ('q', 'qd', 'qdd')}
    s, sigma, solve_time, ez = (np.zeros(k_max) for _ in range(4))
    tcp, tcp_des = np.zeros((k_max, 3)), np.zeros((k_max, 3))
    ok, braking = np.zeros(k_max, dtype=bool), np.zeros(k_max, dtype=bool)
    status = []
    controller.start(trajectory, q0, qd0)
    xd_buf, sig_buf = np.zeros((1, 3)), np.zeros(1)
    k_end, settle_ticks = k_max, int(round(settle / T))
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        done_at = None
        for k in range(k_max):
            t0 = time.perf_counter()
            cmd = controller.step()
            solve_time[k] = time.perf_counter() - t0
            log['q'][k], log['qd'][k], log['qdd'][k] = cmd.q, cmd.qd, cmd.qdd
            s[k], sigma[k], ok[k], braking[k] = cmd.s, cmd.sigma, cmd.ok, cmd.braking
            status.append(cmd.status)
            kin.evaluate(cmd.q[None, :])
            tcp[k] = kin.x[0]
            ez[k] = kin.xe[0, 2]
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
                  ok=ok[cut], braking=braking[cut], status=status[:k_end])
