"""The IK node's path preparation, off the 1 ms loop: in a child process (default) or a thread.

:func:`prepare` decodes a Path's CDR bytes, validates it, builds the spline and its
trajectory table (``SampledTrajectory``) and runs the static-IK reachability check; for a
resume job it builds the rest of an interrupted trajectory; for both, the approach from the
TCP of the job's snapshot (the node uses it when the TCP has not moved since, see
:func:`build_approach`). It is a module-level function with
picklable arguments and result, so it runs in a :class:`PathWorker`:

* ``process`` (default): a one-process ``ProcessPoolExecutor`` (``spawn``: no fork of a process
  running DDS threads), at normal priority. The 1 ms loop never waits for this work's GIL:
  in a thread, scipy's spline evaluation and pinocchio's calls hold the GIL for up to ~4 ms
  per call (measured), and a loop thread waiting for it missed ~75 ticks per 30 s;
* ``thread``: a one-thread ``ThreadPoolExecutor`` (the GIL is shared with the loop).

A rejected input comes back as ``Prepared.error = (field, value, reason)`` (``BadInput`` does
not survive pickling), other failures as the future's exception.
"""
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
import multiprocessing
import os
import threading
import time
from typing import NamedTuple, Optional

import numpy as np

from predictive_ik.errors import BadInput, InputError
from predictive_ik.paths import (approach_table, geometric_path, remaining_trajectory,
                                 SampledTrajectory, Trajectory)
from predictive_ik.robot import check_reachable, UnreachablePoint
from predictive_ik.robot.kinematics import Kinematics
from predictive_ik.ros.path_cdr import path_from_cdr
from predictive_ik.ros.path_input import parse_path
from predictive_ik.ros.runner import normal_priority, normal_priority_scope

NS_PER_S = 1_000_000_000
#: Worker kinds (ik_node parameter ``path_worker``).
PROCESS, THREAD = 'process', 'thread'
WORKER_KINDS = (PROCESS, THREAD)
#: Largest kinematics batch of the worker's model (static IK solves one configuration) [-].
WORKER_BATCH = 1

#: The worker's robot and own Kinematics, per thread (the worker's: process or thread).
_STATE = threading.local()


class Prepared(NamedTuple):
    """What the worker returns for a path (or a resume) job."""

    seq: int
    kind: str                    #: 'path', 'resume', 'duplicate' or 'rejected'
    trajectory: Optional[Trajectory]
    key: Optional[tuple]
    n_points: int
    check_time: float            #: wall time of the preparation [s]
    started_ns: int = 0          #: its start, time.perf_counter_ns() of the worker [ns]
    error: Optional[tuple] = None  #: (field, value, reason) of a rejected input
    #: approach from the TCP of the snapshot to the trajectory's start (None: none needed)
    approach: Optional[Trajectory] = None


def init_worker(robot, low_priority: bool = True, cpus=()) -> None:
    """Set the worker up: normal scheduling, its own Kinematics of ``robot`` (RobotConfig).

    ``cpus``: the CPUs of a worker process (empty: those it inherited).
    """
    if low_priority:
        normal_priority()
    if cpus:
        try:
            os.sched_setaffinity(0, set(cpus))
        except OSError:         # CPUs this container does not allow: keep the inherited ones
            pass
    _STATE.robot = robot
    _STATE.kin = Kinematics(robot.urdf_path(), robot.joints, task_frame=robot.task_frame,
                            secondary_frame=robot.secondary_frame, max_batch=WORKER_BATCH)


def ready() -> bool:
    """Return True once :func:`init_worker` has run here (a no-op job that starts the process)."""
    return hasattr(_STATE, 'kin')


def build_approach(tcp, start, params: dict) -> Optional[SampledTrajectory]:
    """Return the approach table from ``tcp`` to ``start`` [m] (None when within threshold).

    ``paths.approach_table`` at params['approach_speed'] [m/s], params['approach_threshold'].
    """
    return approach_table(tcp, start, params['approach_speed'], params['approach_threshold'])


def _approach(traj, snap: dict):
    tcp = snap['tcp']
    return None if traj is None or tcp is None else build_approach(tcp, traj.path.start,
                                                                   snap['params'])


def prepare(kind: str, seq: int, payload, snap: dict, frame_id: str) -> Prepared:
    """Validate and build a path (``kind = 'path'``) or the rest of one (``'resume'``).

    Args:
        kind: ``'path'`` (payload: CDR bytes or a nav_msgs/Path) or ``'resume'`` (payload:
            (trajectory, sigma [s])).
        seq: the job's number, returned as is.
        snap: the node's state when submitted: params (dict), known (keys of paths already
            run), tcp (TCP [m] the path would start from now, or None), anchors (points [m]
            a path may start within max_start_distance of: the TCP, and after a drift stop
            the dropped path's start), q_seed (static-IK seed [rad]).
        frame_id: the frame the path must be in.
    """
    t0 = time.perf_counter()
    started = int(t0 * NS_PER_S)
    params = snap['params']
    if kind == 'resume':
        traj, sigma = payload
        rest = remaining_trajectory(traj, sigma, params['max_spline_knots'])
        if rest is not None:
            rest = SampledTrajectory(rest)    # the 1 ms path's table, built here
        return Prepared(seq, 'resume', rest, None, 0, time.perf_counter() - t0, started,
                        approach=_approach(rest, snap))
    try:
        if isinstance(payload, bytes):      # raw subscription; rclpy only when not plain CDR
            msg = path_from_cdr(payload)
            if msg is None:
                from nav_msgs.msg import Path
                from rclpy.serialization import deserialize_message
                msg = deserialize_message(payload, Path)
            payload = msg
        req = parse_path(payload, frame_id, params['max_path_points'])
        if req.key in snap['known']:
            return Prepared(seq, 'duplicate', None, req.key, len(req.points),
                            time.perf_counter() - t0, started)
        if snap['tcp'] is not None:
            d = float(np.linalg.norm(req.points[0] - snap['tcp']))
            # after a drift stop also the dropped path's start (PathFollower.start_anchors)
            near = min(float(np.linalg.norm(req.points[0] - a))
                       for a in snap.get('anchors') or (snap['tcp'],))
            if near > params['max_start_distance']:
                raise BadInput('Path.poses[0].pose.position', req.points[0].tolist(),
                               f'{d:.4g} m from the TCP > max_start_distance = '
                               f'{params["max_start_distance"]} m')
        try:
            geometric = geometric_path(req.points, params['max_spline_knots'])
            traj = SampledTrajectory(Trajectory(geometric, req.t_tot))
        except InputError as exc:
            raise BadInput('Path.poses', len(req.points), str(exc)) from exc
        try:
            check_reachable(_STATE.kin, _STATE.robot, req.points,
                            params['reachability_samples'], snap['q_seed'])
        except UnreachablePoint as exc:
            raise BadInput(f'Path.poses[{exc.index}].pose.position', exc.point,
                           f'outside the reachable workspace ({exc.reason})') from exc
    except BadInput as exc:
        return Prepared(seq, 'rejected', None, None, 0, time.perf_counter() - t0, started,
                        (exc.field, exc.value, exc.reason))
    approach = _approach(traj, snap)
    return Prepared(seq, 'path', traj, req.key, len(req.points), time.perf_counter() - t0,
                    started, approach=approach)


class PathWorker:
    """One worker (process or thread) running :func:`prepare` jobs; ``submit`` -> a future.

    Args:
        robot: RobotConfig of the node (the worker builds its own Kinematics from it).
        kind: :data:`PROCESS` or :data:`THREAD`.
        cpus: CPUs of the worker process (default: the node's); a node pinned to its own CPU
            gives the others, so that a preparation never runs on the loop's CPU.
    """

    def __init__(self, robot, kind: str = PROCESS, cpus=()):
        """Start the worker (the process is started now, by a no-op job)."""
        if kind not in WORKER_KINDS:
            raise BadInput('path_worker', kind, f'must be one of {list(WORKER_KINDS)}')
        self.kind = kind
        if kind == PROCESS:
            # the executor's resource tracker (started with its queues), the child process and
            # the helper threads start here: at normal priority (the child imports for ~1 s
            # before its initializer runs)
            with normal_priority_scope():
                self._pool = ProcessPoolExecutor(
                    max_workers=1, mp_context=multiprocessing.get_context('spawn'),
                    initializer=init_worker, initargs=(robot, True, tuple(cpus)))
                self._pool.submit(ready)
        else:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix='ik_path',
                                            initializer=init_worker, initargs=(robot,))

    def submit(self, kind: str, seq: int, payload, snap: dict, frame_id: str):
        """Queue one :func:`prepare` job; return its future."""
        return self._pool.submit(prepare, kind, seq, payload, snap, frame_id)

    def shutdown(self) -> None:
        """Cancel queued jobs and let the worker end (does not wait for a running job)."""
        self._pool.shutdown(wait=False, cancel_futures=True)


class PathJobs:
    """The node's path job queue: one job in the worker, the newest one waiting, one result.

    A new job supersedes the waiting one and any prepared result not adopted yet; results of
    jobs older than the newest (``seq``) are dropped.

    Args:
        worker: a :class:`PathWorker` (or anything with ``submit`` and ``shutdown``).
        frame_id: the frame paths must be in.
    """

    def __init__(self, worker, frame_id: str):
        """Start with nothing queued."""
        self.worker, self.frame_id = worker, frame_id
        self.seq = 0
        self.future = None
        self.prepared: Optional[Prepared] = None
        self._next = None

    @property
    def busy(self) -> bool:
        """A job is in the worker."""
        return self.future is not None and not self.future.done()

    @property
    def pending(self) -> bool:
        """A job is in the worker or a result waits for adoption."""
        return self.future is not None or self.prepared is not None

    def queue(self, kind: str, payload, snapshot) -> None:
        """Queue a job (``snapshot()`` -> the dict of :func:`prepare`, taken when submitted)."""
        self.seq += 1
        self._next = (kind, self.seq, payload, snapshot)
        self.prepared = None
        self.submit()

    def submit(self) -> None:
        """Hand the waiting job to the worker when it is free."""
        if self._next is None or self.busy:
            return
        kind, seq, payload, snapshot = self._next
        self._next = None
        self.future = self.worker.submit(kind, seq, payload, snapshot(), self.frame_id)

    def drop(self) -> None:
        """Forget the waiting job and result; the job in the worker will be ignored."""
        self._next = None
        self.prepared = None
        self.seq += 1

    def collect(self):
        """Return (result, error) of a finished job, (None, None) while none has finished.

        ``error`` is (field, value, reason) of a rejected path; a result of an older job than
        the newest is dropped (None, None). The next job is submitted.
        """
        fut = self.future
        if fut is None or not fut.done():
            return None, None
        self.future = None
        try:
            result = fut.result()
        except BadInput as exc:
            result, error = None, (exc.field, exc.value, exc.reason)
        except Exception as exc:  # noqa: BLE001 - any failure rejects the path only
            result, error = None, ('Path', type(exc).__name__, str(exc))
        else:
            error = result.error
        self.submit()
        if error is not None:
            return result, error
        if result.seq != self.seq:
            return None, None
        return result, None

    def shutdown(self) -> None:
        """Stop the worker."""
        self.worker.shutdown()
