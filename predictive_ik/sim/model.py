"""MuJoCo model of the robot, compiled from the same URDF that pinocchio reads.

The URDF (``predictive_ik/robot/urdf``) carries a ``<mujoco><compiler .../></mujoco>`` block
that keeps its fixed links (``tcp``, ``elbow``, ...) as bodies and its inertias as written
(``fusestatic``, ``balanceinertia`` and ``inertiafromgeom`` off). On top of the parsed
``MjSpec`` this module adds a scene (floor, ceiling, light, camera), one motor per joint
(torque [N m], gear 1) and sites at the task and secondary frames, and it zeroes joint damping,
armature and friction loss so that M(q) and the bias forces equal pinocchio's.
"""
import os
from typing import Optional, Sequence

import mujoco
import numpy as np

from predictive_ik.config import Config, load_config
from predictive_ik.errors import ConfigError, InputError

# Scene geometry (visual only, no contacts) [m].
FLOOR_HALF_SIZE = 3.0                  # floor plane half extent
CEILING_CLEARANCE = 0.1                # ceiling slab centre above the root body (planar joint 1)
CEILING_HALF_SIZE = (2.0, 2.0, 0.04)   # ceiling slab half sizes
GRAVITY = (0.0, 0.0, -9.81)            # [m/s^2], as pinocchio's default model.gravity
# Default view: camera position and the point it looks at [m] (whole robot and workspace).
CAMERA_NAME = 'workspace'
CAMERA_POS = (3.0, -2.8, 2.0)
CAMERA_TARGET = (0.3, 0.1, 1.35)
CAMERA_FOVY = 45.0                     # [deg]
LIGHT_POS = (0.0, -1.0, 5.0)
HEADLIGHT_AMBIENT = (0.35, 0.35, 0.35)
# Off-screen buffer large enough for render_png's largest default use [px].
OFFSCREEN_SIZE = (1920, 1080)
# Payload at the TCP: a small solid sphere (I = 2/5 m r^2) so the body inertia is not zero.
PAYLOAD_RADIUS = 0.03                  # [m]
PAYLOAD_BODY = 'payload'
SITE_RADIUS = 0.015                    # marker size of the frame sites [m]


def _urdf_spec(config: Config) -> mujoco.MjSpec:
    path = config.robot.urdf_path()
    if not path.is_file():
        raise ConfigError(f'robot.urdf: no such file {str(path)!r}')
    return mujoco.MjSpec.from_file(str(path))


def _look_at(pos: Sequence[float], target: Sequence[float]) -> np.ndarray:
    """Camera quaternion (w x y z) at ``pos`` looking at ``target``, world z up.

    A MuJoCo camera looks along its -z axis with x to the right and y up, so its rotation
    matrix has the columns (right, up, -forward).
    """
    forward = np.asarray(target, float) - np.asarray(pos, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    rot = np.column_stack([right, np.cross(right, forward), -forward])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    return quat


def build_mj_spec(config: Optional[Config] = None, payload_mass: float = 0.0) -> mujoco.MjSpec:
    """Build the editable spec behind :func:`build_mj_model` (same arguments)."""
    config = load_config() if config is None else config
    payload = float(payload_mass)
    if not (np.isfinite(payload) and payload >= 0.0):
        raise InputError(f'payload_mass must be >= 0 [kg], got {payload_mass!r}')
    robot = config.robot
    spec = _urdf_spec(config)
    spec.modelname = 'iiwa14_on_planar_arm'
    spec.option.gravity = GRAVITY
    spec.option.timestep = config.sim.timestep
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_SIZE
    spec.visual.headlight.ambient = HEADLIGHT_AMBIENT

    names = [j.name for j in spec.joints]
    missing = [n for n in robot.joints if n not in names]
    if missing:
        raise ConfigError(f'robot.joints: {missing[0]!r} is not a joint of {robot.urdf!r}')
    tau = config.sim.tau_max
    if tau.size and tau.size != robot.n:
        raise ConfigError(f'sim.tau_max must have {robot.n} entries, got {tau.size}')
    for joint in spec.joints:   # MuJoCo 4: damping and stiffness are 3-vectors
        joint.damping = np.zeros(3)
        joint.stiffness = np.zeros(3)
        joint.armature, joint.frictionloss = 0.0, 0.0
    for i, name in enumerate(robot.joints):
        joint = spec.joint(name)
        limit = float(tau[i]) if tau.size else float(joint.actfrcrange[1])
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.gear[0] = 1.0
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = (-limit, limit)

    for frame in (robot.task_frame, robot.secondary_frame):
        if frame is None:
            continue
        body = spec.body(frame)
        if body is None:
            raise ConfigError(f'robot frame {frame!r} is not a link of {robot.urdf!r}')
        body.add_site(name=frame, size=(SITE_RADIUS, 0.0, 0.0), rgba=(0.1, 0.9, 0.2, 1.0),
                      group=2)
    if payload > 0.0:   # a child body, so that the frame body's own inertia is kept
        spec.body(robot.task_frame).add_body(
            name=PAYLOAD_BODY, mass=payload, ipos=(0.0, 0.0, 0.0),
            inertia=[0.4 * payload * PAYLOAD_RADIUS ** 2] * 3, explicitinertial=True)

    for geom in spec.geoms:   # the URDF has visuals only: never let them collide
        geom.contype, geom.conaffinity = 0, 0
    world = spec.worldbody
    root = world.first_body()
    ceiling_z = (float(root.pos[2]) if root is not None else 0.0) + CEILING_CLEARANCE
    world.add_geom(name='floor', type=mujoco.mjtGeom.mjGEOM_PLANE,
                   size=(FLOOR_HALF_SIZE, FLOOR_HALF_SIZE, 0.1), rgba=(0.85, 0.85, 0.8, 1.0),
                   contype=0, conaffinity=0)
    world.add_geom(name='ceiling', type=mujoco.mjtGeom.mjGEOM_BOX, pos=(0.0, 0.0, ceiling_z),
                   size=CEILING_HALF_SIZE, rgba=(0.7, 0.7, 0.75, 0.5), contype=0,
                   conaffinity=0)
    world.add_light(name='sun', pos=LIGHT_POS, dir=(0.0, 0.2, -1.0), castshadow=False)
    world.add_camera(name=CAMERA_NAME, pos=CAMERA_POS, quat=_look_at(CAMERA_POS, CAMERA_TARGET),
                     fovy=CAMERA_FOVY)
    return spec


def build_mj_model(config: Optional[Config] = None, payload_mass: float = 0.0) -> mujoco.MjModel:
    """Compile the robot URDF into a MuJoCo model with scene, motors and frame sites.

    Args:
        config: package configuration (default: ``load_config()``); uses ``robot.urdf``,
            ``robot.joints``, the frame names, ``sim.timestep`` [s] and ``sim.tau_max`` [N m]
            (actuator ``ctrlrange``; the URDF efforts if empty).
        payload_mass: extra mass at the task frame [kg] (default 0: the nominal model; pass
            ``config.sim.payload_mass`` for the true plant), a small solid sphere of radius
            ``PAYLOAD_RADIUS`` centred at the frame.

    Returns:
        The compiled model: actuator ``i`` drives ``robot.joints[i]`` with torque ``ctrl[i]``;
        sites named after ``robot.task_frame`` and ``robot.secondary_frame``.
    """
    return build_mj_spec(config, payload_mass).compile()


def _ids(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    ids = []
    for name in names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise InputError(f'joint name {name!r} is not in the MuJoCo model')
        ids.append(jid)
    return np.asarray(ids, dtype=int)


def joint_qpos_indices(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    """Return indices into ``data.qpos`` of the (1-dof) joints ``names``, in that order."""
    return model.jnt_qposadr[_ids(model, names)].astype(int)


def dof_indices(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    """Return indices into ``data.qvel`` / ``qfrc_*`` / M's rows of the joints ``names``."""
    return model.jnt_dofadr[_ids(model, names)].astype(int)


def actuator_indices(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    """Return indices into ``data.ctrl`` of the motors named after the joints ``names``."""
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
    bad = [n for n, i in zip(names, ids) if i < 0]
    if bad:
        raise InputError(f'actuator name {bad[0]!r} is not in the MuJoCo model')
    return np.asarray(ids, dtype=int)


def render_png(model: mujoco.MjModel, q, path, width: int = 640, height: int = 480,
               camera: Optional[str] = None, joint_names: Optional[Sequence[str]] = None):
    """Render the robot at joint positions ``q`` [rad] off-screen and write a PNG.

    Args:
        model: a model from :func:`build_mj_model`.
        q: joint positions [rad], ordered as ``joint_names`` (default: the model's joints).
        path: output file (``.png``); its folder is created.
        width, height: image size [px] (at most ``OFFSCREEN_SIZE``).
        camera: camera name (default: the builder's ``workspace`` camera, else the free one).
        joint_names: order of ``q``.

    Returns:
        The image as an (height, width, 3) uint8 array.

    Note:
        Headless machines need ``MUJOCO_GL=egl`` (or ``osmesa``) in the environment before
        ``mujoco`` is first imported (``scripts/env.sh`` and ``test/conftest.py`` set it).
    """
    from PIL import Image

    names = joint_names or [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                            for j in range(model.njnt)]
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.size != len(names):
        raise InputError(f'q must have {len(names)} entries, got {q.size}')
    data = mujoco.MjData(model)
    data.qpos[joint_qpos_indices(model, names)] = q
    mujoco.mj_forward(model, data)
    if camera is None and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME) >= 0:
        camera = CAMERA_NAME
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera=camera if camera is not None else -1)
        pixels = renderer.render()
    out = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    Image.fromarray(pixels).save(out)
    return pixels
