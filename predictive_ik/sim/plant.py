"""MuJoCo plant driven by the P-PI torque loop (paper, Section IV; Gazebo there, MuJoCo here).

The plant owns two copies of the model:

* the *true* model, stepped by ``mj_step``, which carries the payload (``SimConfig.payload_mass``
  added as a point mass at the ``tcp`` site, unknown to the controller);
* the *controller's* model, used only to evaluate ``M(q)`` (``mj_fullM``, MuJoCo 4 API: there is
  no ``data.qM``) and ``h(q, qd)`` (``qfrc_bias``) at the *measured* state; its ``M`` is scaled by
  ``1 + SimConfig.inertia_error``.

Measurements are ``q + N(0, position_noise^2)``, ``qd + N(0, velocity_noise^2)`` drawn from a
seeded generator after every step. One :meth:`MujocoPlant.step` = one control period = one
``mj_step`` of ``SimConfig.timestep``.
"""
import copy
import math
from typing import Optional, Sequence

import mujoco
import numpy as np

from predictive_ik.config import SimConfig
from predictive_ik.errors import ConfigError, InputError, PredictiveIKError
from predictive_ik.sim.controller import PPIController

TCP_SITE = 'tcp'      # task point of the robot model (robot/urdf, notes section 1)
ELBOW_SITE = 'elbow'  # secondary-task point (origin of iiwa link 4)
_ONE_DOF_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def _ids(model: mujoco.MjModel, joint_names: Sequence[str]):
    """Return qpos/dof addresses of 1-dof joints and the actuator (and gear) driving each."""
    n = len(joint_names)
    qadr = np.empty(n, dtype=np.intp)
    dadr = np.empty(n, dtype=np.intp)
    act = np.empty(n, dtype=np.intp)
    gear = np.empty(n)
    for i, name in enumerate(joint_names):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise InputError(f'joint_names[{i}] = {name!r} is not a joint of the model')
        if int(model.jnt_type[jid]) not in _ONE_DOF_JOINTS:
            raise InputError(f'joint_names[{i}] = {name!r} must be a hinge or slide joint')
        qadr[i] = model.jnt_qposadr[jid]
        dadr[i] = model.jnt_dofadr[jid]
        hits = np.flatnonzero((model.actuator_trntype == int(mujoco.mjtTrn.mjTRN_JOINT))
                              & (model.actuator_trnid[:, 0] == jid))
        if hits.size != 1:
            raise InputError(f'joint_names[{i}] = {name!r} needs exactly one joint actuator, '
                             f'found {hits.size}')
        act[i] = hits[0]
        gear[i] = model.actuator_gear[hits[0], 0]
        if gear[i] == 0.0:
            raise InputError(f'actuator of joint {name!r} has gear 0')
    return qadr, dadr, act, gear


def add_point_mass(model: mujoco.MjModel, site: str, mass: float) -> None:
    """Add a point mass at a site to the site's body, in place (mass, COM and inertia).

    The body's inertia about the new centre of mass is
    ``I = R diag(I0) R^T + m0 (|d0|^2 1 - d0 d0^T) + m (|d|^2 1 - d d^T)`` with ``d0``, ``d`` the
    offsets of the old COM and of the site from the new COM, rediagonalised into
    ``body_inertia`` / ``body_iquat``; ``mj_setConst`` then refreshes the derived constants.

    Args:
        model: model to modify.
        site: site name.
        mass: added mass [kg], >= 0.
    """
    if not (np.isfinite(mass) and mass >= 0.0):
        raise InputError(f'payload mass must be >= 0, got {mass!r}')
    if mass == 0.0:
        return
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        raise InputError(f'site {site!r} is not in the model')
    b = model.site_bodyid[sid]
    p = model.site_pos[sid].copy()
    m0 = float(model.body_mass[b])
    c0 = model.body_ipos[b].copy()
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[b])
    rot = rot.reshape(3, 3)
    inertia = rot @ np.diag(model.body_inertia[b]) @ rot.T
    m1 = m0 + mass
    c1 = (m0 * c0 + mass * p) / m1

    def shift(m, d):
        return m * (d @ d * np.eye(3) - np.outer(d, d))

    inertia = inertia + shift(m0, c0 - c1) + shift(mass, p - c1)
    w, v = np.linalg.eigh(inertia)
    if np.linalg.det(v) < 0.0:
        v[:, 0] = -v[:, 0]
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, v.reshape(-1))
    model.body_mass[b] = m1
    model.body_ipos[b] = c1
    model.body_iquat[b] = quat
    model.body_inertia[b] = np.maximum(w, 0.0)
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)


class MujocoPlant:
    """A MuJoCo robot under the P-PI torque loop.

    Args:
        model: compiled model with one motor actuator per controlled joint (not modified: the
            plant works on copies).
        joint_names: controlled 1-dof joints, in the order of q.
        config: sim settings (timestep, bandwidths, tau_max, payload, model error, noise).
            An empty ``tau_max`` takes the limits from the actuators' ``ctrlrange * gear``.
        q0: initial position [rad], (n,); velocities start at 0.
        seed: seed of the measurement-noise generator.
        controller_model: the controller's nominal model. ``None`` (default): the controller
            uses ``model`` as given and the plant adds ``config.payload_mass`` at the ``tcp``
            site of its own copy (:func:`add_point_mass`). Given: ``model`` is taken as the
            true plant as it is (e.g. ``build_mj_model(payload_mass=m)``), no mass is added.
    """

    def __init__(self, model: mujoco.MjModel, joint_names: Sequence[str], config: SimConfig,
                 q0, seed: int = 0, controller_model: Optional[mujoco.MjModel] = None):
        joint_names = tuple(joint_names)
        n = len(joint_names)
        if n == 0:
            raise InputError('joint_names must name at least one joint, got ()')
        self.joint_names = joint_names
        self.n = n
        self.config = config
        self.model = copy.deepcopy(model)
        self.model.opt.timestep = config.timestep
        if controller_model is None and config.payload_mass > 0.0:
            add_point_mass(self.model, TCP_SITE, config.payload_mass)
        self.data = mujoco.MjData(self.model)
        self._ctrl_model = copy.deepcopy(model if controller_model is None else controller_model)
        self._ctrl_data = mujoco.MjData(self._ctrl_model)
        if self._ctrl_model.nv != self.model.nv:
            raise InputError(f'controller_model has nv = {self._ctrl_model.nv}, '
                             f'the plant model {self.model.nv}')
        self._qadr, self._dadr, self._act, self._gear = _ids(self.model, joint_names)
        cq, cd, _, _ = _ids(self._ctrl_model, joint_names)
        self._cqadr, self._cdadr = cq, cd
        self._full = bool(n == self.model.nv and np.array_equal(self._cdadr, np.arange(n)))
        self._tcp = self._site(TCP_SITE, required=False)
        self._elbow = self._site(ELBOW_SITE, required=False)

        tau_max = np.asarray(config.tau_max, dtype=float)
        if tau_max.size == 0:
            rng_ = self.model.actuator_ctrlrange[self._act]
            tau_max = np.minimum(-rng_[:, 0], rng_[:, 1]) * np.abs(self._gear)
            if not np.all(self.model.actuator_ctrllimited[self._act]):
                raise ConfigError('sim.tau_max is empty and some actuators are not ctrllimited')
        elif tau_max.size != n:
            raise ConfigError(f'sim.tau_max must have {n} entries, got {tau_max.size}')
        self.controller = PPIController(n, config.timestep, config.outer_bandwidth,
                                        config.inner_bandwidth, tau_max)
        self._inertia_scale = 1.0 + float(config.inertia_error)
        if self._inertia_scale <= 0.0:
            raise ConfigError(f'sim.inertia_error must be > -1, got {config.inertia_error!r}')

        nv = self.model.nv
        self._m_full = np.zeros((nv, nv))
        self._m = np.zeros((n, n))
        self._m_rows = np.zeros((n, nv))
        self._h = np.zeros(n)
        self._ctrl = np.zeros(n)
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._noise = np.zeros(n)
        self._rng = np.random.default_rng(seed)
        self._pos_noise = float(config.position_noise)
        self._vel_noise = float(config.velocity_noise)
        # cached views of MjData arrays (each attribute access builds a new array object)
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._data_ctrl = self.data.ctrl
        self._direct_ctrl = bool(self.model.nu == n and np.all(self._gear == 1.0)
                                 and np.array_equal(self._act, np.arange(n)))
        self._site_xpos = self.data.site_xpos
        self._c_qpos, self._c_qvel = self._ctrl_data.qpos, self._ctrl_data.qvel
        self._c_bias = self._ctrl_data.qfrc_bias
        self.reset(q0)

    def _site(self, name: str, required: bool = True) -> int:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0 and required:
            raise InputError(f'site {name!r} is not in the model')
        return sid

    # ------------------------------------------------------------------ state
    def reset(self, q0, qd0=None) -> None:
        """Set the state (``mj_resetData``, then q0, qd0), zero the integrator and the time.

        Args:
            q0: position [rad], (n,).
            qd0: velocity [rad/s], (n,), default 0.
        """
        q0 = self._vector('q0', q0)
        qd0 = np.zeros(self.n) if qd0 is None else self._vector('qd0', qd0)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = q0
        self.data.qvel[self._dadr] = qd0
        mujoco.mj_forward(self.model, self.data)
        self.controller.reset()
        self._measure()

    def _vector(self, name: str, v) -> np.ndarray:
        a = np.array(v, dtype=float).reshape(-1)
        if a.size != self.n:
            raise InputError(f'{name} must have {self.n} entries, got {a.size}')
        if not np.all(np.isfinite(a)):
            raise InputError(f'{name} must be finite, got {a!r}')
        return a

    def _measure(self) -> None:
        np.take(self._qpos, self._qadr, out=self._q)
        np.take(self._qvel, self._dadr, out=self._qd)
        if self._pos_noise > 0.0:
            self._rng.standard_normal(out=self._noise)
            self._noise *= self._pos_noise
            self._q += self._noise
        if self._vel_noise > 0.0:
            self._rng.standard_normal(out=self._noise)
            self._noise *= self._vel_noise
            self._qd += self._noise

    @staticmethod
    def _ro(a: np.ndarray) -> np.ndarray:
        v = a.view()
        v.setflags(write=False)
        return v

    @property
    def q(self) -> np.ndarray:
        """Measured joint position [rad] (read-only view, updated in place by step)."""
        return self._ro(self._q)

    @property
    def qd(self) -> np.ndarray:
        """Measured joint velocity [rad/s] (read-only view, updated in place by step)."""
        return self._ro(self._qd)

    @property
    def q_true(self) -> np.ndarray:
        """Noise-free joint position [rad] (a copy)."""
        return self.data.qpos[self._qadr]

    @property
    def qd_true(self) -> np.ndarray:
        """Noise-free joint velocity [rad/s] (a copy)."""
        return self.data.qvel[self._dadr]

    @property
    def tau(self) -> np.ndarray:
        """Torque applied during the last step [N m] (read-only view)."""
        return self.controller.tau

    @property
    def tau_max(self) -> np.ndarray:
        """Torque limits [N m]."""
        return self.controller.tau_max

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def site_position(self, name: str, out: Optional[np.ndarray] = None) -> np.ndarray:
        """World position of a site [m] at the current true state."""
        sid = self._site(name)
        if out is None:
            return self.data.site_xpos[sid].copy()
        np.copyto(out, self.data.site_xpos[sid])
        return out

    def tcp_position(self, out: Optional[np.ndarray] = None) -> np.ndarray:
        """World position of the ``tcp`` site [m], (3,)."""
        if self._tcp < 0:
            raise InputError(f'site {TCP_SITE!r} is not in the model')
        if out is None:
            return self.data.site_xpos[self._tcp].copy()
        np.copyto(out, self.data.site_xpos[self._tcp])
        return out

    def elbow_position(self, out: Optional[np.ndarray] = None) -> np.ndarray:
        """World position of the ``elbow`` site [m], (3,)."""
        if self._elbow < 0:
            raise InputError(f'site {ELBOW_SITE!r} is not in the model')
        if out is None:
            return self.data.site_xpos[self._elbow].copy()
        np.copyto(out, self.data.site_xpos[self._elbow])
        return out

    # ------------------------------------------------------------------ loop
    def _controller_dynamics(self) -> None:
        """M(q) and h(q, qd) of the controller's model at the measured state."""
        m, d = self._ctrl_model, self._ctrl_data
        np.put(self._c_qpos, self._cqadr, self._q)
        np.put(self._c_qvel, self._cdadr, self._qd)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_makeM(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._c_bias)
        if self._full:
            mujoco.mj_fullM(m, d, self._m)
            np.take(self._c_bias, self._cdadr, out=self._h)
        else:
            mujoco.mj_fullM(m, d, self._m_full)
            np.take(self._m_full, self._cdadr, axis=0, out=self._m_rows)
            np.take(self._m_rows, self._cdadr, axis=1, out=self._m)
            np.take(self._c_bias, self._cdadr, out=self._h)
        if self._inertia_scale != 1.0:
            self._m *= self._inertia_scale

    def step(self, q_ref, qd_ref, qdd_ref) -> None:
        """One control period: torque from the P-PI law at the measured state, one ``mj_step``.

        The references are those of the current instant :attr:`time` (the instant of the
        measured :attr:`q`, :attr:`qd`); after the call the state, the site positions
        (:meth:`tcp_position`, :meth:`elbow_position`) and :attr:`time` are one ``timestep``
        later and :attr:`tau` holds the torque applied over that period.

        Args:
            q_ref: reference position [rad], (n,).
            qd_ref: reference velocity [rad/s], (n,).
            qdd_ref: reference acceleration [rad/s^2], (n,).

        Raises:
            InputError: a reference is not finite or has the wrong size.
            PredictiveIKError: the simulated state is no longer finite.
        """
        self._controller_dynamics()
        tau = self.controller.compute(self._q, self._qd, q_ref, qd_ref, qdd_ref,
                                      self._m, self._h)
        if not math.isfinite(np.dot(tau, tau)):
            self.controller.check_inputs(self._q, self._qd, q_ref, qd_ref, qdd_ref)
            raise PredictiveIKError(f'simulation diverged at t = {self.time} s: tau = {tau}')
        if self._direct_ctrl:
            np.copyto(self._data_ctrl, tau)
        else:
            np.divide(tau, self._gear, out=self._ctrl)
            np.put(self._data_ctrl, self._act, self._ctrl)
        mujoco.mj_step(self.model, self.data)
        # mj_step leaves the positions of bodies and sites at the state *before* its
        # integration: recompute them, so that tcp_position() and elbow_position() are those of
        # the new state, the same instant as q and qd (one row of a run log = one instant)
        mujoco.mj_kinematics(self.model, self.data)
        self._measure()


def robot_plant(config=None, q0=None, seed: int = 0) -> MujocoPlant:
    """Build the 9-dof robot plant: true model with ``sim.payload_mass``, nominal controller model.

    Both come from :func:`predictive_ik.sim.model.build_mj_model` (the payload is its sphere
    at the task frame); the controller does not know the payload.

    Args:
        config: package configuration (default: ``load_config()``).
        q0: initial position [rad] (default: ``robot.q_home``).
        seed: seed of the measurement noise.
    """
    from predictive_ik.config import load_config
    from predictive_ik.sim.model import build_mj_model

    config = load_config() if config is None else config
    nominal = build_mj_model(config, payload_mass=0.0)
    true = (build_mj_model(config, payload_mass=config.sim.payload_mass)
            if config.sim.payload_mass > 0.0 else nominal)
    q0 = config.robot.q_home if q0 is None else q0
    return MujocoPlant(true, config.robot.joints, config.sim, q0, seed=seed,
                       controller_model=nominal)
