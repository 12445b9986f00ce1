"""``ik_node`` (node ``predictive_ik``): the predictive IK of Faroni et al. (2019) at 1 kHz.

The ROS wiring only; the interface (topics, QoS, services, parameters) is tabled in the
README. The path-following states and safety rules are ``predictive_ik.following``'s; paths
are decoded, validated and built in a worker process (``ros/path_worker.py``) so that this
work never holds the GIL the 1 ms loop needs; the parameters are ``ros/parameters.py``'s; the
1 kHz message I/O and the final command guard ``ros/node_io.py``'s.
"""
import argparse
import math
import os
import time
from typing import Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from predictive_ik.config import load_config
from predictive_ik.core import make_controller
from predictive_ik.errors import BadInput, ConfigError
from predictive_ik.following import PathFollower, StatusWindow, TickCounters
from predictive_ik.robot.kinematics import Kinematics
from predictive_ik.ros import parameters as schema
from predictive_ik.ros import tick_trace as tt
from predictive_ik.ros.node_io import CommandOutput, StateInput
from predictive_ik.ros.path_cdr import path_pose_count
from predictive_ik.ros.path_worker import build_approach, PathJobs, PathWorker
from predictive_ik.ros.runner import (add_runtime_arguments, parse_cli, qos_profile, run,
                                      runtime_options)
from predictive_ik.ros.status import level as status_level, StagedStatus
from predictive_ik.ros.tick_log import TickLogger
from predictive_ik.ros.topics import JOINT_COMMAND, JOINT_STATES, PATH, SCALING, STATUS
from predictive_ik.ros.tuning import ProcessTuning

NODE_NAME = 'predictive_ik'
JOINT_TRAJECTORY = 'predictive_ik/joint_trajectory'
NS_PER_S = 1_000_000_000
#: A throttled rejection (joint states at 1 kHz) is logged at most this often [s].
REJECT_LOG_THROTTLE = 1.0
#: Status period [s] (10 Hz).
STATUS_PERIOD = 0.1
#: A tick is late when its period exceeds this multiple of T, or its step T [-].
LATE_PERIOD_FACTOR = 1.5
#: Queue depths [messages].
COMMAND_DEPTH = 10
STATE_DEPTH = 5
PATH_DEPTH = 10
STATUS_DEPTH = 10


def worker_cpus() -> tuple:
    """Return the path worker's CPUs: those this process is not pinned to (() if none)."""
    others = set(range(os.cpu_count() or 1)) - os.sched_getaffinity(0)
    return tuple(sorted(others))


class IKNode(Node):
    """The IK node (see the module docstring and the README for the interface)."""

    def __init__(self, **node_kwargs):
        """Create the IK node; ``node_kwargs`` go to ``rclpy.node.Node``."""
        super().__init__(NODE_NAME, **node_kwargs)
        self.log = TickLogger(self.get_logger())     # the 1 ms path logs through this
        self._jobs = self._tuning = None
        common = schema.declare(self, schema.COMMON)
        config = load_config(common['config_file'] or None)
        self._core_specs = {**schema.config_specs('ik', config.ik, read_only=('period',)),
                            **schema.config_specs('solver', config.solver)}
        core = schema.declare(self, self._core_specs)
        self.config = schema.apply_config(config, core)
        self.frame_id = common['frame_id']
        startup = schema.declare(self, schema.IK_NODE_STARTUP)
        self.trace = tt.TickTrace(startup['trace_size'])
        self.trace_file = startup['trace_file']
        self.params = schema.declare(self, schema.IK_NODE)

        robot = self.robot = self.config.robot
        self.joint_names, self.n, self.T = robot.joints, robot.n, self.config.ik.period
        self.kin = Kinematics(robot.urdf_path(), robot.joints, task_frame=robot.task_frame,
                              secondary_frame=robot.secondary_frame,
                              max_batch=schema.MAX_INSTANTS + 1)
        ctl = make_controller(self.kin, robot, self.config.ik, self.config.solver)
        ctl.warm_up(robot.q_home)        # compile the kernels before the first tick
        self.follower = PathFollower(ctl, self.kin, robot, self.params, self.log,
                                     build_approach, self.config.ik.preview)
        self._input, self._output = StateInput(robot), CommandOutput(robot, self.frame_id)
        self._last_q = robot.q_home.copy()
        self.counters, self._win = TickCounters(), StatusWindow()
        self.paths_received = self.duplicates = 0
        self._pending_config = None
        self._last_tick_ns = None

        self._scaling = Float64()
        self._clock_handle = self.get_clock().handle   # now() without a Time object per tick

        qos = qos_profile          # RELIABLE, VOLATILE, KEEP_LAST(depth): as a default publisher
        self._cmd_pub = self.create_publisher(JointTrajectoryPoint, JOINT_COMMAND,
                                              qos(COMMAND_DEPTH))
        self._s_pub = self.create_publisher(Float64, SCALING, qos(COMMAND_DEPTH))
        self._jt_pub = self.create_publisher(JointTrajectory, JOINT_TRAJECTORY,
                                             qos(COMMAND_DEPTH))
        self._status_pub = self.create_publisher(DiagnosticArray, STATUS, qos(STATUS_DEPTH))
        # raw: the CDR bytes are read in place (joint_state_cdr, path_cdr), no message built
        self._state_sub = self.create_subscription(
            JointState, JOINT_STATES, self._traced(tt.STATE, self._on_state), qos(STATE_DEPTH),
            raw=True)
        self._path_sub = self.create_subscription(
            Path, PATH, self._traced(tt.PATH, self._on_path), qos(PATH_DEPTH), raw=True)
        self._stop_srv = self.create_service(Trigger, '~/stop',
                                             self._traced(tt.SERVICE, self._on_stop))
        self._cancel_srv = self.create_service(Trigger, '~/cancel',
                                               self._traced(tt.SERVICE, self._on_cancel))
        self.add_on_set_parameters_callback(self._traced(tt.PARAMETERS,
                                                         self._on_set_parameters))
        # the worker runs at normal priority even when the node runs under SCHED_RR
        self._jobs = PathJobs(PathWorker(robot, startup['path_worker'], cpus=worker_cpus()),
                              self.frame_id)
        self._tuning = ProcessTuning(disable_gc=startup['disable_gc'])
        self.status = StagedStatus(NODE_NAME, self.get_fully_qualified_name(),
                                   self.follower.task_errors, self.status_values,
                                   lambda v: status_level(v, self.T), self._status_pub.publish,
                                   self._collect, lambda: self.get_clock().now().to_msg())
        self._tick_timer = self.create_timer(self.T, self._on_tick)
        self._status_timer = self.create_timer(STATUS_PERIOD,
                                               self._traced(tt.STATUS, self._on_status))
        ik = self.config.ik
        self.get_logger().info(
            f'predictive IK: {self.n} joints, T = {self.T} s, method {ik.method}, r = '
            f'{ik.order}, p = {ik.instants}, {ik.formulation}, '
            f'solver {self.config.solver.backend}')

    # views of the follower's state (tests, tools)
    ctl = property(lambda self: self.follower.ctl)
    state = property(lambda self: self.follower.state)
    have_state = property(lambda self: self.follower.have_state)
    stale = property(lambda self: self.follower.stale)
    q_meas = property(lambda self: self.follower.q_meas)
    events = property(lambda self: self.follower.events)
    rejections = property(lambda self: self.follower.rejections)
    last_rejected = property(lambda self: self.follower.last_rejected)
    stop_records = property(lambda self: self.follower.stop_records)
    stall_warnings = property(lambda self: self.follower.stall_warnings)
    paths_adopted = property(lambda self: self.follower.paths_adopted)
    ticks = property(lambda self: self.counters.ticks)
    commands_published = property(lambda self: self.counters.commands_published)

    def _traced(self, kind: int, callback):
        """Return ``callback``, timed into the tick trace when it is enabled."""
        if not self.trace.size:
            return callback
        trace = self.trace

        def timed(*args):
            t0 = time.perf_counter_ns()
            try:
                return callback(*args)
            finally:
                trace.span(kind, t0)
        return timed

    # ------------------------------------------------------------------ inputs
    def _reject(self, field: str, value, reason: str, throttle: bool = False) -> None:
        self.follower.reject(field, value, reason, REJECT_LOG_THROTTLE if throttle else 0.0)

    def _on_state(self, raw) -> None:
        """Read a joint state: serialized bytes (the raw subscription) or a JointState."""
        try:
            reader = self._input.read(raw)
        except BadInput as exc:
            self.follower.states_rejected += 1
            self._reject(exc.field, exc.value, exc.reason, throttle=True)
            return
        self.follower.measured(reader.q, reader.qd, self._clock_handle.get_now().nanoseconds)

    def _on_path(self, msg) -> None:
        """Queue a path (CDR bytes, decoded in the worker: rclpy would hold the GIL ~40 ms)."""
        self.paths_received += 1
        n = path_pose_count(msg) if isinstance(msg, bytes) else len(msg.poses)
        if n is not None and n > self.params['max_path_points']:   # cheap early rejection
            self._reject('len(Path.poses)', n,
                         f'more than max_path_points = {self.params["max_path_points"]}')
            return
        self._jobs.queue('path', msg, self._snapshot)

    def _snapshot(self) -> dict:
        f = self.follower
        return dict(params=dict(self.params), known=f.known_keys(),
                    tcp=f.start_tcp() if f.have_state else None,
                    anchors=f.start_anchors() if f.have_state else None,
                    q_seed=f.ctl.z[:, 0].copy())

    def _poll_worker(self) -> None:
        result, error = self._jobs.collect()
        if result is not None:
            self.trace.add(tt.WORKER, result.started_ns, int(result.check_time * NS_PER_S))
        if error is not None:
            self._reject(*error)
        elif result is not None:
            if result.kind == 'duplicate':
                self.duplicates += 1
                self.log.info('ignored a Path identical to one already run '
                              '(same stamps and positions)')
            elif result.kind == 'resume' and result.trajectory is None:
                self.follower.nothing_to_resume()
            else:
                self._jobs.prepared = result
        prep = self._jobs.prepared
        if prep is not None and self.follower.can_adopt():
            self._jobs.prepared = None
            what = ('resumed the interrupted path' if prep.kind == 'resume'
                    else f'started a path of {prep.n_points} poses')
            self.follower.adopt(prep.trajectory, prep.approach, prep.key, what,
                                prep.check_time, resume=prep.kind == 'resume')

    # ------------------------------------------------------------------ services
    def _on_stop(self, request, response, cancel: bool = False):
        self._jobs.drop()                       # results still in the worker are dropped
        f = self.follower
        moving = f.cancel() if cancel else f.stop('stop requested')
        response.success = True
        if cancel:
            response.message = ('cancelled: stopping along the path' if moving
                                else f'cancelled (state {f.state})')
        else:
            response.message = ('stopping along the path' if moving
                                else f'not moving ({f.state})')
        return response

    def _on_cancel(self, request, response):
        return self._on_stop(request, response, cancel=True)

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        core, node = {}, {}
        for p in params:
            specs = self._core_specs if p.name in self._core_specs else schema.IK_NODE
            reason = schema.check(specs, p.name, p.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
            if p.name in self._core_specs:
                core[p.name] = p.value
            elif p.name in schema.IK_NODE:
                node[p.name] = p.value
        if core:
            try:
                config = schema.apply_config(self.config, core)
            except (ConfigError, TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if self.follower.moving:
                names = ', '.join(f'{k} = {v!r}' for k, v in core.items())
                return SetParametersResult(successful=False, reason=(
                    f'{names}: the IK can be reconfigured only at rest (state '
                    f'{self.follower.state})'))
            self._pending_config = config
        self.params.update(node)
        return SetParametersResult(successful=True)

    def _apply_config(self) -> None:
        config, self._pending_config = self._pending_config, None
        q = self.follower.ctl.z[:, 0].copy()
        ctl = make_controller(self.kin, config.robot, config.ik, config.solver)
        ctl.warm_up(q)                       # a few ticks' work, at rest
        ctl.reset(q)
        self.follower.ctl, self.follower.preview, self.config = ctl, config.ik.preview, config
        self.follower.event(f'IK reconfigured: {config.ik}')

    # ------------------------------------------------------------------ the 1 ms loop
    def _on_tick(self) -> None:
        t_start = time.perf_counter()
        t_ns = int(t_start * NS_PER_S)
        now_ns = self._clock_handle.get_now().nanoseconds
        flags, late, period_ns = 0, False, 0
        if self._last_tick_ns is not None:
            period_ns = now_ns - self._last_tick_ns
            self._win.add_period(period_ns / NS_PER_S)
            late = period_ns > LATE_PERIOD_FACTOR * self.T * NS_PER_S
            self.counters.late_periods += late
        self._last_tick_ns = now_ns
        f = self.follower
        if self._pending_config is not None and not f.moving:
            self._apply_config()
            flags |= tt.F_CONFIG
        if self._jobs.future is not None:
            flags |= tt.F_WORKER_BUSY if self._jobs.busy else tt.F_POLL
        n_events, n_adopted = f.event_count, f.paths_adopted
        self._poll_worker()
        if f.paths_adopted != n_adopted:
            flags |= tt.F_ADOPT
        if not f.have_state:
            self.status.work(math.inf)
            self.trace.add(tt.TICK, t_ns, time.perf_counter_ns() - t_ns, flags | tt.F_NO_STATE,
                           period_ns)
            return
        resume = f.supervise(now_ns, period_ns)
        if resume is not None:
            self._jobs.queue('resume', resume, self._snapshot)
        try:
            cmd = f.ctl.step()
        except Exception as exc:  # noqa: BLE001 - never crash the loop: brake instead
            self.log.error(lambda e=exc: f'IK step failed ({e!r}): braking', throttle=1.0)
            f.brake('IK step failed')
            cmd = f.ctl.step()
        self._publish(cmd, now_ns)
        step = time.perf_counter() - t_start
        self.counters.add_tick(late, step, self.T)
        self._win.add_tick(step, cmd.solve_time)
        if f.event_count != n_events:
            flags |= tt.F_EVENT
        self.trace.add(tt.TICK, t_ns, int(step * NS_PER_S), flags, period_ns)
        if self.status.stage:
            t0 = time.perf_counter_ns()
            self.status.tick(t_start, self.T)
            self.trace.span(tt.STATUS, t0)

    def _publish(self, cmd, now_ns: int) -> None:
        out = self._output
        if out.guard(cmd.q, cmd.qd, cmd.qdd):
            np.copyto(self._last_q, cmd.q)
            s, sigma = cmd.s, cmd.sigma
        else:
            self.counters.guard_trips += 1
            self.log.error(lambda: f'command outside the limits or not finite: q = '
                                   f'{cmd.q.tolist()}, qd = {cmd.qd.tolist()}; holding the '
                                   'last command', throttle=1.0)
            self.follower.brake('command guard tripped')
            self.follower.ctl.reset(self._last_q)
            out.c3[0], out.c3[1], out.c3[2] = self._last_q, 0.0, 0.0
            s, sigma = 0.0, 0.0
        out.write(sigma, now_ns)
        self._cmd_pub.publish(out.point)
        self._scaling.data = float(min(max(s, 0.0), 1.0))
        self._s_pub.publish(self._scaling)
        if self.params['publish_joint_trajectory']:
            self._jt_pub.publish(out.trajectory)
        self.counters.commands_published += 1

    # ------------------------------------------------------------------ status
    def task_errors(self):
        """(|x(sigma) - x(q_ref)|, |x(sigma) - x(q_measured)|) [m], NaN without a path."""
        return self.follower.task_errors()

    def status_values(self, errors=None) -> dict:
        """Return the status entries (name -> value); ``errors`` = task errors if known."""
        e_ref, e_meas = self.follower.task_errors() if errors is None else errors
        values = {**self.follower.values(), 'task_error': e_ref, 'measured_task_error': e_meas,
                  **self._win.means(), **self.counters.values(),
                  'path_pending': self._jobs.pending}
        if errors is not None:           # the staged status: a new timing window
            self._win.reset()
        return values

    def _on_status(self) -> None:
        """10 Hz timer: start a status message; the ticks build and publish it in stages."""
        self.status.request()
        if not self.follower.have_state:        # no IK running: all at once
            self.status.work(math.inf)

    def _collect(self) -> None:
        t0 = time.perf_counter_ns()
        self._tuning.collect()
        self.trace.span(tt.GC, t0)

    def destroy_node(self):
        """Stop the worker, restore the process tuning, destroy the node."""
        if self.trace.size and self.trace_file:
            self.trace.save(self.trace_file)
        if self._jobs is not None:
            self._jobs.shutdown()
        if self._tuning is not None:
            self._tuning.restore()
        return super().destroy_node()


def build_parser() -> argparse.ArgumentParser:
    """Command line of ``ik_node``: everything else is a ROS parameter (``--ros-args -p``)."""
    return add_runtime_arguments(argparse.ArgumentParser(
        prog='ik_node', description=__doc__.split('\n')[0],
        epilog='parameters: ' + ', '.join([*schema.COMMON, *schema.IK_NODE_STARTUP,
                                           *schema.IK_NODE, 'ik.*', 'solver.*'])))


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``ik_node`` executable."""
    return run(IKNode, args, **runtime_options(parse_cli(build_parser(), args)))


if __name__ == '__main__':
    raise SystemExit(main())
