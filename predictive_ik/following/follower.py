"""The path-following state machine of the IK node, without ROS.

States (:class:`State`): ``idle`` (holding, no path), ``approach`` (straight line from the
current TCP to the path's first point), ``tracking``, ``stopping`` (stop request, stale state,
drift: braking or stopping along the path), ``done`` (end reached, holding).

* A path starts from the measured state (``ctl.start``) when at rest, and preempts the current
  one from the reference state (``ctl.follow``) when moving; its approach, when the start is
  farther than ``approach_threshold``, is a separate trajectory, after which the controller
  follows the path from its current reference state.
* Joint-state gaps (no valid state for ``state_timeout``): while approaching or tracking, s
  ramps down along the path at 1 / ik.stop_time (the TCP stays on the path, within the
  limits); when the states return the ramp goes back up and the path goes on (a counted
  ``state_gap``); the time the loop itself did not run (late ticks) does not count in the
  state's age. A gap beyond ``state_brake_timeout`` brakes the reference at the
  acceleration limits (``ctl.hold``, a ``state_stop``); the interrupted path resumes from where
  it stopped when the state returns (:meth:`PathFollower.supervise` returns the resume job).
* Drift: the measured/reference gap of joint j is expected within
  ``tol_j = drift_tolerance + a_j + l_j`` [rad]. ``a_j = sum |qd_ref_j| T`` over the ticks
  since the newest state (the reference's travel the measurement cannot show yet); when a
  state arrives, ``l_j = max(l_j, a_j)`` (a robot that stalled with its states lags by what
  the reference travelled meanwhile), and a late tick of length P sets
  ``l_j = max(l_j, |qd_ref_j| (P - T))`` (the robot's controller continued the last command
  meanwhile); ``l_j`` decays with the time constant of the robot's position loop,
  3 / (2 pi ``tracking_bandwidth``). Both are radians: a reference that slows down after a
  stall does not shrink the lag the robot still has to make up.
  An excess resynchronises the reference to the measured state (``ctl.reset`` of z from
  q + qd age and qd, clipped to the limits and to the viable speeds (23)-(24); trajectory,
  sigma and s kept; a counted ``drift_excess``): the robot's controller then has no gap to
  catch up with, and the CLIK term (19) brings the TCP back to the path. s is held at 0 (the
  reference stays at its path point) until the gap has stayed within its bound for
  ``drift_time``, then ramps back up. The path is braked and dropped (``drift_stop``) when
  the gap exceeds ``drift_abort`` (a collision), when it is over its bound again within
  ``RESYNC_HOLDOFF`` of a resynchronisation (the measurement does not follow its own
  reference: an offset, a blocked joint), or after more than ``RESYNC_BUDGET``
  resynchronisations within about ``RESYNC_LEAK`` each in which the farthest joint moved
  slower than its reference (it does not follow: a dead joint; a joint faster than its
  reference is catching up, as a P-PI loop overshoots after a stall). After a drift stop a
  new path may also start within ``max_start_distance`` of the dropped path's start (the
  same path sent again is approached from where the robot stopped).
* Stall of the timing law: s < STALL_SCALING for ``stall_warning_time`` while tracking gets one
  warning; the motion goes on.

The follower owns the controller calls; the caller (the ROS node) feeds it measured states,
calls :meth:`supervise` before each ``ctl.step()`` and hands it prepared paths.
"""
from collections import deque
import enum
import math
from typing import Callable, Optional

import numpy as np

from predictive_ik.following.joint_state import first_far_joint

#: Below this s the timing law counts as stalled [-] (see stall_warning_time).
STALL_SCALING = 0.05
#: Reference speed below which the reference is at rest [rad/s] (the core's done test).
REST_SPEED = 1e-4
#: After the end of a path, at most this long for the reference to come to rest with the TCP
#: held at the end point before braking in joint space (ctl.hold) [s].
END_SETTLE_TIME = 1.0
#: After a stop ramp has brought s to 0, at most this long for the reference to come to rest
#: (TCP held on the path) before braking in joint space (ctl.hold) [s]. Short: with s = 0
#: the elbow-height task of the core still moves the arm in the null space.
SETTLE_TIME = 0.2
#: A tick whose period exceeds this multiple of T counts as a tick gap (the loop stalled) [-].
TICK_GAP_FACTOR = 10.0
#: An excess this soon after a resynchronisation stops the path [s] (module doc).
RESYNC_HOLDOFF = 0.005
#: Resynchronisations of a joint slower than its reference allowed in a leaky count that loses
#: one every RESYNC_LEAK [-], [s]: a starved sim needed up to 3 (test_following_stalls), a dead
#: joint asks again every 0.2-0.3 s (stopped after 1-2 s).
RESYNC_BUDGET = 6
RESYNC_LEAK = 1.0
#: Rejected inputs, events and stop records kept [-].
HISTORY = 100
NS_PER_S = 1_000_000_000


class State(enum.StrEnum):
    """States of the path following (their values are the status strings)."""

    IDLE = 'idle'
    APPROACH = 'approach'
    TRACKING = 'tracking'
    STOPPING = 'stopping'
    DONE = 'done'


MOVING = (State.APPROACH, State.TRACKING, State.STOPPING)


class RecordingLog:
    """A logger for use without ROS: keeps ``(level, text)`` lines (``info/warn/error``)."""

    def __init__(self):
        """Start with no lines."""
        self.lines = []

    def _add(self, level, text, throttle=0.0):
        self.lines.append((level, text() if callable(text) else text))
        return True

    def info(self, text, throttle: float = 0.0) -> bool:
        """Keep an INFO line (``text`` a string or a callable returning one)."""
        return self._add('info', text)

    def warn(self, text, throttle: float = 0.0) -> bool:
        """Keep a WARN line."""
        return self._add('warn', text)

    def error(self, text, throttle: float = 0.0) -> bool:
        """Keep an ERROR line."""
        return self._add('error', text)


class PathFollower:
    """State machine around a controller (``make_controller``): states, safety, paths.

    Args:
        ctl: the controller (start, follow, hold, reset, request_stop, step, z, cmd).
        kin: Kinematics of the robot (TCP of the reference and of the measured state).
        robot: RobotConfig (limits, joint names).
        params: live dict of the run-time parameters (approach_speed, approach_threshold,
            max_start_distance, drift_tolerance, drift_abort, drift_time, tracking_bandwidth,
            state_timeout, state_brake_timeout, stall_warning_time); the caller may change
            its values between ticks.
        log: a logger with info/warn/error(text or callable, throttle=0) (TickLogger in the
            node, :class:`RecordingLog` without ROS).
        build_approach: (tcp, start, params) -> approach trajectory or None.
        preview: ``ik.preview`` named in the stall warning.
    """

    def __init__(self, ctl, kin, robot, params: dict, log, build_approach: Callable,
                 preview: str = ''):
        """Start idle, without a measured state."""
        self.ctl, self.kin, self.robot, self.params, self.log = ctl, kin, robot, params, log
        self.build_approach = build_approach
        self.preview = preview
        self.T = ctl.T
        self.joint_names = tuple(robot.joints)
        n = len(self.joint_names)
        self.state = State.IDLE
        self.have_state = False
        self.stale = False
        self.q_meas = np.zeros(n)
        self.qd_meas = np.zeros(n)
        self.state_ns = 0
        self.main = None                 # the path being run (after its approach)
        self.active_key = None
        self.done_keys = deque(maxlen=8)
        self.rejections = deque(maxlen=HISTORY)
        self.last_rejected = None
        self.events = deque(maxlen=HISTORY)
        self.event_count = 0
        #: reference state when a stop began: dict(reason, ticks, q, qd, sigma, s)
        self.stop_records = deque(maxlen=HISTORY)
        self.stall_warnings = 0
        self.paths_adopted = 0
        self.states_rejected = 0
        self.ticks = 0
        self._gap = np.zeros(n)
        self._tol = np.zeros(n)
        self._speed = np.zeros(n)
        self._travel = np.zeros(n)        # a_j: reference travel since the newest state [rad]
        self._lag = np.zeros(n)           # l_j: decaying lag after a stall [rad]
        self._sync_q = np.zeros(n)
        self._sync_qd = np.zeros(n)
        #: gap events (status): state gaps ridden through, state stops (braked), brief drift
        #: excesses, drift stops, tick gaps (the loop stalled)
        self.state_gaps = self.state_stops = self.drift_excess = self.drift_stops = 0
        self.tick_gaps = 0
        self._stale_braked = False
        self._stale_since = 0
        self._episode = False             # s slowed after an excess (module doc)
        self._excess_tick = 0             # tick of the last excess
        self._resync_tick = None          # tick of the last resynchronisation
        self._resyncs = 0.0               # leaky count of resynchronisations
        self._dropped_start = None        # first point [m] of a path dropped by a drift stop
        self._origin_start = None         # first point [m] of the path run (not its rest)
        self._away_ns = 0                 # time the loop itself lost since the newest state
        self._settle_ticks = 0
        self._stall_ticks = 0
        self._reset_pending = False
        self._resume = None              # (trajectory, sigma) after a stale stop

    # ------------------------------------------------------------------ records
    def reject(self, field: str, value, reason: str, throttle: float = 0.0) -> None:
        """Record and log a rejected input (WARN naming the field and the value)."""
        self.last_rejected = (field, value, reason)
        self.rejections.append(self.last_rejected)
        # a callable: the line is not even formatted when throttled
        self.log.warn(lambda: f'rejected {field} = {value!r}: {reason}', throttle=throttle)

    def event(self, text: str, level: str = 'info') -> None:
        """Record and log a state change or a stop."""
        self.events.append(text)
        self.event_count += 1
        getattr(self.log, level)(text)

    def set_state(self, state: State, why: str, level: str = 'info') -> None:
        """Enter ``state`` (an event 'state <name>: why')."""
        self.state = state
        self.event(f'state {state.value}: {why}', level)

    def record_stop(self, reason: str) -> None:
        """Keep the reference state at the start of a stop (stop_records)."""
        z, ctl = self.ctl.z, self.ctl
        self.stop_records.append(dict(
            reason=reason, ticks=self.ticks, q=z[:, 0].copy(),
            qd=z[:, 1].copy() if ctl.order >= 2 else ctl.cmd.qd.copy(),
            sigma=ctl.cmd.sigma, s=ctl.cmd.s))

    # ------------------------------------------------------------------ inputs
    def measured(self, q, qd, now_ns: int) -> None:
        """Accept a valid measured state q [rad], qd [rad/s] received at ``now_ns`` [ns]."""
        np.copyto(self.q_meas, q)
        np.copyto(self.qd_meas, qd)
        self.state_ns = now_ns
        self._away_ns = 0
        np.maximum(self._lag, self._travel, out=self._lag)
        self._travel.fill(0.0)
        if not self.have_state:
            self.have_state = True
            self.ctl.reset(self._within_limits())
            self.event(f'first joint state: holding q = {np.round(self.q_meas, 4).tolist()}')

    def _within_limits(self):
        """Return the measured q clipped to the joint limits [rad] (a reference state)."""
        return np.clip(self.q_meas, self.robot.q_min, self.robot.q_max)

    @property
    def moving(self) -> bool:
        """True in approach, tracking and stopping."""
        return self.state in MOVING

    def start_tcp(self):
        """TCP [m] a new path would start from now (reference when moving, else measured)."""
        return self.kin.tcp(self.ctl.z[:, 0] if self.moving else self.q_meas)

    def known_keys(self) -> tuple:
        """Keys of the path being run and of the last ones run (duplicates are ignored)."""
        return tuple(k for k in (self.active_key, *self.done_keys) if k is not None)

    def start_anchors(self) -> tuple:
        """Points [m] a new path may start within max_start_distance of (module doc)."""
        tcp = self.start_tcp()
        return (tcp,) if self._dropped_start is None else (tcp, self._dropped_start)

    def can_adopt(self) -> bool:
        """Return True when a prepared path can start now (a valid, fresh measured state)."""
        return self.have_state and not self.stale

    def adopt(self, main, approach=None, key=None, what: str = 'started a path',
              check_time: float = 0.0, resume: bool = False) -> bool:
        """Start (from rest: measured state) or preempt (moving: reference state) a path.

        Args:
            main: the path's trajectory (a SampledTrajectory for the 1 ms path).
            approach: an approach prepared beforehand (used when it starts within
                approach_threshold of the TCP), else built here when needed.
            key: identity of the path (duplicates of it are ignored later).
            what: text of the event ('started ...', 'resumed ...').
            check_time: preparation time [s], for the event.
            resume: the rest of an interrupted path (accepted wherever it starts: the path
                was, and the robot stopped on it or on its approach).

        Returns:
            False when a new path starts farther than max_start_distance (rejected).
        """
        moving = self.moving
        tcp = self.start_tcp()
        first = main.path.start
        d = float(np.linalg.norm(first - tcp))
        p = self.params
        if not resume and min(float(np.linalg.norm(first - a)) for a in self.start_anchors()) \
                > p['max_start_distance']:
            self.reject('Path.poses[0].pose.position', first.tolist(),
                        f'{d:.4g} m from the TCP > max_start_distance = '
                        f'{p["max_start_distance"]} m')
            return False
        if d > p['approach_threshold']:
            # the worker's approach, when it starts within approach_threshold of the TCP (the
            # CLIK term (19) removes such offsets); else built here (~0.7 ms)
            if approach is None or float(np.linalg.norm(approach.path.start - tcp)) \
                    > p['approach_threshold']:
                approach = self.build_approach(tcp, first, p)
        else:
            approach = None
        first_traj = approach if approach is not None else main
        if moving:
            self.ctl.follow(first_traj)
        else:
            r = self.robot
            self.ctl.start(first_traj, np.clip(self.q_meas, r.q_min, r.q_max),
                           np.clip(self.qd_meas, -r.qd_max, r.qd_max))
        if self.active_key is not None:
            self.done_keys.append(self.active_key)
        if key is not None:
            self.active_key = key
        self.main = main
        self._resume = None
        self._dropped_start = None
        if not resume:
            self._origin_start = main.path.start.copy()
        self._episode = False
        if not moving:                        # the reference is the measured state
            self._travel.fill(0.0)
            self._lag.fill(0.0)
            self._resync_tick = None
            self._resyncs = 0.0
        self._settle_ticks = 0
        self._stall_ticks = 0
        self.paths_adopted += 1
        if moving and what.startswith('started'):
            what = 'preempted by' + what[len('started'):]
        approach_text = (f', approach {d:.3g} m in {approach.duration:.3g} s'
                         if approach is not None else '')
        self.set_state(State.APPROACH if approach is not None else State.TRACKING,
                       f'{what}: L = {main.length:.3g} m, T_tot = {main.duration:.3g} s'
                       f'{approach_text} (prepared in {check_time * 1e3:.0f} ms)')
        return True

    def nothing_to_resume(self) -> None:
        """End in done: a resume job found nothing left of the interrupted path."""
        self.set_state(State.DONE, 'the interrupted path had nothing left')

    def stop(self, why: str) -> bool:
        """Stop along the path (s ramps to 0 over ik.stop_time); False when not moving."""
        self._resume = None
        if self.state in (State.APPROACH, State.TRACKING) and self.ctl.trajectory is not None:
            self.record_stop(why)
            self.ctl.request_stop()
            self._settle_ticks = 0
            self.set_state(State.STOPPING,
                           f'{why}: s ramps to 0 over {self.ctl.cfg.stop_time} s')
            return True
        return False

    def cancel(self, why: str = 'cancel requested') -> bool:
        """Stop, and forget the paths already run (the same Path is accepted again)."""
        moving = self.stop(why)
        self.done_keys.clear()
        self.active_key = None
        return moving

    def brake(self, why: str, level: str = 'error') -> None:
        """Brake in joint space at the acceleration limits (a failed step, a guard trip)."""
        self.ctl.hold()
        if self.moving:
            self.set_state(State.STOPPING, why, level)

    # ------------------------------------------------------------------ the 1 ms loop
    def supervise(self, now_ns: int, period_ns: int = 0):
        """Joint-state gaps, drift and phase changes; call before each ``ctl.step()``.

        Args:
            now_ns: the tick's time [ns] (the clock of :meth:`measured`).
            period_ns: time since the previous tick [ns] (0: unknown).

        Returns:
            (trajectory, sigma [s]) of an interrupted path to resume now (the caller prepares
            the rest of it and calls :meth:`adopt`), else None.
        """
        ctl, p, T = self.ctl, self.params, self.T
        self.ticks += 1
        speed = self._speed
        np.abs(ctl.z[:, 1] if ctl.order >= 2 else ctl.cmd.qd, out=speed)
        self._lag *= math.exp(-T * 2.0 * math.pi * p['tracking_bandwidth'] / 3.0)
        if period_ns > TICK_GAP_FACTOR * T * NS_PER_S:
            self.tick_gaps += 1
            # the robot's controller continued the last command while this loop did not run
            lost = self._gap
            np.multiply(speed, period_ns / NS_PER_S - T, out=lost)
            np.maximum(self._lag, lost, out=self._lag)
        travel = self._gap
        np.multiply(speed, T, out=travel)
        self._travel += travel
        if period_ns > T * NS_PER_S:
            self._away_ns += period_ns - int(T * NS_PER_S)
        # the states that arrived while this loop did not run are still queued: the time the
        # loop itself lost does not count against them
        age = max(0, now_ns - self.state_ns - self._away_ns) / NS_PER_S
        slow = False
        if age > p['state_timeout']:
            slow = self._state_gap(age)
        elif self.stale:
            self.stale, self._stale_braked = False, False
            gap = (now_ns - self._stale_since) / NS_PER_S + p['state_timeout']
            self.event(f'joint_states are back after {gap:.3g} s')
        if not self.stale and self.state in (State.APPROACH, State.TRACKING):
            slow = self._check_drift(age) or slow
        self._pace(slow)
        if self.state == State.TRACKING and not ctl.stop_requested \
                and ctl.cmd.sigma < self.main.duration:       # not while settling at the end
            self._watch_stall()
        return self._advance()

    def _state_gap(self, age: float) -> bool:
        """Handle a stale state: slow down (returns True), brake beyond state_brake_timeout."""
        ctl, p = self.ctl, self.params
        if not self.stale:
            self.stale, self._stale_since = True, self.state_ns + int(
                p['state_timeout'] * NS_PER_S)
            if self.moving:
                self.state_gaps += 1
                self.reject('joint_states', f'{age:.4g} s old',
                            f'no valid state for state_timeout = {p["state_timeout"]} s: '
                            'slowing down along the path')
            else:
                self.log.info(f'no valid joint_states for {age:.4g} s (at rest)', throttle=1.0)
        if self.moving and not self._stale_braked and age > p['state_brake_timeout']:
            self._stale_braked = True
            self.state_stops += 1
            if self.state in (State.APPROACH, State.TRACKING) and self.main is not None:
                sigma = ctl.cmd.sigma if self.state == State.TRACKING else 0.0
                self._resume = (getattr(self.main, 'exact', self.main), sigma)
            self.reject('joint_states', f'{age:.4g} s old',
                        f'no valid state for state_brake_timeout = '
                        f'{p["state_brake_timeout"]} s: braking')
            self.record_stop('stale joint_states')
            ctl.hold()
            self.set_state(State.STOPPING, 'stale joint_states: braking at the acceleration '
                           'limits', 'warn')
        return self.state in (State.APPROACH, State.TRACKING)

    def _check_drift(self, age: float) -> bool:
        """Compare the measured gap with its expected bound; True = slow down (module doc)."""
        ctl, p, gap, tol, T = self.ctl, self.params, self._gap, self._tol, self.T
        np.subtract(self.q_meas, ctl.z[:, 0], out=gap)
        np.abs(gap, out=gap)
        np.add(self._travel, self._lag, out=tol)
        tol += p['drift_tolerance']
        worst = float(gap.max())
        np.subtract(gap, tol, out=tol)
        excess = float(tol.max())
        self._resyncs = max(0.0, self._resyncs - T / RESYNC_LEAK)
        if excess <= 0.0:
            if self._episode and (self.ticks - self._excess_tick) * T >= p['drift_time']:
                self._episode = False              # followed for drift_time: over
            return self._episode
        self._excess_tick = self.ticks
        j = int(np.argmax(tol))
        # a joint slower than its reference does not follow (stuck, starved); one faster than
        # it is catching up (it overshoots): only the first kind counts against the budget
        stuck = abs(float(self.qd_meas[j])) < float(self._speed[j])
        since = math.inf if self._resync_tick is None else (self.ticks - self._resync_tick) * T
        if worst > p['drift_abort']:
            why = f'> drift_abort = {p["drift_abort"]} rad'
        elif since < RESYNC_HOLDOFF:
            why = (f'over drift_tolerance = {p["drift_tolerance"]} rad + the expected lag '
                   f'{since:.3g} s after resynchronising the reference to it')
        elif stuck and self._resyncs + 1.0 > RESYNC_BUDGET:
            why = (f'over drift_tolerance = {p["drift_tolerance"]} rad + the expected lag, '
                   f'{RESYNC_BUDGET + 1} resynchronisations within about '
                   f'{RESYNC_LEAK * RESYNC_BUDGET:g} s')
        else:
            self._resync(age, excess, stuck)
            return True
        name, value = first_far_joint(self.q_meas, ctl.z[:, 0], self.joint_names)
        self.reject(f'JointState.position[{name}]',
                    float(self.q_meas[self.joint_names.index(name)]),
                    f'{value:.4g} rad from the reference {why}: braking')
        self.drift_stops += 1
        self._episode = False
        self.record_stop('drift')
        ctl.hold()
        self._resume = None
        self._dropped_start = self._origin_start    # the same path may be sent again
        self.active_key = None
        self.set_state(State.STOPPING, 'measured state drifted from the reference', 'warn')
        return False

    def _resync(self, age: float, excess: float, stuck: bool) -> None:
        """Start a drift episode: the reference state becomes the measured one (module doc)."""
        ctl, r = self.ctl, self.robot
        self.drift_excess += 1
        self._episode = True
        self._resync_tick = self.ticks
        self._resyncs += stuck
        name, value = first_far_joint(self.q_meas, ctl.z[:, 0], self.joint_names)
        q, qd = self._sync_q, self._sync_qd
        np.multiply(self.qd_meas, age, out=q)
        q += self.q_meas
        np.clip(q, r.q_min, r.q_max, out=q)
        np.clip(self.qd_meas, -r.qd_max, r.qd_max, out=qd)
        if ctl.order >= 2:        # a viable state: it can brake before q's limits, (23)-(24)
            alpha, beta, gamma, delta = ctl.limits.viability()
            np.minimum(qd, alpha * q + beta, out=qd)
            np.maximum(qd, gamma * q + delta, out=qd)
        ctl.reset(q, qd if ctl.order >= 2 else None)
        ctl.s_cap = 0.0                    # hold on the path until the robot follows
        self._travel.fill(0.0)
        self._lag.fill(0.0)
        self.log.warn(f'measured {name} {value:.4g} rad from the reference, {excess:.3g} rad '
                      'over its expected gap: reference resynchronised to the measured state, '
                      'slowing down', throttle=1.0)

    def _pace(self, slow: bool) -> None:
        """Ramp the scaling cap down (slow) or back up at 1 / ik.stop_time [1/s]."""
        ctl = self.ctl
        if ctl.trajectory is None or ctl.stop_requested:
            return
        rate = self.T / ctl.cfg.stop_time
        if slow:
            ctl.s_cap = max(0.0, ctl.s_cap - rate)
        elif ctl.s_cap < 1.0:
            ctl.s_cap = min(1.0, ctl.s_cap + rate)

    def _advance(self):
        """Phase changes: approach -> tracking -> done, stopping -> idle, resume."""
        ctl, state = self.ctl, self.state
        if state == State.APPROACH and ctl.trajectory is not None \
                and ctl.cmd.sigma >= ctl.trajectory.duration:
            ctl.follow(self.main)
            self.set_state(State.TRACKING, 'approach done')
        elif state == State.TRACKING and ctl.cmd.sigma >= self.main.duration:
            self._settle_ticks += 1
            if ctl.done or self._settle_ticks > int(round(END_SETTLE_TIME / self.T)):
                rest = ctl.done
                e_ref, _ = self.task_errors()
                ctl.hold()
                if self.active_key is not None:
                    self.done_keys.append(self.active_key)
                    self.active_key = None
                self.set_state(State.DONE, f'end of the path reached (reference at rest: '
                               f'{rest}, TCP error {e_ref * 1e3:.3g} mm, '
                               f'{self._settle_ticks} ticks after T_tot)')
        elif state == State.STOPPING:
            if ctl.trajectory is not None:
                if ctl.s_cap <= 0.0:
                    self._settle_ticks += 1
                    if ctl.done or self._settle_ticks > int(round(SETTLE_TIME / self.T)):
                        e_ref, _ = self.task_errors()
                        self.event(f'stopped along the path (reference at rest: {ctl.done}, '
                                   f'TCP error {e_ref * 1e3:.3g} mm): holding')
                        if self.stop_records:
                            self.stop_records[-1]['path_error_at_hold'] = e_ref
                        ctl.hold()
            elif self.at_rest():
                self.main = None
                self._reset_pending = True
                self.set_state(State.IDLE, 'at rest, holding')
        elif state == State.IDLE and not self.stale:
            if self._reset_pending:
                self._reset_pending = False
                ctl.reset(self._within_limits())   # a measurement may exceed them by the slack
            if self._resume is not None:
                resume, self._resume = self._resume, None
                return resume
        return None

    def _watch_stall(self) -> None:
        """Warn once when s stays below STALL_SCALING for stall_warning_time while tracking."""
        cmd = self.ctl.cmd
        if cmd.s >= STALL_SCALING:
            self._stall_ticks = 0
            return
        self._stall_ticks += 1
        limit = self.params['stall_warning_time']
        if limit > 0.0 and self._stall_ticks == int(round(limit / self.T)):
            self.stall_warnings += 1
            self.event(f'timing law stalled: s = {cmd.s:.3g} < {STALL_SCALING} for {limit:g} s '
                       f'at sigma = {cmd.sigma:.3g} of T_tot = {self.main.duration:.3g} s; the '
                       f'path may be too fast for this robot, or its bends for ik.preview = '
                       f'{self.preview} (the experiment switch scaled aims every instant '
                       "where the plan goes: docs/motion_quality.md, the preview's rate)",
                       'warn')

    def at_rest(self) -> bool:
        """Return True when the reference speed is below REST_SPEED (always for r = 1)."""
        return self.ctl.order < 2 or float(np.max(np.abs(self.ctl.z[:, 1]))) <= REST_SPEED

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

    def progress(self) -> float:
        """Return sigma / T_tot of the path being run [0, 1] (1 when done, 0 when idle)."""
        main, ctl = self.main, self.ctl
        if main is not None and self.state in (State.TRACKING, State.STOPPING) \
                and ctl.trajectory is main:
            return min(ctl.cmd.sigma / main.duration, 1.0)
        return 1.0 if self.state == State.DONE else 0.0

    def values(self) -> dict:
        """Return the follower's status entries (state, progress, ..., last rejection)."""
        cmd, main, ctl = self.ctl.cmd, self.main, self.ctl
        field, value, reason = self.last_rejected or ('', '', '')
        return {'state': self.state.value, 'progress': self.progress(), 'sigma': cmd.sigma,
                't_tot': main.duration if main is not None else 0.0, 'scaling': cmd.s,
                'ik_status': cmd.status, 'solver_failures': ctl.stats.failures,
                'brakes': ctl.stats.brakes,
                'torque_limited_brakes': ctl.stats.torque_limited_brakes,
                'torque_releases': ctl.stats.torque_releases,
                'stall_warnings': self.stall_warnings,
                'joint_states_stale': self.stale, 'joint_states_rejected': self.states_rejected,
                'rejected_inputs': len(self.rejections), 'last_rejected_field': field,
                'last_rejected_value': value, 'last_rejected_reason': reason,
                'state_gaps': self.state_gaps, 'state_stops': self.state_stops,
                'drift_excess': self.drift_excess, 'drift_stops': self.drift_stops,
                'tick_gaps': self.tick_gaps}

    @property
    def resume_pending(self) -> Optional[tuple]:
        """The interrupted path waiting for the state to return, or None."""
        return self._resume
