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

from predictive_ik.errors import InputError
from predictive_ik.paths import SampledTrajectory, Trajectory
from predictive_ik.robot.kinematics import Kinematics
from predictive_ik.robot.static_ik import static_ik
from predictive_ik.ros.path_cdr import path_from_cdr
from predictive_ik.ros.path_input import (approach_trajectory, BadInput, check_reachable,
                                          geometric_path, parse_path, remaining_trajectory)
from predictive_ik.ros.runner import normal_priority, normal_priority_scope

NS_PER_S = 1_000_000_000
#: Worker kinds (ik_node parameter ``path_worker``).
PROCESS, THREAD = 'process', 'thread'
WORKER_KINDS = (PROCESS, THREAD)
#: Knot intervals of an approach's table (exact for a line under the quintic law (27)).
APPROACH_TABLE_INTERVALS = 8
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
    """Return the approach line from ``tcp`` to ``start`` [m] as a table, None when short.

    None when |start - tcp| <= params['approach_threshold'] (the CLIK term (19) removes such
    offsets); else :func:`approach_trajectory` at peak speed params['approach_speed'] [m/s],
    tabulated with APPROACH_TABLE_INTERVALS knot intervals.
    """
    if float(np.linalg.norm(start - tcp)) <= params['approach_threshold']:
        return None
    approach = approach_trajectory(tcp, start, params['approach_speed'])
    return SampledTrajectory(approach, approach.duration / APPROACH_TABLE_INTERVALS)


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
            run), tcp (TCP [m] the path would start from now, or None), q_seed (static-IK
            seed [rad]).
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
            if d > params['max_start_distance']:
                raise BadInput('Path.poses[0].pose.position', req.points[0].tolist(),
                               f'{d:.4g} m from the TCP > max_start_distance = '
                               f'{params["max_start_distance"]} m')
        try:
            geometric = geometric_path(req.points, params['max_spline_knots'])
            traj = SampledTrajectory(Trajectory(geometric, req.t_tot))
        except InputError as exc:
            raise BadInput('Path.poses', len(req.points), str(exc)) from exc
        check_reachable(_STATE.kin, _STATE.robot, req.points,
                        params['reachability_samples'], snap['q_seed'], static_ik)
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
            self._pool = ProcessPoolExecutor(
                max_workers=1, mp_context=multiprocessing.get_context('spawn'),
                initializer=init_worker, initargs=(robot, True, tuple(cpus)))
            # the child process and the executor's helper threads start here: at normal
            # priority (the child imports for ~1 s before its initializer runs)
            with normal_priority_scope():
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
