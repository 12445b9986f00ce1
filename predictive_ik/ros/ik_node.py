"""``ik_node`` (node ``predictive_ik``): the predictive IK of Faroni et al. (2019) at 1 kHz.

Topics (relative, remappable):

* subscribes ``joint_states`` (sensor_msgs/JointState; joints matched by name, extra ones
  ignored) and ``predictive_ik/path`` (nav_msgs/Path in frame ``frame_id``, RELIABLE +
  VOLATILE, depth 10: a default-QoS publisher matches, and so does a latched one; the
  positions are the geometric path, the stamps relative to the first pose the nominal time,
  T_tot = last - first, orientations ignored);
* publishes every tick ``predictive_ik/joint_command`` (trajectory_msgs/JointTrajectoryPoint:
  q, qd, qdd of the next tick [rad, rad/s, rad/s^2], ``time_from_start`` = sigma [s]),
  ``predictive_ik/scaling`` (std_msgs/Float64, s in [0, 1]), optionally
  ``predictive_ik/joint_trajectory`` (trajectory_msgs/JointTrajectory with joint names and that
  point, parameter ``publish_joint_trajectory``); at 10 Hz ``predictive_ik/status``
  (diagnostic_msgs/DiagnosticArray: state, progress, task error, solve and tick times,
  deadline misses, solver failures, brakes, stall warnings, last rejected input).

Services ``~/stop`` and ``~/cancel`` (std_srvs/Trigger): stop along the path (s ramps to 0 over
``ik.stop_time``, the TCP stays on the path), then hold. ``stop`` also drops queued paths;
``cancel`` in addition forgets the paths already run, so that the same Path message (e.g.
re-delivered by TRANSIENT_LOCAL durability) is accepted again.

States: ``idle`` (holding, no path), ``approach`` (straight line from the current TCP to the
path's first point at peak speed ``approach_speed``), ``tracking``, ``done`` (end reached,
holding), ``stopping`` (stop request, stale state, drift: braking or stopping along the path).
The approach is a separate trajectory (two-phase): when its nominal time has elapsed the
controller follows the path from its current reference state. A new path preempts the current
one from the current reference state (``ctl.follow``), with its approach from the reference TCP;
from ``idle``/``done`` it starts from the measured state (``ctl.start``).

Safety: a joint state that is malformed, non-finite or out of limits is rejected (WARN, status);
with no valid state for ``state_timeout`` the reference brakes at the acceleration limit
(``ctl.hold``) and the interrupted path resumes, from where it stopped, when the state returns;
a measured/reference gap above ``drift_tolerance`` brakes and drops the path. Tracking with
s < 0.05 for ``stall_warning_time`` gets one WARN (a path too fast for the robot, or one that
stalls the nominal preview, README) and the motion goes on. Bad paths are
rejected with the field and the value; the robot keeps its motion. Path decoding, validation,
spline and table building and the static-IK reachability check run in a worker
(``path_worker``: a child process by default, so that this work never holds the GIL the 1 ms
loop needs; or a thread), so the 1 ms loop goes on meanwhile. The garbage collector is kept
off the 1 ms path (frozen + disabled, collected in the 10 Hz status timer). Every published
command is checked finite and within the limits.
"""
import argparse
import array
from collections import deque
from dataclasses import fields, replace
import gc
import math
import os
import sys
import time
from typing import Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from predictive_ik.config import IKConfig, load_config, SolverConfig
from predictive_ik.core import make_controller
from predictive_ik.errors import ConfigError
from predictive_ik.paths import Trajectory
from predictive_ik.robot.kinematics import Kinematics
from predictive_ik.ros import tick_trace as tt
from predictive_ik.ros.conversions import JointStateMapper
from predictive_ik.ros.joint_state_cdr import JointStateCdr, JointStateReader
from predictive_ik.ros.path_cdr import path_pose_count
from predictive_ik.ros.path_input import BadInput, first_far_joint, JointStateCheck
from predictive_ik.ros.path_worker import build_approach, PathWorker, Prepared, PROCESS
from predictive_ik.ros.runner import (add_runtime_arguments, parse_cli, parse_cpus,
                                      qos_profile, run)
from predictive_ik.ros.tick_log import ERROR, INFO, TickLogger, WARN
from predictive_ik.ros.topics import JOINT_COMMAND, JOINT_STATES, PATH, SCALING, STATUS

NODE_NAME = 'predictive_ik'
JOINT_TRAJECTORY = 'predictive_ik/joint_trajectory'
NS_PER_S = 1_000_000_000

# --- defaults of the node's own parameters (the IK's live in config/predictive_ik.yaml) -------
#: Peak Cartesian speed of the approach segment [m/s] (slow, the robot may be near people).
APPROACH_SPEED = 0.1
#: A path starting farther than this from the TCP is rejected [m].
MAX_START_DISTANCE = 0.3
#: Start offsets below this get no approach: the CLIK term (19) removes them [m].
APPROACH_THRESHOLD = 1e-3
#: Largest number of poses of a Path [-].
MAX_PATH_POINTS = 10000
#: Knots of the spline built from a Path (arc-length table cost, see path_input.py) [-].
MAX_SPLINE_KNOTS = 64
#: Interior points checked by static IK besides the first and the last [-].
REACHABILITY_SAMPLES = 3
#: Largest measured - reference gap during a motion before braking [rad].
DRIFT_TOLERANCE = 0.05
#: A joint state older than this is stale [s] (20 IK periods).
STATE_TIMEOUT = 0.02
#: Accepted excess of a measured position over its limit [rad] (sensor noise).
POSITION_SLACK = 1e-3
#: Accepted relative excess of a measured speed over its limit [-]. The plant's tracking
#: overshoots the commanded speed: a P-PI step overshoots by 13.5 % by design (sim.controller),
#: and 10.4 % was measured on the sim in the real-time benchmark (planar_2 at 1.634 rad/s for
#: qd_max 1.48), for 16 ms; rejecting those states as bad input nearly stopped the robot on
#: stale joint states (state_timeout 20 ms). A sim that held a late command's position made
#: such overshoots larger (sim_node now continues it). A speed beyond 1.5 qd_max is not
#: believed.
VELOCITY_SLACK = 0.5
#: Below this s the timing law counts as stalled [-] (see the stall_warning_time parameter).
STALL_SCALING = 0.05
#: Tracking with s < STALL_SCALING for this long gets one warning [s] (0: never).
STALL_WARNING_TIME = 2.0
#: A throttled rejection (joint states at 1 kHz) is logged at most this often [s].
REJECT_LOG_THROTTLE = 1.0
#: Status period [s] (10 Hz).
STATUS_PERIOD = 0.1
#: A tick is late when its period exceeds this multiple of T, or its step T [-].
LATE_PERIOD_FACTOR = 1.5
#: Reference speed below which the reference is at rest [rad/s] (the core's done test).
REST_SPEED = 1e-4
#: After the end of a path, at most this long for the reference to come to rest with the TCP
#: held at the end point before braking in joint space (ctl.hold) [s].
END_SETTLE_TIME = 1.0
#: After a stop ramp has brought s to 0, at most this long for the reference to come to rest
#: (TCP held on the path) before braking in joint space (ctl.hold) [s]. Short: with s = 0
#: the elbow-height task of the core still moves the arm in the null space.
SETTLE_TIME = 0.2
#: Slack of the final command guard over the limits (the QP keeps 1e-6 inside) [SI].
LIMIT_GUARD = 1e-6
#: Full garbage collection every this many status periods (young generations every period).
GC_FULL_EVERY = 100
#: Python thread switch interval while the node runs [s]: the worker thread (path
#: preparation) gives the GIL back to the 1 ms loop within this time (default 5 ms).
SWITCH_INTERVAL = 2e-4
#: Stages of a status message, one per tick (see IKNode._status_work) [-].
STATUS_STAGES = 4
#: A tick runs a status stage only when it has used less than this share of T [-]: a stage
#: costs ~0.1-0.2 ms (measured), a tick ~0.45 ms.
STATUS_BUDGET = 0.6
#: A status stage waits at most this many ticks for a tick with time to spare [-].
STATUS_MAX_WAIT = 10
#: Rejected inputs kept in ``rejections`` [-].
REJECTION_HISTORY = 100
#: Largest number of prediction instants p (kinematics batch p + 1) [-].
MAX_INSTANTS = 15
#: Queue depths [messages].
COMMAND_DEPTH = 10
STATE_DEPTH = 5
PATH_DEPTH = 10
STATUS_DEPTH = 10
FRAME_ID = 'world'

IDLE, APPROACH, TRACKING, DONE, STOPPING = 'idle', 'approach', 'tracking', 'done', 'stopping'
_MOVING = (APPROACH, TRACKING, STOPPING)
_SEVERITY = {'info': INFO, 'warn': WARN, 'error': ERROR}

_D, _I = ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_INTEGER
_B, _S = ParameterType.PARAMETER_BOOL, ParameterType.PARAMETER_STRING
_DA = ParameterType.PARAMETER_DOUBLE_ARRAY

#: Ranges of the ik.* and solver.* parameters (the config classes validate the rest).
#: name -> (type, low, high); None for strings, booleans, arrays.
CORE_RANGES = {
    'ik.method': (_S, None, None), 'ik.period': (_D, 1e-3, 1e-3),
    'ik.order': (_I, 1, 3), 'ik.horizon': (_D, 1e-3, 10.0), 'ik.instants': (_I, 1, MAX_INSTANTS),
    'ik.formulation': (_S, None, None), 'ik.weights': (_DA, None, None),
    'ik.clik_gain': (_D, 0.0, 1e4), 'ik.task_dim': (_I, 3, 6),
    'ik.secondary_task': (_S, None, None), 'ik.viability_rho': (_D, 1e-3, 1.0),
    'ik.hierarchy_tolerance': (_D, 0.0, 1.0), 'ik.smoothing': (_D, 0.0, 1e6),
    'ik.stop_time': (_D, 1e-3, 60.0), 'ik.tie_release': (_D, 0.0, 1.0),
    'solver.backend': (_S, None, None), 'solver.eps_abs': (_D, 1e-12, 1.0),
    'solver.eps_rel': (_D, 1e-12, 1.0), 'solver.max_iter': (_I, 1, 1_000_000),
    'solver.time_limit': (_D, 0.0, 1.0), 'solver.polishing': (_B, None, None),
    'solver.warm_starting': (_B, None, None),
}
#: The node's own run-time parameters: name -> (type, default, low, high, description).
NODE_PARAMETERS = {
    'approach_speed': (_D, APPROACH_SPEED, 1e-3, 2.0, 'peak speed of the approach [m/s]'),
    'max_start_distance': (_D, MAX_START_DISTANCE, 0.0, 2.0,
                           'largest TCP - first point distance [m]'),
    'approach_threshold': (_D, APPROACH_THRESHOLD, 0.0, 0.1,
                           'start offset without approach segment [m]'),
    'max_path_points': (_I, MAX_PATH_POINTS, 2, 1_000_000, 'largest number of poses [-]'),
    'max_spline_knots': (_I, MAX_SPLINE_KNOTS, 3, 5000, 'knots of the path spline [-]'),
    'reachability_samples': (_I, REACHABILITY_SAMPLES, 0, 100,
                             'interior points checked by static IK [-]'),
    'drift_tolerance': (_D, DRIFT_TOLERANCE, 1e-4, 3.0,
                        'largest measured - reference gap [rad]'),
    'state_timeout': (_D, STATE_TIMEOUT, 1e-3, 10.0, 'joint_states older than this: stop [s]'),
    'stall_warning_time': (_D, STALL_WARNING_TIME, 0.0, 600.0,
                           'warn once when s < 0.05 this long while tracking (0: never) [s]'),
    'publish_joint_trajectory': (_B, False, None, None,
                                 'also publish predictive_ik/joint_trajectory'),
}


def worker_cpus() -> tuple:
    """Return the path worker's CPUs: those this process is not pinned to (() if none)."""
    mine = os.sched_getaffinity(0)
    others = set(range(os.cpu_count() or 1)) - mine
    return tuple(sorted(others))


def _descriptor(description: str, ptype: int, lo=None, hi=None, read_only=False):
    d = ParameterDescriptor(description=description, type=ptype, read_only=read_only)
    if lo is not None and ptype == _D:
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                     step=0.0)]
    elif lo is not None and ptype == _I:
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return d


def _param_value(value):
    """Convert a config value to a ROS parameter value (tuples -> lists of floats)."""
    if isinstance(value, tuple):
        return [float(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value)
    return value


def _param_type(value) -> int:
    """ROS parameter type of a config value (fields without an entry in CORE_RANGES)."""
    if isinstance(value, bool):
        return _B
    if isinstance(value, int):
        return _I
    if isinstance(value, float):
        return _D
    if isinstance(value, list):
        return _DA
    return _S


def _fresh_window() -> list:
    """Status window: ticks, tick sum, tick max, period sum, period max, IK step sum, max [s]."""
    return [0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


class IKNode(Node):
    """The IK node (see the module docstring for topics, services, states and safety)."""

    def __init__(self, **node_kwargs):
        """Create the IK node.

        Args:
            node_kwargs: passed to ``rclpy.node.Node`` (context, namespace,
                parameter_overrides).
        """
        super().__init__(NODE_NAME, **node_kwargs)
        self.log = TickLogger(self.get_logger())     # the 1 ms path logs through this
        self._gc_disabled = False
        self._switch_interval = None
        self._pool = None
        config_file = self.declare_parameter(
            'config_file', '', _descriptor('predictive_ik YAML file ("" = packaged config)', _S,
                                           read_only=True)).value
        config = load_config(config_file or None)
        ik_values, solver_values = {}, {}
        for section, cls, out in (('ik', IKConfig, ik_values),
                                  ('solver', SolverConfig, solver_values)):
            for f in fields(cls):
                name = f'{section}.{f.name}'
                value = _param_value(getattr(getattr(config, section), f.name))
                ptype, lo, hi = CORE_RANGES.get(name, (_param_type(value), None, None))
                out[f.name] = self.declare_parameter(name, value, _descriptor(
                    f'{section}.{f.name} of config/predictive_ik.yaml', ptype, lo, hi,
                    read_only=name == 'ik.period')).value
        ik_values['weights'] = tuple(ik_values['weights'])
        self.config = replace(config, ik=replace(config.ik, **ik_values),
                              solver=replace(config.solver, **solver_values))
        self.frame_id = self.declare_parameter('frame_id', FRAME_ID, _descriptor(
            'frame of the paths', _S, read_only=True)).value
        self.disable_gc = self.declare_parameter('disable_gc', True, _descriptor(
            'keep the garbage collector off the 1 ms path', _B, read_only=True)).value
        self.trace = tt.TickTrace(self.declare_parameter('trace_size', 0, _descriptor(
            'rows of the debug tick trace (0 = off)', _I, 0, 10_000_000, read_only=True)).value)
        self.trace_file = self.declare_parameter('trace_file', '', _descriptor(
            'the tick trace is written here (.npz) when the node ends', _S,
            read_only=True)).value
        self.path_worker = self.declare_parameter('path_worker', PROCESS, _descriptor(
            'where paths are prepared: process (no GIL shared with the 1 ms loop) or thread',
            _S, read_only=True)).value
        self.params = {}
        for name, (ptype, default, lo, hi, desc) in NODE_PARAMETERS.items():
            self.params[name] = self.declare_parameter(name, default,
                                                       _descriptor(desc, ptype, lo, hi)).value

        robot = self.config.robot
        self.robot = robot
        self.joint_names = robot.joints
        self.n = robot.n
        self.T = self.config.ik.period
        self.kin = self._kinematics()
        self.ctl = make_controller(self.kin, robot, self.config.ik, self.config.solver)
        self.ctl.warm_up(robot.q_home)        # compile the kernels before the first tick
        self._check = JointStateCheck(JointStateMapper(self.joint_names), robot.q_min,
                                      robot.q_max, robot.qd_max, POSITION_SLACK, VELOCITY_SLACK)
        self._state_reader = JointStateReader(
            self.joint_names, robot.q_min - POSITION_SLACK, robot.q_max + POSITION_SLACK,
            robot.qd_max * (1.0 + VELOCITY_SLACK))
        self._lo = np.stack([robot.q_min, -robot.qd_max, -robot.qdd_max]) - LIMIT_GUARD
        self._hi = np.stack([robot.q_max, robot.qd_max, robot.qdd_max]) + LIMIT_GUARD
        self._cmd3 = np.zeros((3, self.n))
        self._bad3 = np.zeros((3, self.n), dtype=bool)
        self._tmp3 = np.zeros((3, self.n), dtype=bool)
        self._gap = np.zeros(self.n)

        # state
        self.state = IDLE
        self.have_state = False
        self.stale = False
        self.q_meas = np.zeros(self.n)
        self.qd_meas = np.zeros(self.n)
        self._state_ns = 0
        self._main: Optional[Trajectory] = None       # the path being run (after approach)
        self._settle_ticks = 0
        self._reset_pending = False
        self._resume = None                           # (trajectory, sigma) after a stale stop
        self._active_key = None
        self._done_keys = deque(maxlen=8)
        self._prepared: Optional[Prepared] = None
        self._future = None
        self._next_job = None
        self._seq = 0
        self._last_q = robot.q_home.copy()
        self.rejections = deque(maxlen=REJECTION_HISTORY)
        self.last_rejected = None
        self.events = deque(maxlen=REJECTION_HISTORY)  # (state changes, stops) for tests/tools
        self.event_count = 0
        #: reference state when a stop began: dict(reason, ticks, q, qd, sigma, s)
        self.stop_records = deque(maxlen=REJECTION_HISTORY)
        self.duplicates = 0
        self._pending_config = None

        # timing statistics
        self.ticks = 0
        self.commands_published = 0
        self.deadline_misses = 0
        self.late_periods = 0
        self.slow_steps = 0
        self.guard_trips = 0
        self.stall_warnings = 0
        self._stall_ticks = 0
        self.states_rejected = 0
        self.paths_received = 0
        self.paths_adopted = 0
        self._last_tick_ns = None
        self._win = _fresh_window()
        self.step_time_max = 0.0
        self._status_count = 0
        self._status_stage = 0                 # next piece of the pending status (0: none)
        self._status_wait = 0                  # ticks the pending stage has waited
        self._status_errors = (math.nan, math.nan)
        self._status_values = []               # KeyValues of the status message, built once
        self._status_msg = DiagnosticArray(status=[DiagnosticStatus(
            name=NODE_NAME, hardware_id=self.get_fully_qualified_name())])

        # messages, built once; numpy views write the command's array('d') fields in place
        self._point = JointTrajectoryPoint()
        self._point.positions = array.array('d', bytes(8 * self.n))
        self._point.velocities = array.array('d', bytes(8 * self.n))
        self._point.accelerations = array.array('d', bytes(8 * self.n))
        self._point_views = tuple(np.frombuffer(a, dtype=float) for a in (
            self._point.positions, self._point.velocities, self._point.accelerations))
        self._point_time = self._point.time_from_start
        self._scaling = Float64()
        self._clock_handle = self.get_clock().handle   # now() without a Time object per tick
        self._traj_msg = JointTrajectory()
        self._traj_msg.joint_names = list(self.joint_names)
        self._traj_msg.header.frame_id = self.frame_id
        self._traj_msg.points = [self._point]

        self._cmd_pub = self.create_publisher(JointTrajectoryPoint, JOINT_COMMAND,
                                              qos_profile(COMMAND_DEPTH))
        self._s_pub = self.create_publisher(Float64, SCALING, qos_profile(COMMAND_DEPTH))
        self._jt_pub = self.create_publisher(JointTrajectory, JOINT_TRAJECTORY,
                                             qos_profile(COMMAND_DEPTH))
        self._status_pub = self.create_publisher(DiagnosticArray, STATUS,
                                                 qos_profile(STATUS_DEPTH))
        # raw: the CDR bytes are read in place (joint_state_cdr), no message is built
        self._state_cdr = JointStateCdr()
        self._state_sub = self.create_subscription(JointState, JOINT_STATES,
                                                   self._traced(tt.STATE, self._on_state),
                                                   qos_profile(STATE_DEPTH), raw=True)
        self._path_sub = self.create_subscription(
            Path, PATH, self._traced(tt.PATH, self._on_path),
            qos_profile(PATH_DEPTH), raw=True)    # RELIABLE, VOLATILE: any default publisher
        self._stop_srv = self.create_service(Trigger, '~/stop',
                                             self._traced(tt.SERVICE, self._on_stop))
        self._cancel_srv = self.create_service(Trigger, '~/cancel',
                                               self._traced(tt.SERVICE, self._on_cancel))
        self.add_on_set_parameters_callback(self._traced(tt.PARAMETERS,
                                                         self._on_set_parameters))
        # the worker runs at normal priority even when the node runs under SCHED_FIFO
        self._pool = PathWorker(robot, self.path_worker, cpus=worker_cpus())
        self._tick_timer = self.create_timer(self.T, self._on_tick)
        self._status_timer = self.create_timer(STATUS_PERIOD,
                                               self._traced(tt.STATUS, self._on_status))

        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL)
        if self.disable_gc:
            gc.collect()
            gc.freeze()
            self._gc_was_enabled = gc.isenabled()
            gc.disable()
            self._gc_disabled = True
        ik = self.config.ik
        self.get_logger().info(
            f'predictive IK: {self.n} joints, T = {self.T} s, method {ik.method}, r = '
            f'{ik.order}, p = {ik.instants}, {ik.formulation}, '
            f'solver {self.config.solver.backend}')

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

    def _kinematics(self) -> Kinematics:
        r = self.robot
        return Kinematics(r.urdf_path(), r.joints, task_frame=r.task_frame,
                          secondary_frame=r.secondary_frame, max_batch=MAX_INSTANTS + 1)

    # ------------------------------------------------------------------ inputs
    def _reject(self, field: str, value, reason: str, throttle: bool = False) -> None:
        """Record and log a rejected input (WARN naming the field and the value)."""
        self.last_rejected = (field, value, reason)
        self.rejections.append(self.last_rejected)
        # a callable: the line is not even formatted when throttled
        self.log.warn(lambda: f'rejected {field} = {value!r}: {reason}',
                      throttle=REJECT_LOG_THROTTLE if throttle else 0.0)

    def _event(self, text: str, level: str = 'info') -> None:
        self.events.append(text)
        self.event_count += 1
        self.log.log(_SEVERITY[level], text, depth=2)

    def _on_state(self, raw) -> None:
        """Read a joint state: serialized bytes (the raw subscription) or a JointState."""
        if isinstance(raw, bytes):
            msg = self._state_cdr.parse(raw)
            if msg is None:                 # not plain little-endian CDR: let rclpy decode it
                try:
                    msg = deserialize_message(raw, JointState)
                except Exception as exc:  # noqa: BLE001 - any decoding failure rejects it
                    self.states_rejected += 1
                    self._reject('JointState', f'{len(raw)} bytes',
                                 f'cannot be deserialized: {exc}', throttle=True)
                    return
        else:
            msg = raw
        fast = self._state_reader
        if fast.read(msg):                  # well-formed and within the limits
            np.copyto(self.q_meas, fast.q)
            np.copyto(self.qd_meas, fast.qd)
        else:                               # the detailed check names the bad field
            try:
                self._check.read(msg)
            except BadInput as exc:
                self.states_rejected += 1
                self._reject(exc.field, exc.value, exc.reason, throttle=True)
                return
            np.copyto(self.q_meas, self._check.q)
            np.copyto(self.qd_meas, self._check.qd)
        self._state_ns = self._clock_handle.get_now().nanoseconds
        if not self.have_state:
            self.have_state = True
            self.ctl.reset(self.q_meas)
            self._event(f'first joint state: holding q = {np.round(self.q_meas, 4).tolist()}')

    def _on_path(self, msg) -> None:
        """Queue a path: serialized bytes (the raw subscription) or a nav_msgs/Path.

        The bytes are decoded in the worker (path_cdr, plain Python): rclpy's deserialisation
        would hold the GIL for ~40 ms per 829 poses and stop the 1 ms loop meanwhile.
        """
        self.paths_received += 1
        n = path_pose_count(msg) if isinstance(msg, bytes) else len(msg.poses)
        if n is not None and n > self.params['max_path_points']:   # cheap early rejection
            self._reject('len(Path.poses)', n,
                         f'more than max_path_points = {self.params["max_path_points"]}')
            return
        self._seq += 1
        self._next_job = ('path', self._seq, msg)
        self._prepared = None                     # a newer path supersedes a waiting one
        self._submit()

    def _submit(self) -> None:
        if self._next_job is None or (self._future is not None and not self._future.done()):
            return
        kind, seq, payload = self._next_job
        self._next_job = None
        known = tuple(k for k in (self._active_key, *self._done_keys) if k is not None)
        # the TCP _adopt would start from now (the worker builds the approach from it)
        q_from = self.ctl.z[:, 0] if self.state in _MOVING else self.q_meas
        tcp = self.kin.tcp(q_from) if self.have_state else None
        snapshot = dict(params=dict(self.params), known=known, tcp=tcp,
                        q_seed=self.ctl.z[:, 0].copy())
        self._future = self._pool.submit(kind, seq, payload, snapshot, self.frame_id)

    def _poll_worker(self) -> None:
        fut = self._future
        if fut is not None and fut.done():
            self._future = None
            try:
                result = fut.result()
            except BadInput as exc:
                self._reject(exc.field, exc.value, exc.reason)
                result = None
            except Exception as exc:  # noqa: BLE001 - any failure rejects the path only
                self._reject('Path', type(exc).__name__, str(exc))
                result = None
            if result is not None:
                self.trace.add(tt.WORKER, result.started_ns, int(result.check_time * NS_PER_S))
            if result is not None and result.error is not None:
                self._reject(*result.error)
                result = None
            if result is not None and result.seq == self._seq:
                if result.kind == 'duplicate':
                    self.duplicates += 1
                    self.log.info('ignored a Path identical to one already run '
                                  '(same stamps and positions)')
                elif result.kind == 'resume' and result.trajectory is None:
                    self._set_state(DONE, 'the interrupted path had nothing left')
                else:
                    self._prepared = result
            self._submit()
        if self._prepared is not None and self.have_state and not self.stale:
            prepared, self._prepared = self._prepared, None
            self._adopt(prepared)

    def _adopt(self, prep: Prepared) -> None:
        """Start (from rest: measured state) or preempt (moving: reference state) a path."""
        moving = self.state in _MOVING
        q_from = self.ctl.z[:, 0] if moving else self.q_meas
        tcp = self.kin.tcp(q_from)
        main = prep.trajectory
        first = main.path.start
        d = float(np.linalg.norm(first - tcp))
        if d > self.params['max_start_distance']:
            self._reject('Path.poses[0].pose.position', first.tolist(),
                         f'{d:.4g} m from the TCP > max_start_distance = '
                         f'{self.params["max_start_distance"]} m')
            return
        approach = None
        threshold = self.params['approach_threshold']
        if d > threshold:
            # the worker's approach, when it starts within approach_threshold of the TCP (the
            # CLIK term (19) removes such offsets); else built here (~0.7 ms)
            approach = prep.approach
            if approach is None or float(np.linalg.norm(approach.path.start - tcp)) > threshold:
                approach = build_approach(tcp, first, self.params)
        first_traj = approach if approach is not None else main
        if moving:
            self.ctl.follow(first_traj)
        else:
            q = np.clip(self.q_meas, self.robot.q_min, self.robot.q_max)
            qd = np.clip(self.qd_meas, -self.robot.qd_max, self.robot.qd_max)
            self.ctl.start(first_traj, q, qd)
        if self._active_key is not None:
            self._done_keys.append(self._active_key)
        if prep.key is not None:
            self._active_key = prep.key
        self._main = main
        self._resume = None
        self._settle_ticks = 0
        self._stall_ticks = 0
        self.paths_adopted += 1
        what = 'resumed the interrupted path' if prep.kind == 'resume' else (
            f'{"preempted by" if moving else "started"} a path of {prep.n_points} poses')
        approach_text = (f', approach {d:.3g} m in {approach.duration:.3g} s'
                         if approach is not None else '')
        self._set_state(APPROACH if approach is not None else TRACKING,
                        f'{what}: L = {main.length:.3g} m, T_tot = {main.duration:.3g} s'
                        f'{approach_text} (prepared in {prep.check_time * 1e3:.0f} ms)')

    def _record_stop(self, reason: str) -> None:
        z = self.ctl.z
        self.stop_records.append(dict(
            reason=reason, ticks=self.ticks, q=z[:, 0].copy(),
            qd=z[:, 1].copy() if self.ctl.order >= 2 else self.ctl.cmd.qd.copy(),
            sigma=self.ctl.cmd.sigma, s=self.ctl.cmd.s))

    def _set_state(self, state: str, why: str, level: str = 'info') -> None:
        if state != self.state:
            self.state = state
        self._event(f'state {state}: {why}', level)

    # ------------------------------------------------------------------ services
    def _stop_motion(self, why: str) -> bool:
        self._next_job = None
        self._prepared = None
        self._seq += 1                            # results still in the worker are dropped
        self._resume = None
        if self.state in (APPROACH, TRACKING) and self.ctl.trajectory is not None:
            self._record_stop(why)
            self.ctl.request_stop()
            self._settle_ticks = 0
            self._set_state(STOPPING, f'{why}: s ramps to 0 over {self.config.ik.stop_time} s')
            return True
        return False

    def _on_stop(self, request, response):
        moving = self._stop_motion('stop requested')
        response.success = True
        response.message = 'stopping along the path' if moving else f'not moving ({self.state})'
        return response

    def _on_cancel(self, request, response):
        moving = self._stop_motion('cancel requested')
        self._done_keys.clear()
        self._active_key = None
        response.success = True
        response.message = ('cancelled: stopping along the path' if moving
                            else f'cancelled (state {self.state})')
        return response

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        ik_changes, solver_changes, node_changes = {}, {}, {}
        for p in params:
            name, value = p.name, p.value
            if name.split('.', 1)[0] in ('ik', 'solver'):
                ptype, lo, hi = CORE_RANGES.get(name, (None, None, None))
                if lo is not None and not (lo <= value <= hi):
                    return SetParametersResult(successful=False,
                                               reason=f'{name} = {value!r} outside [{lo}, {hi}]')
                section, field = name.split('.', 1)
                if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
                    value = tuple(float(v) for v in value)
                (ik_changes if section == 'ik' else solver_changes)[field] = value
            elif name in NODE_PARAMETERS:
                ptype, _, lo, hi, _ = NODE_PARAMETERS[name]
                if lo is not None and not (isinstance(value, (int, float))
                                           and lo <= value <= hi):
                    return SetParametersResult(successful=False,
                                               reason=f'{name} = {value!r} outside [{lo}, {hi}]')
                node_changes[name] = value
        if ik_changes or solver_changes:
            try:
                config = replace(self.config, ik=replace(self.config.ik, **ik_changes),
                                 solver=replace(self.config.solver, **solver_changes))
            except (ConfigError, TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if self.state in _MOVING:
                names = ', '.join(f'{k} = {v!r}' for k, v in {**ik_changes,
                                                              **solver_changes}.items())
                return SetParametersResult(successful=False, reason=(
                    f'{names}: the IK can be reconfigured only at rest (state {self.state})'))
            self._pending_config = config
        self.params.update(node_changes)
        return SetParametersResult(successful=True)

    def _apply_config(self) -> None:
        config, self._pending_config = self._pending_config, None
        q = self.ctl.z[:, 0].copy()
        self.ctl = make_controller(self.kin, config.robot, config.ik, config.solver)
        self.ctl.warm_up(q)                   # a few ticks' work, at rest
        self.ctl.reset(q)
        self.config = config
        self._event(f'IK reconfigured: {config.ik}')

    # ------------------------------------------------------------------ the 1 ms loop
    def _supervise(self, now_ns: int) -> None:
        """Stale state, drift and phase changes; runs before each step."""
        ctl = self.ctl
        age = (now_ns - self._state_ns) / NS_PER_S
        if age > self.params['state_timeout']:
            if not self.stale:
                self.stale = True
                self._reject('joint_states', f'{age:.4g} s old',
                             f'no valid state for state_timeout = '
                             f'{self.params["state_timeout"]} s: braking')
                if self.state in (APPROACH, TRACKING) and self._main is not None:
                    sigma = ctl.cmd.sigma if self.state == TRACKING else 0.0
                    self._resume = (getattr(self._main, 'exact', self._main), sigma)
                if self.state in _MOVING:
                    self._record_stop('stale joint_states')
                    ctl.hold()
                    self._set_state(STOPPING, 'stale joint_states: braking at the '
                                    'acceleration limits', 'warn')
        elif self.stale:
            self.stale = False
            self._event('joint_states are back')
        if not self.stale and self.state in (APPROACH, TRACKING):
            np.subtract(self.q_meas, ctl.z[:, 0], out=self._gap)
            np.abs(self._gap, out=self._gap)
            if self._gap.max() > self.params['drift_tolerance']:
                name, gap = first_far_joint(self.q_meas, ctl.z[:, 0], self.joint_names)
                self._reject(f'JointState.position[{name}]', float(self.q_meas[
                    self.joint_names.index(name)]), f'{gap:.4g} rad from the reference > '
                    f'drift_tolerance = {self.params["drift_tolerance"]} rad: braking')
                self._record_stop('drift')
                ctl.hold()
                self._resume = None
                self._set_state(STOPPING, 'measured state drifted from the reference', 'warn')

        if self.state == TRACKING and not ctl.stop_requested \
                and ctl.cmd.sigma < self._main.duration:       # not while settling at the end
            self._watch_stall()

        state = self.state
        settle = int(round(SETTLE_TIME / self.T))
        if state == APPROACH and ctl.trajectory is not None \
                and ctl.cmd.sigma >= ctl.trajectory.duration:
            ctl.follow(self._main)
            self._set_state(TRACKING, 'approach done')
        elif state == TRACKING and ctl.cmd.sigma >= self._main.duration:
            self._settle_ticks += 1
            if ctl.done or self._settle_ticks > int(round(END_SETTLE_TIME / self.T)):
                rest = ctl.done
                e_ref, _ = self.task_errors()
                ctl.hold()
                if self._active_key is not None:
                    self._done_keys.append(self._active_key)
                    self._active_key = None
                self._set_state(DONE, f'end of the path reached (reference at rest: {rest}, '
                                f'TCP error {e_ref * 1e3:.3g} mm, '
                                f'{self._settle_ticks} ticks after T_tot)')
        elif state == STOPPING:
            if ctl.trajectory is not None:
                if ctl.s_cap <= 0.0:
                    self._settle_ticks += 1
                    if ctl.done or self._settle_ticks > settle:
                        e_ref, _ = self.task_errors()
                        self._event(f'stopped along the path (reference at rest: {ctl.done}, '
                                    f'TCP error {e_ref * 1e3:.3g} mm): holding')
                        if self.stop_records:
                            self.stop_records[-1]['path_error_at_hold'] = e_ref
                        ctl.hold()
            elif self._at_rest():
                self._main = None
                self._reset_pending = True
                self._set_state(IDLE, 'at rest, holding')
        elif state == IDLE and not self.stale:
            if self._reset_pending:
                self._reset_pending = False
                ctl.reset(self.q_meas)
            if self._resume is not None:
                self._seq += 1
                self._next_job = ('resume', self._seq, self._resume)
                self._resume = None
                self._submit()

    def _watch_stall(self) -> None:
        """Warn once when s stays below STALL_SCALING for stall_warning_time while tracking."""
        if self.ctl.cmd.s >= STALL_SCALING:
            self._stall_ticks = 0
            return
        self._stall_ticks += 1
        limit = self.params['stall_warning_time']
        if limit > 0.0 and self._stall_ticks == int(round(limit / self.T)):
            self.stall_warnings += 1
            cmd, main = self.ctl.cmd, self._main
            self._event(f'timing law stalled: s = {cmd.s:.3g} < {STALL_SCALING} for {limit:g} s '
                        f'at sigma = {cmd.sigma:.3g} of T_tot = {main.duration:.3g} s; the path '
                        f'may be too fast for this robot, or its bends for ik.preview = '
                        f'{self.config.ik.preview} (ik.preview scaled previews at the current '
                        f'rate, README)', 'warn')

    def _at_rest(self) -> bool:
        """Return True when the reference speed is below REST_SPEED (always true for r = 1)."""
        return self.ctl.order < 2 or float(np.max(np.abs(self.ctl.z[:, 1]))) <= REST_SPEED

    def _on_tick(self) -> None:
        t_start = time.perf_counter()
        t_ns = int(t_start * NS_PER_S)
        now_ns = self._clock_handle.get_now().nanoseconds
        flags = 0
        if self._last_tick_ns is not None:
            period_ns = now_ns - self._last_tick_ns
            period = period_ns / NS_PER_S
            self._win[3] += period
            self._win[4] = max(self._win[4], period)
            late = period > LATE_PERIOD_FACTOR * self.T
            self.late_periods += late
        else:
            late = False
            period_ns = 0
        self._last_tick_ns = now_ns
        if self._pending_config is not None and self.state not in _MOVING:
            self._apply_config()
            flags |= tt.F_CONFIG
        if self._future is not None:
            flags |= tt.F_WORKER_BUSY if not self._future.done() else tt.F_POLL
        n_events, n_adopted = self.event_count, self.paths_adopted
        self._poll_worker()
        if self.paths_adopted != n_adopted:
            flags |= tt.F_ADOPT
        if not self.have_state:
            self._status_work(math.inf)
            self.trace.add(tt.TICK, t_ns, time.perf_counter_ns() - t_ns, flags | tt.F_NO_STATE,
                           period_ns)
            return
        self._supervise(now_ns)
        try:
            cmd = self.ctl.step()
        except Exception as exc:  # noqa: BLE001 - never crash the loop: brake instead
            self.log.error(lambda e=exc: f'IK step failed ({e!r}): braking', throttle=1.0)
            self.ctl.hold()
            self._set_state(STOPPING, 'IK step failed', 'error')
            cmd = self.ctl.step()
        self.ticks += 1
        self._publish(cmd, now_ns)
        step = time.perf_counter() - t_start
        slow = step > self.T
        self.slow_steps += slow
        self.deadline_misses += late or slow
        self.step_time_max = max(self.step_time_max, step)
        w = self._win
        w[0] += 1
        w[1] += step
        w[2] = max(w[2], step)
        w[5] += cmd.solve_time                  # the IK step alone (PredictiveIK.step)
        w[6] = max(w[6], cmd.solve_time)
        if self.event_count != n_events:
            flags |= tt.F_EVENT
        self.trace.add(tt.TICK, t_ns, int(step * NS_PER_S), flags, period_ns)
        if self._status_stage:
            t0 = time.perf_counter_ns()
            stage = self._status_stage
            # a stage deferred for STATUS_MAX_WAIT ticks runs anyway (slow ticks all along)
            self._status_work(t_start + STATUS_BUDGET * self.T
                              if self._status_wait < STATUS_MAX_WAIT else math.inf)
            self._status_wait = self._status_wait + 1 if self._status_stage == stage else 0
            self.trace.span(tt.STATUS, t0)

    def _publish(self, cmd, now_ns: int) -> None:
        c3, b3, t3 = self._cmd3, self._bad3, self._tmp3
        c3[0], c3[1], c3[2] = cmd.q, cmd.qd, cmd.qdd
        np.less(c3, self._lo, out=b3)
        np.greater(c3, self._hi, out=t3)
        b3 |= t3
        if b3.any() or not math.isfinite(float(c3.sum())):
            self.guard_trips += 1
            self.log.error(lambda: f'command outside the limits or not finite: q = '
                                   f'{cmd.q.tolist()}, qd = {cmd.qd.tolist()}; holding the '
                                   'last command', throttle=1.0)
            self.ctl.hold()
            self.ctl.reset(self._last_q)
            if self.state in _MOVING:
                self._set_state(STOPPING, 'command guard tripped', 'error')
            c3[0], c3[1], c3[2] = self._last_q, 0.0, 0.0
            s, sigma = 0.0, 0.0
        else:
            np.copyto(self._last_q, cmd.q)
            s, sigma = cmd.s, cmd.sigma
        pv = self._point_views
        np.copyto(pv[0], c3[0])
        np.copyto(pv[1], c3[1])
        np.copyto(pv[2], c3[2])
        self._point_time.sec, self._point_time.nanosec = divmod(int(sigma * NS_PER_S + 0.5),
                                                                NS_PER_S)
        self._cmd_pub.publish(self._point)
        self._scaling.data = float(min(max(s, 0.0), 1.0))
        self._s_pub.publish(self._scaling)
        if self.params['publish_joint_trajectory']:
            self._traj_msg.header.stamp.sec, self._traj_msg.header.stamp.nanosec = divmod(
                now_ns, NS_PER_S)
            self._jt_pub.publish(self._traj_msg)
        self.commands_published += 1

    # ------------------------------------------------------------------ status
    def task_errors(self):
        """(|x(sigma) - x(q_ref)|, |x(sigma) - x(q_measured)|) [m], NaN without a path."""
        traj = self.ctl.trajectory
        if traj is None:
            return math.nan, math.nan
        x = np.zeros((1, 3))
        xd = np.zeros((1, 3))
        traj.evaluate(np.array([self.ctl.cmd.sigma]), x, xd)
        e_ref = float(np.linalg.norm(x[0] - self.kin.tcp(self.ctl.z[:, 0])))
        e_meas = float(np.linalg.norm(x[0] - self.kin.tcp(self.q_meas)))
        return e_ref, e_meas

    def status_values(self, errors=None) -> dict:
        """Return the status entries as a dict of strings -> values.

        Args:
            errors: (task error, measured task error) [m] already computed, else None.
        """
        ctl, w = self.ctl, self._win
        main = self._main
        progress = (min(ctl.cmd.sigma / main.duration, 1.0)
                    if main is not None and self.state in (TRACKING, STOPPING)
                    and ctl.trajectory is main else (1.0 if self.state == DONE else 0.0))
        e_ref, e_meas = self.task_errors() if errors is None else errors
        field, value, reason = self.last_rejected or ('', '', '')
        return {
            'state': self.state, 'progress': progress, 'sigma': ctl.cmd.sigma,
            't_tot': main.duration if main is not None else 0.0, 'scaling': ctl.cmd.s,
            'ik_status': ctl.cmd.status, 'task_error': e_ref, 'measured_task_error': e_meas,
            'solve_time_mean': w[1] / w[0] if w[0] else 0.0, 'solve_time_max': w[2],
            'ik_step_time_mean': w[5] / w[0] if w[0] else 0.0, 'ik_step_time_max': w[6],
            'solve_time_max_total': self.step_time_max,
            'tick_period_mean': w[3] / w[0] if w[0] else 0.0, 'tick_period_max': w[4],
            'ticks': self.ticks, 'deadline_misses': self.deadline_misses,
            'late_periods': self.late_periods, 'slow_steps': self.slow_steps,
            'solver_failures': ctl.stats.failures, 'brakes': ctl.stats.brakes,
            'guard_trips': self.guard_trips, 'stall_warnings': self.stall_warnings,
            'joint_states_stale': self.stale,
            'joint_states_rejected': self.states_rejected, 'rejected_inputs': len(
                self.rejections), 'last_rejected_field': field, 'last_rejected_value': value,
            'last_rejected_reason': reason,
            'path_pending': self._future is not None or self._prepared is not None,
        }

    def _on_status(self) -> None:
        """10 Hz timer: start a status message; the ticks build and publish it in stages."""
        if self._status_stage == 0:
            self._status_stage = 1
        if not self.have_state:        # no IK running: all at once
            self._status_work(math.inf)

    def _status_work(self, budget_end: float) -> None:
        """Run stages of the pending status while ``perf_counter() < budget_end`` [s].

        Stages (one ~0.1-0.2 ms piece each, so that a tick plus its piece stays within T):
        1 task errors (two TCP evaluations), 2 values and their strings (into the message
        built once), 3 publish, 4 garbage collection (young generations; all every
        GC_FULL_EVERY statuses).
        """
        while self._status_stage and time.perf_counter() < budget_end:
            stage = self._status_stage
            if stage == 1:
                self._status_errors = self.task_errors()
            elif stage == 2:
                self._fill_status(self.status_values(self._status_errors))
                self._win = _fresh_window()
            elif stage == 3:
                self._status_msg.header.stamp = self.get_clock().now().to_msg()
                self._status_pub.publish(self._status_msg)
                self._status_count += 1
            elif stage == 4 and self._gc_disabled:
                t0 = time.perf_counter_ns()
                gc.collect(0 if self._status_count % GC_FULL_EVERY else 2)
                self.trace.span(tt.GC, t0)
            self._status_stage = stage + 1 if stage < STATUS_STAGES else 0

    def _fill_status(self, values: dict) -> None:
        st = self._status_msg.status[0]
        if self.guard_trips or values['state'] == STOPPING and self.stale:
            st.level = DiagnosticStatus.ERROR if self.guard_trips else DiagnosticStatus.WARN
        elif self.stale or self._win[2] > self.T:
            st.level = DiagnosticStatus.WARN
        else:
            st.level = DiagnosticStatus.OK
        st.message = values['state']
        kvs = self._status_values
        if len(kvs) != len(values):        # first status: the KeyValues, built once
            kvs[:] = [KeyValue(key=k) for k in values]
            st.values = kvs
        for kv, v in zip(kvs, values.values()):
            kv.value = str(v)

    # ------------------------------------------------------------------ teardown
    def destroy_node(self):
        """Stop the worker, restore the GC and the switch interval, destroy the node."""
        if self.trace.size and self.trace_file:
            self.trace.save(self.trace_file)
        if self._pool is not None:
            self._pool.shutdown()
        if self._gc_disabled:
            self._gc_disabled = False
            gc.unfreeze()
            if self._gc_was_enabled:
                gc.enable()
        if self._switch_interval is not None:
            sys.setswitchinterval(self._switch_interval)
            self._switch_interval = None
        return super().destroy_node()


def build_parser() -> argparse.ArgumentParser:
    """Command line of ``ik_node``: everything else is a ROS parameter (``--ros-args -p``)."""
    return add_runtime_arguments(argparse.ArgumentParser(
        prog='ik_node', description=__doc__.split('\n')[0],
        epilog='parameters: config_file, frame_id, disable_gc, '
               + ', '.join(NODE_PARAMETERS) + ', ' + ', '.join(CORE_RANGES)))


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``ik_node`` executable."""
    opts = parse_cli(build_parser(), args)
    return run(IKNode, args, executor=opts.executor, cpus=parse_cpus(opts.cpus),
               rt_priority=opts.rt_priority)


if __name__ == '__main__':
    raise SystemExit(main())
