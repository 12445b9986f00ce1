"""``send_path``: publish X1, X2 or a path-file entry as a nav_msgs/Path, latched.

The path is sampled densely: at most ``spacing`` [m] of arc length and at most ``max_dt`` [s]
of nominal time between consecutive poses (the union of both grids). Pose i is stamped
``t0 + sigma_i`` where ``t0`` is the publication time and ``sigma_i`` solves
``eta(sigma_i) = ell_i / L`` for the timing law (27) of duration T_tot, so the first pose has
the stamp of the Path header and ``stamp_last - stamp_first = T_tot`` exactly (stamps are whole
nanoseconds, strictly increasing). Orientations are identity (3-D position task).

Delivery to a late joiner: the message goes on ``predictive_ik/path`` (relative: remappable),
RELIABLE + TRANSIENT_LOCAL, published once at start and again whenever the number of matched
subscriptions grows (checked every ``MATCH_POLL`` s). The IK node subscribes VOLATILE (so that
default-QoS publishers match it), and a volatile subscription gets no history from a latched
publisher: the re-publication on match is what reaches an IK node started after
``send_path``. Transient-local subscribers (a recorder) also get the kept message. The IK node
ignores a Path identical to one it has already run, so a second copy is harmless.
"""
import argparse
import math
from pathlib import Path as FilePath
from typing import NamedTuple, Optional, Sequence

from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node

from predictive_ik.errors import InputError
from predictive_ik.paths import load_path_file, paper_path, PAPER_T_TOT, TimingLaw
from predictive_ik.ros.conversions import NS_PER_S, points_to_path
from predictive_ik.ros.runner import parse_cli, qos_profile, run
from predictive_ik.ros.topics import PATH

NODE_NAME = 'send_path'
#: Largest arc length between two poses [m] (5 mm: below the paper's path errors' scale).
SPACING = 0.005
#: Largest nominal time between two poses [s] (10 IK periods).
MAX_DT = 0.01
#: Newton steps refining sigma(ell) after the table look-up (quadratic convergence).
NEWTON_STEPS = 4
#: Samples of the inversion table of eta over [0, T_tot].
INVERSION_SAMPLES = 4097
#: Latched Path: one message kept for late subscribers.
PATH_DEPTH = 1
#: Period of the matched-subscription check [s].
MATCH_POLL = 0.05
FRAME_ID = 'world'


class SampledPath(NamedTuple):
    """Poses of a path along its timing law."""

    points: np.ndarray  #: positions [m], (N, 3)
    t_ns: np.ndarray    #: nominal times sigma_i [ns] from the first pose, (N,), int64
    t_tot: float        #: T_tot [s]


def sigma_of_fraction(law: TimingLaw, fraction: np.ndarray) -> np.ndarray:
    """Invert the timing law: sigma [s] with ``eta(sigma) = fraction`` (fraction in [0, 1]).

    Table look-up on a uniform sigma grid, then Newton steps ``sigma -= (eta - f) / eta'``
    where eta' > 0 (inside (0, T)); the ends map exactly to 0 and T.
    """
    T = law.t_tot
    grid = np.linspace(0.0, T, INVERSION_SAMPLES)
    sigma = np.interp(fraction, law.eta(grid), grid)
    for _ in range(NEWTON_STEPS):
        deta = law.deta(sigma)
        ok = deta > 0.0
        sigma[ok] -= (law.eta(sigma[ok]) - fraction[ok]) / deta[ok]
        np.clip(sigma, 0.0, T, out=sigma)
    sigma[fraction <= 0.0] = 0.0
    sigma[fraction >= 1.0] = T
    return sigma


def sample_path(path, t_tot: float, spacing: float = SPACING,
                max_dt: float = MAX_DT) -> SampledPath:
    """Sample a geometric path along the timing law (27) of duration ``t_tot`` [s].

    Args:
        path: a ``predictive_ik.paths.GeometricPath`` (``length``, ``points(ells)``).
        t_tot: nominal duration T_tot [s] > 0.
        spacing: largest arc length between poses [m] > 0.
        max_dt: largest nominal time between poses [s] > 0.
    """
    for name, value in (('t_tot', t_tot), ('spacing', spacing), ('max_dt', max_dt)):
        if not (np.isfinite(value) and value > 0.0):
            raise InputError(f'{name} must be > 0, got {value!r}')
    length = float(path.length)
    law = TimingLaw(t_tot)
    n_ell = max(2, math.ceil(length / spacing) + 1)
    sigma_ell = sigma_of_fraction(law, np.linspace(0.0, 1.0, n_ell))
    n_t = max(2, math.ceil(t_tot / max_dt) + 1)
    sigma_t = np.linspace(0.0, t_tot, n_t)
    t_ns = np.unique(np.round(np.concatenate([sigma_ell, sigma_t]) * NS_PER_S).astype(np.int64))
    ells = length * law.eta(t_ns / NS_PER_S)
    return SampledPath(path.points(ells), t_ns, float(t_tot))


def path_message(sampled: SampledPath, frame_id: str = FRAME_ID, stamp_ns: int = 0) -> Path:
    """Build the nav_msgs/Path of a sampled path; pose i stamped ``stamp_ns + t_ns[i]``."""
    msg = points_to_path(sampled.points, np.zeros(len(sampled.t_ns)), frame_id, stamp_ns)
    for pose, dt in zip(msg.poses, sampled.t_ns):
        total = stamp_ns + int(dt)
        pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(total, NS_PER_S)
    return msg


class SendPathNode(Node):
    """Publishes one latched Path, again on each new match; ``done`` after ``linger`` [s].

    ``linger`` 0 keeps running until shut down. ``publications`` counts the messages sent.
    """

    def __init__(self, sampled: SampledPath, frame_id: str = FRAME_ID, linger: float = 0.0,
                 **node_kwargs):
        super().__init__(NODE_NAME, **node_kwargs)
        self.done = False
        self.publisher = self.create_publisher(
            Path, PATH, qos_profile(PATH_DEPTH, transient_local=True))
        self.message = path_message(sampled, frame_id, self.get_clock().now().nanoseconds)
        self.publications = 0
        self._t_tot = sampled.t_tot
        self._matched = self.publisher.get_subscription_count()
        self._publish()
        self._match_timer = self.create_timer(MATCH_POLL, self._on_match_poll)
        self._timer = (self.create_timer(linger, self._finish) if linger > 0.0 else None)

    def _publish(self) -> None:
        self.publisher.publish(self.message)
        self.publications += 1
        self.get_logger().info(
            f'published {len(self.message.poses)} poses on {self.publisher.topic_name}, '
            f'T_tot = {self._t_tot} s, '
            f'{self._matched} subscription(s) matched')

    def _on_match_poll(self) -> None:
        count = self.publisher.get_subscription_count()
        grew, self._matched = count > self._matched, count
        if grew:
            self._publish()

    def _finish(self) -> None:
        self.done = True


def resolve_path(path: str, name: Optional[str] = None, t_tot: Optional[float] = None,
                 seed: Optional[int] = None):
    """(geometric path, T_tot [s]) of ``X1``/``X2`` or of an entry of a YAML path file.

    Without ``t_tot`` the longest listed duration of the path is used.
    """
    if path.upper() in PAPER_T_TOT and not FilePath(path).exists():
        geometric = paper_path(path, seed)
        listed = PAPER_T_TOT[path.upper()]
    else:
        specs = load_path_file(path)
        if not specs:
            raise InputError(f'path file {path!r} holds no path')
        chosen = specs[0] if name is None else next((s for s in specs if s.name == name), None)
        if chosen is None:
            raise InputError(f'name {name!r} is not in {path!r}: {[s.name for s in specs]}')
        geometric = chosen.path if seed is None else chosen.path.perturbed(
            np.random.default_rng(seed))
        listed = chosen.t_tot
    if t_tot is None:
        if not listed:
            raise InputError(f'path {path!r} lists no t_tot: pass --t-tot')
        t_tot = max(listed)
    return geometric, float(t_tot)


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of ``send_path``."""
    p = argparse.ArgumentParser(prog='send_path', description=__doc__.split('\n')[0])
    p.add_argument('path', help='X1, X2 or a YAML path file')
    p.add_argument('--name', default=None, help='entry of the path file (default: the first)')
    p.add_argument('--t-tot', type=float, default=None,
                   help='nominal duration T_tot [s] (default: the longest listed)')
    p.add_argument('--seed', type=int, default=None, help='random perturbation k >= 0')
    p.add_argument('--spacing', type=float, default=SPACING, help='[m] between poses')
    p.add_argument('--max-dt', type=float, default=MAX_DT, help='[s] between poses')
    p.add_argument('--frame', default=FRAME_ID, help='frame_id of the Path')
    p.add_argument('--linger', type=float, default=0.0,
                   help='exit after this many seconds (0: keep the latched path until Ctrl-C)')
    return p


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``send_path`` executable."""
    opts = parse_cli(build_parser(), args)
    geometric, t_tot = resolve_path(opts.path, opts.name, opts.t_tot, opts.seed)
    sampled = sample_path(geometric, t_tot, opts.spacing, opts.max_dt)
    return run(lambda: SendPathNode(sampled, opts.frame, opts.linger), args)


if __name__ == '__main__':
    raise SystemExit(main())
