"""``sim_node`` (node ``mujoco_sim``): the MuJoCo robot under its P-PI loop, stepped at 1 kHz.

Each tick (``sim.timestep``, 1 ms) steps :class:`predictive_ik.sim.MujocoPlant` once with the
joint reference of the last command (continued over missed ones, below) and publishes:

* ``joint_states`` (sensor_msgs/JointState, every tick): measured q [rad], qd [rad/s] and the
  applied torque [N m] as effort, joints in URDF order;
* ``mujoco_sim/tcp_pose`` (geometry_msgs/PoseStamped, every ``tcp_pose_decimation`` ticks):
  the simulated TCP in frame ``frame_id``;
* ``/clock`` (rosgraph_msgs/Clock, every tick) when ``publish_clock`` is true; header stamps
  are then simulated time, otherwise the node clock.

It subscribes ``predictive_ik/joint_command`` (trajectory_msgs/JointTrajectoryPoint: positions,
velocities, accelerations = q_ref, qd_ref, qdd_ref, URDF order). A tick without a new command
continues the last one at its velocity, as a robot controller interpolates between setpoints:
``a`` ticks after it, q = clip(q_ref + a T qd_ref, q_min, q_max), qd = qd_ref, qdd = 0. Holding
q_ref instead lets the position error grow over missed commands, and the P term drives the
joint past its speed limit when they resume: iiwa_3 at 1.57 rad/s with 30 ms of commands
missing reached 1.86 rad/s held (qd_max 1.74), 1.565 continued (test_ros_sim_node); in a
real-time benchmark run the IK node measured it at 2.66 rad/s 0.1 s after a 20 ms gap in the
joint states. ``command_timeout`` 0 holds the command as it is. Once no command has arrived for
``command_timeout`` [s] the reference brakes to rest at ``robot.qdd_max`` and holds there
(:func:`continue_command`); a reference that stopped dead at once had the P-PI loop brake at
its torque limits, and the coupled arm swung planar_2 to 3.3 qd_max (test_following_stalls).
The loop's velocity command is clamped to DRIVE_SPEED_FACTOR qd_max, as a drive's speed limit.
Before the first command the reference is ``robot.q_home``.

Pacing: with ``realtime_factor`` f > 0, a 1-period timer runs as many ticks as the wall clock
(monotonic) asks for, ``floor(f * elapsed / timestep)`` in all; a backlog above
``MAX_LAG_TICKS`` is dropped (logged) instead of being caught up. f = 0 steps as fast as the
executor allows (use ``publish_clock`` and ``use_sim_time`` in the other nodes then).

Tick cost (1 kHz): the JointState is built once; its position, velocity and effort fields are
``array('d')`` buffers that numpy views write in place (no setter, no allocation), the stamp
comes from the clock handle (no ``rclpy.time.Time`` per tick), and a command is copied from
zero-copy views of its ``array('d')`` fields (the detailed validation of
``trajectory_point_to_arrays`` runs only when a length or a value is wrong).
"""
import argparse
import array
from dataclasses import replace
import math
import time
from typing import Optional, Sequence

from geometry_msgs.msg import PoseStamped
import mujoco
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from predictive_ik.config import load_config
from predictive_ik.errors import InputError, PredictiveIKError
from predictive_ik.ros import parameters as schema
from predictive_ik.ros.conversions import ns_to_time, trajectory_point_to_arrays
from predictive_ik.ros.runner import (add_runtime_arguments, parse_cli, qos_profile, run,
                                      runtime_options)
from predictive_ik.ros.tick_log import TickLogger
from predictive_ik.ros.topics import CLOCK, JOINT_COMMAND, JOINT_STATES, TCP_POSE
from predictive_ik.sim import robot_plant
from predictive_ik.sim.plant import TCP_SITE

NODE_NAME = 'mujoco_sim'
NS_PER_S = 1_000_000_000
# defaults and ranges of the parameters: ros/parameters.py (SIM_NODE; command_timeout 50 ms =
# 50 IK periods: the IK node is clearly gone)
#: The drive's speed limit, a multiple of robot.qd_max [-]: the P-PI loop's velocity command
#: is clamped to it (PPIController.qd_limit). Tracking never reaches it (qd_ref <= qd_max and
#: a millirad lag); after a stall of this process it bounds the catch-up.
DRIVE_SPEED_FACTOR = 1.2
#: Largest backlog [ticks] caught up at once; a longer stall is dropped, not replayed.
MAX_LAG_TICKS = 100
#: Ticks run per timer callback when realtime_factor = 0 (keeps the executor responsive).
FAST_TICKS_PER_CALLBACK = 10
#: Queue depths [messages]: commands keep the newest only; 1 kHz measurements get room for
#: the catch-up bursts of the pacing (up to MAX_LAG_TICKS) so that recorders lose none.
COMMAND_DEPTH = 10
STATE_DEPTH = 100


def continue_command(q_ref, qd_ref, t: float, timeout: float, qdd_max, q_min, q_max, out,
                     scratch):
    """Return the reference t [s] after the last command (q_ref, qd_ref): continued, braked.

    Up to ``timeout``: q = q_ref + t qd_ref, qd = qd_ref, qdd = 0. After it, each joint brakes
    at its qdd_max a_j = sign(qd_j) qdd_max_j for tau_j = min(t - timeout, |qd_j| / qdd_max_j):
    q += tau_j (qd_j - a_j tau_j / 2), qd = qd_j - a_j tau_j, qdd = -a_j while braking, then
    rest. q is clipped to [q_min, q_max].

    Args:
        out: (q, qd, qdd) arrays written in place.
        scratch: three float arrays and one bool array of the joints' size.
    """
    q, qd, qdd = out
    a, tau, tmp, done = scratch
    np.multiply(qd_ref, min(t, timeout), out=q)
    q += q_ref
    np.copyto(qd, qd_ref)
    qdd.fill(0.0)
    t_brake = t - timeout
    if t_brake > 0.0:
        np.abs(qd_ref, out=tau)
        tau /= qdd_max                            # time to rest [s]
        np.less(tau, t_brake, out=done)
        np.minimum(tau, t_brake, out=tau)
        np.sign(qd_ref, out=a)
        a *= qdd_max
        np.multiply(a, 0.5 * tau, out=tmp)        # q += tau (qd - a tau / 2)
        np.subtract(qd_ref, tmp, out=tmp)
        tmp *= tau
        q += tmp
        np.multiply(a, tau, out=tmp)
        qd -= tmp
        np.negative(a, out=qdd)
        np.copyto(qd, 0.0, where=done)
        np.copyto(qdd, 0.0, where=done)
    np.clip(q, q_min, q_max, out=q)
    return out


class SimNode(Node):
    """The simulated robot as a ROS node (see the module docstring for topics and timing)."""

    def __init__(self, **node_kwargs):
        """Create the simulation node.

        Args:
            node_kwargs: passed to ``rclpy.node.Node`` (context, namespace, parameter_overrides).
        """
        super().__init__(NODE_NAME, **node_kwargs)
        self.log = TickLogger(self.get_logger())     # for the 1 ms path
        common = schema.declare(self, schema.COMMON)
        config = load_config(common['config_file'] or None)
        sim = schema.declare(self, schema.config_specs('sim', config.sim, schema.SIM_FIELDS,
                                                       read_only=schema.SIM_FIELDS))
        self.config = replace(config, sim=replace(config.sim, **{
            k.split('.', 1)[1]: float(v) for k, v in sim.items()}))
        own = schema.declare(self, schema.SIM_NODE)
        seed, self._rtf = own['seed'], own['realtime_factor']
        self.publish_clock, self._decimation = own['publish_clock'], own['tcp_pose_decimation']
        self._timeout, self.frame_id = own['command_timeout'], common['frame_id']

        robot = self.config.robot
        self.joint_names = robot.joints
        self.n = robot.n
        self.dt = self.config.sim.timestep
        self.plant = robot_plant(self.config, q0=robot.q_home, seed=int(seed))
        self.plant.controller.qd_limit = DRIVE_SPEED_FACTOR * np.asarray(robot.qd_max)
        self._tcp_site = mujoco.mj_name2id(self.plant.model, mujoco.mjtObj.mjOBJ_SITE, TCP_SITE)
        if self._tcp_site < 0:
            raise InputError(f'the sim model has no site {TCP_SITE!r}')

        # references held between commands, and a staging copy for validation
        self.q_ref = robot.q_home.copy()
        self.qd_ref = np.zeros(self.n)
        self.qdd_ref = np.zeros(self.n)
        self._stage = (np.zeros(self.n), np.zeros(self.n), np.zeros(self.n))
        self._cont = (np.zeros(self.n), np.zeros(self.n), np.zeros(self.n))  # continued
        self._scratch = (np.zeros(self.n), np.zeros(self.n), np.zeros(self.n),
                         np.zeros(self.n, dtype=bool))
        self._qdd_max = np.asarray(robot.qdd_max, dtype=float)
        self._q_min, self._q_max = robot.q_min, robot.q_max
        self.commands_received = 0
        self.ticks = 0
        self.failed = False
        self._last_command_tick = None

        # preallocated messages; numpy views write the JointState's array('d') fields in place
        self._js = JointState()
        self._js.name = list(self.joint_names)
        self._js.position = array.array('d', bytes(8 * self.n))
        self._js.velocity = array.array('d', bytes(8 * self.n))
        self._js.effort = array.array('d', bytes(8 * self.n))
        self._js_q = np.frombuffer(self._js.position, dtype=float)
        self._js_qd = np.frombuffer(self._js.velocity, dtype=float)
        self._js_tau = np.frombuffer(self._js.effort, dtype=float)
        self._js_stamp = self._js.header.stamp
        self._clock_handle = self.get_clock().handle
        self._pose = PoseStamped()
        self._pose.header.frame_id = self.frame_id
        self._clock_msg = Clock()
        self._p = np.zeros(3)
        self._quat = np.zeros(4)

        self._js_pub = self.create_publisher(JointState, JOINT_STATES, STATE_DEPTH)
        self._pose_pub = self.create_publisher(PoseStamped, TCP_POSE, STATE_DEPTH)
        self._clock_pub = (self.create_publisher(Clock, CLOCK, STATE_DEPTH)
                           if self.publish_clock else None)
        self._cmd_sub = self.create_subscription(
            JointTrajectoryPoint, JOINT_COMMAND, self._on_command, qos_profile(COMMAND_DEPTH))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._timer = None
        self._restart_pacing()
        self._publish()  # the initial state, so subscribers need not wait a tick
        self.get_logger().info(
            f'MuJoCo sim: {self.n} joints, dt = {self.dt} s, realtime_factor = {self._rtf}, '
            f'payload = {self.config.sim.payload_mass} kg')

    # ------------------------------------------------------------------ parameters / pacing
    def _restart_pacing(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._wall0 = time.monotonic()
        self._anchor_ticks = 0
        self._timer = self.create_timer(self.dt if self._rtf > 0.0 else 0.0, self._on_timer)

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == 'realtime_factor':
                self._rtf = float(p.value)
                self._restart_pacing()
            elif p.name == 'tcp_pose_decimation':
                self._decimation = int(p.value)
            elif p.name == 'command_timeout':
                self._timeout = float(p.value)
        return SetParametersResult(successful=True)

    def _on_timer(self) -> None:
        if self.failed:
            return
        if self._rtf > 0.0:
            target = int((time.monotonic() - self._wall0) * self._rtf / self.dt)
            due = target - self._anchor_ticks
            if due > MAX_LAG_TICKS:
                self.log.warn(lambda: f'sim fell {due} ticks behind real time; dropping them',
                              throttle=1.0)
                self._wall0 = time.monotonic()
                self._anchor_ticks = 0
                due = 1
        else:
            due = FAST_TICKS_PER_CALLBACK
        for _ in range(due):
            if not self.step():
                break

    # ------------------------------------------------------------------ commands
    def _on_command(self, msg: JointTrajectoryPoint) -> None:
        if not self._stage_command(msg):
            try:
                trajectory_point_to_arrays(msg, self.n, *self._stage)
            except InputError as exc:
                self.log.warn(lambda e=exc: f'joint command rejected: {e}', throttle=1.0)
                return
        np.copyto(self.q_ref, self._stage[0])
        np.copyto(self.qd_ref, self._stage[1])
        np.copyto(self.qdd_ref, self._stage[2])
        self.commands_received += 1
        self._last_command_tick = self.ticks

    def _stage_command(self, msg: JointTrajectoryPoint) -> bool:
        """Fast path: copy a well-formed command into the staging arrays; False otherwise.

        Well-formed: ``array('d')`` fields, n positions, n or 0 velocities and accelerations
        (0 -> zeros), all finite. Anything else goes to ``trajectory_point_to_arrays``.
        """
        n = self.n
        for field, out in zip((msg.positions, msg.velocities, msg.accelerations), self._stage):
            if not isinstance(field, array.array):
                return False
            if len(field) == n:
                np.copyto(out, np.frombuffer(field, dtype=float))
            elif len(field) == 0 and out is not self._stage[0]:
                out.fill(0.0)
            else:
                return False
        q, qd, qdd = self._stage
        return math.isfinite(float(q.sum()) + float(qd.sum()) + float(qdd.sum()))

    # ------------------------------------------------------------------ simulation
    def _reference(self):
        """(q, qd, qdd) of this tick: the last command, continued, then braked (module doc)."""
        if self._last_command_tick is None:
            return self.q_ref, self.qd_ref, self.qdd_ref
        age = self.ticks - self._last_command_tick
        if age == 0 or self._timeout <= 0.0:       # no timeout: the command is held as it is
            return self.q_ref, self.qd_ref, self.qdd_ref
        return continue_command(self.q_ref, self.qd_ref, age * self.dt, self._timeout,
                                self._qdd_max, self._q_min, self._q_max, self._cont,
                                self._scratch)

    def step(self) -> bool:
        """One tick: plant step with this tick's reference, publications. False after a failure."""
        if self.failed:
            return False
        q_ref, qd_ref, qdd_ref = self._reference()
        try:
            self.plant.step(q_ref, qd_ref, qdd_ref)
        except PredictiveIKError as exc:
            self.failed = True
            self.get_logger().error(f'simulation stopped: {exc}')
            return False
        self.ticks += 1
        self._anchor_ticks += 1
        self._publish()
        return True

    def _stamp_ns(self) -> int:
        if self.publish_clock:
            return int(round(self.plant.time * NS_PER_S))
        return self._clock_handle.get_now().nanoseconds     # the node clock, no Time object

    def _publish(self) -> None:
        stamp_ns = self._stamp_ns()
        if self._clock_pub is not None:
            ns_to_time(stamp_ns, self._clock_msg.clock)
            self._clock_pub.publish(self._clock_msg)
        plant = self.plant
        np.copyto(self._js_q, plant.q)
        np.copyto(self._js_qd, plant.qd)
        np.copyto(self._js_tau, plant.tau)
        self._js_stamp.sec, self._js_stamp.nanosec = divmod(stamp_ns, NS_PER_S)
        self._js_pub.publish(self._js)
        if self.ticks % self._decimation == 0:
            self.tcp_pose(self._pose)
            ns_to_time(stamp_ns, self._pose.header.stamp)
            self._pose_pub.publish(self._pose)

    def tcp_pose(self, msg: Optional[PoseStamped] = None) -> PoseStamped:
        """Return the simulated TCP pose (true state): position [m], orientation (x, y, z, w)."""
        msg = PoseStamped() if msg is None else msg
        self.plant.tcp_position(out=self._p)
        mujoco.mju_mat2Quat(self._quat, self.plant.data.site_xmat[self._tcp_site])
        pos, ori = msg.pose.position, msg.pose.orientation
        pos.x, pos.y, pos.z = float(self._p[0]), float(self._p[1]), float(self._p[2])
        ori.w, ori.x, ori.y, ori.z = (float(v) for v in self._quat)
        if not math.isfinite(pos.x + pos.y + pos.z):
            raise PredictiveIKError(f'TCP position is not finite: {self._p}')
        return msg


def build_parser() -> argparse.ArgumentParser:
    """Command line of ``sim_node``: everything else is a ROS parameter (``--ros-args -p``)."""
    return add_runtime_arguments(argparse.ArgumentParser(
        prog='sim_node', description=__doc__.split('\n')[0],
        epilog='parameters: ' + ', '.join([*schema.COMMON, *schema.SIM_NODE, *(
            f'sim.{name}' for name in schema.SIM_FIELDS)])), cpu_role='first')


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``sim_node`` executable."""
    return run(SimNode, args, **runtime_options(parse_cli(build_parser(), args)))


if __name__ == '__main__':
    raise SystemExit(main())
