"""Off-screen PNG frame sequence of a recorded joint trajectory (one renderer for all frames).

Headless machines need ``MUJOCO_GL=egl`` before ``mujoco`` is first imported; software
rendering makes a few frames per second, so subsample long runs with ``every``.
"""
import os
from pathlib import Path
from typing import List, Optional, Sequence

import mujoco
import numpy as np

from predictive_ik.errors import InputError

FRAME_PATTERN = 'frame_{:05d}.png'   # file names of the sequence, numbered from 0
DEFAULT_CAMERA = 'workspace'         # the camera predictive_ik.sim.model adds to its scene


def render_frames(model: mujoco.MjModel, joint_names: Sequence[str], qs, folder,
                  every: int = 1, width: int = 320, height: int = 240,
                  camera: Optional[str] = None) -> List[Path]:
    """Write ``qs[::every]`` as PNG frames ``folder/frame_00000.png``, ...

    Args:
        model: compiled model (e.g. ``build_mj_model()``).
        joint_names: joints the columns of ``qs`` belong to.
        qs: joint positions [rad], (steps, n).
        folder: output folder (created).
        every: keep one sample in ``every``.
        width, height: image size [px] (within the model's off-screen buffer).
        camera: camera name; default the model's ``workspace`` camera if any, else the free one.

    Returns:
        The written paths, in order.
    """
    from PIL import Image

    qs = np.asarray(qs, dtype=float)
    if qs.ndim != 2 or qs.shape[1] != len(joint_names):
        raise InputError(f'qs must have shape (steps, {len(joint_names)}), got {qs.shape}')
    if not (isinstance(every, (int, np.integer)) and every >= 1):
        raise InputError(f'every must be an integer >= 1, got {every!r}')
    qadr = []
    for name in joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise InputError(f'joint {name!r} is not in the model')
        qadr.append(model.jnt_qposadr[jid])
    if camera is None:
        has_default = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, DEFAULT_CAMERA) >= 0
        camera = DEFAULT_CAMERA if has_default else -1
    folder = Path(os.fspath(folder))
    folder.mkdir(parents=True, exist_ok=True)
    data = mujoco.MjData(model)
    paths = []
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for i, q in enumerate(qs[::every]):
            data.qpos[qadr] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            path = folder / FRAME_PATTERN.format(i)
            Image.fromarray(renderer.render()).save(path)
            paths.append(path)
    return paths
