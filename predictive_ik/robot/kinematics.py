"""Forward kinematics, frame Jacobians and dynamics terms of the robot URDF (pinocchio).

The hot path is :meth:`Kinematics.evaluate`: for up to ``max_batch`` configurations (the
prediction instants of the horizon) it writes the task-frame position x(q) [m], rotation R(q),
Jacobian J(q) = [dx/dq; omega/qd] (LOCAL_WORLD_ALIGNED, 6 x n) and the secondary (elbow) frame
position and linear Jacobian into buffers allocated once in the constructor.
"""
from pathlib import Path
from typing import Optional, Sequence, Tuple

import numpy as np
import pinocchio as pin

from predictive_ik.config import load_config
from predictive_ik.errors import ConfigError, InputError

#: Frame Jacobians are expressed at the frame origin with world-aligned axes.
REFERENCE_FRAME = pin.LOCAL_WORLD_ALIGNED


class Kinematics:
    """Pinocchio model of a URDF reduced to ``joint_names`` (others locked at 0).

    Attributes:
        n: number of joints (length of q) [-].
        model, data: the pinocchio model (reduced if needed) and its hot-path data.
        joint_names: order of q, qd, and of the Jacobian columns.
        x: (max_batch, 3) task-frame positions [m] written by :meth:`evaluate`.
        R: (max_batch, 3, 3) task-frame rotations (frame to world) [-].
        J: (max_batch, 6, n) task-frame Jacobians, rows 0:3 linear [m/rad], 3:6 angular [-].
        xe: (max_batch, 3) secondary-frame positions [m].
        Je: (max_batch, 3, n) secondary-frame linear Jacobians [m/rad].
    """

    def __init__(self, urdf_path, joint_names: Sequence[str], task_frame: str = 'tcp',
                 secondary_frame: Optional[str] = 'elbow', max_batch: int = 8):
        path = Path(urdf_path)
        if not path.is_file():
            raise ConfigError(f'urdf_path: no such file {str(path)!r}')
        if not (isinstance(max_batch, int) and max_batch >= 1):
            raise ConfigError(f'max_batch must be an integer >= 1, got {max_batch!r}')
        full = pin.buildModelFromUrdf(str(path))
        names = list(full.names)
        self.joint_names = tuple(joint_names)
        if len(set(self.joint_names)) != len(self.joint_names) or not self.joint_names:
            raise ConfigError(f'joint_names must be distinct and non-empty, got {joint_names!r}')
        for name in self.joint_names:
            if name not in names[1:]:
                raise ConfigError(f'joint_names: {name!r} is not a joint of {path.name}')
        lock = [jid for jid in range(1, full.njoints) if names[jid] not in self.joint_names]
        self.model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        for name in self.joint_names:
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ConfigError(f'joint {name!r} must have one degree of freedom, '
                                  f'got nq={joint.nq}, nv={joint.nv}')
        self.n = self.model.nq
        # pinocchio orders q by the tree; _perm[i] is the pinocchio index of joint_names[i].
        perm = np.array([self.model.joints[self.model.getJointId(n)].idx_q
                         for n in self.joint_names], dtype=int)
        self._identity = bool(np.array_equal(perm, np.arange(self.n)))
        self._to_pin = perm                       # q_pin[perm] = q
        self._from_pin = perm                     # q = q_pin[perm]
        self.task_frame = task_frame
        self.secondary_frame = secondary_frame
        self._fid = self._frame_id(task_frame)
        self._fid_e = None if secondary_frame is None else self._frame_id(secondary_frame)
        self.max_batch = max_batch

        self.data = self.model.createData()
        self._aux = self.model.createData()       # convenience calls never touch self.data
        self.x = np.zeros((max_batch, 3))
        self.R = np.zeros((max_batch, 3, 3))
        self.J = np.zeros((max_batch, 6, self.n))
        self.xe = np.zeros((max_batch, 3))
        self.Je = np.zeros((max_batch, 3, self.n))
        self._q = np.zeros((max_batch, self.n))   # pinocchio-ordered copy of the input
        # Views into pinocchio's data (fixed storage): read without creating SE3 objects.
        self._p = self.data.oMf[self._fid].translation
        self._rot = self.data.oMf[self._fid].rotation
        self._pe = None if self._fid_e is None else self.data.oMf[self._fid_e].translation

    def _frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ConfigError(f'frame {name!r} is not in the URDF')
        return self.model.getFrameId(name)

    # ----------------------------------------------------------------------------------------
    # Hot path
    def evaluate(self, Q: np.ndarray, jacobians_from: int = 0,
                 poses_until: Optional[int] = None) -> int:
        """Kinematics of the rows of ``Q`` into ``x, R, J, xe, Je`` rows ``0..k-1``.

        Per row: forward kinematics and the frame placements, then (rows i >= jacobians_from)
        the joint Jacobians and the frame Jacobians J = [v; omega] of the task frame (6 x n)
        and the linear one of the secondary frame. ``getFrameJacobian`` updates the placement
        of its own frame, so no ``updateFramePlacements`` is needed on those rows.

        Args:
            Q: (k, n) joint positions [rad], k <= max_batch, ordered as ``joint_names``.
            jacobians_from: first row whose Jacobians are wanted (earlier rows: poses only;
                their J, Je rows are left as they were).
            poses_until: rows from this one on get Jacobians only (x, R, xe left as they
                were); None: every row gets its pose.

        Returns:
            k, the number of rows written.

        Note:
            No buffer is allocated here except the 6 x n array that each pinocchio 4.1
            ``getFrameJacobian`` call returns (its Python binding has no ``out=`` form); it is
            copied into ``J`` / ``Je`` at once.
        """
        k = Q.shape[0]
        if Q.ndim != 2 or Q.shape[1] != self.n or not 1 <= k <= self.max_batch:
            raise InputError(f'Q must have shape (k <= {self.max_batch}, {self.n}), '
                             f'got {Q.shape}')
        if self._identity:
            self._q[:k] = Q
        else:
            self._q[:k, self._to_pin] = Q
        model, data = self.model, self.data
        poses = k if poses_until is None else poses_until
        for i in range(k):
            if i < jacobians_from:
                pin.framesForwardKinematics(model, data, self._q[i])
                self.x[i] = self._p
                self.R[i] = self._rot
                if self._fid_e is not None:
                    self.xe[i] = self._pe
                continue
            pin.computeJointJacobians(model, data, self._q[i])
            jac = pin.getFrameJacobian(model, data, self._fid, REFERENCE_FRAME)
            if i < poses:
                self.x[i] = self._p
                self.R[i] = self._rot
            if self._identity:
                self.J[i] = jac
            else:
                np.take(jac, self._from_pin, axis=1, out=self.J[i])
            if self._fid_e is not None:
                jac = pin.getFrameJacobian(model, data, self._fid_e, REFERENCE_FRAME)
                if i < poses:
                    self.xe[i] = self._pe
                if self._identity:
                    self.Je[i] = jac[:3]
                else:
                    np.take(jac[:3], self._from_pin, axis=1, out=self.Je[i])
        return k

    def evaluate_one(self, q: np.ndarray) -> None:
        """:meth:`evaluate` of a single configuration ``q`` (n,) [rad] into row 0."""
        self.evaluate(q.reshape(1, -1))

    # ----------------------------------------------------------------------------------------
    # Convenience (allocating; for tools and tests)
    def _pin_q(self, q, name: str = 'q') -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != self.n or not np.all(np.isfinite(q)):
            raise InputError(f'{name} must be {self.n} finite joint values, got {q!r}')
        out = np.empty(self.n)
        out[self._to_pin] = q
        return out

    def _user_cols(self, mat: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(mat[..., self._from_pin])

    def _frame_pose(self, q, fid) -> Tuple[np.ndarray, np.ndarray]:
        pin.framesForwardKinematics(self.model, self._aux, self._pin_q(q))
        pose = self._aux.oMf[fid]
        return pose.translation.copy(), pose.rotation.copy()

    def _frame_jacobian(self, q, fid) -> np.ndarray:
        jac = pin.computeFrameJacobian(self.model, self._aux, self._pin_q(q), fid,
                                       REFERENCE_FRAME)
        return self._user_cols(jac)

    def _need_secondary(self) -> int:
        if self._fid_e is None:
            raise InputError('secondary_frame is None: this Kinematics has no elbow frame')
        return self._fid_e

    def tcp(self, q) -> np.ndarray:
        """Task-frame position x(q) [m], (3,)."""
        return self._frame_pose(q, self._fid)[0]

    def tcp_pose(self, q) -> Tuple[np.ndarray, np.ndarray]:
        """Task-frame position [m] and rotation matrix (frame to world)."""
        return self._frame_pose(q, self._fid)

    def tcp_jacobian(self, q) -> np.ndarray:
        """Linear task Jacobian dx/dq [m/rad], (3, n)."""
        return self._frame_jacobian(q, self._fid)[:3]

    def tcp_jacobian6(self, q) -> np.ndarray:
        """Task-frame Jacobian [v; omega] in LOCAL_WORLD_ALIGNED, (6, n)."""
        return self._frame_jacobian(q, self._fid)

    def elbow(self, q) -> np.ndarray:
        """Secondary-frame position [m], (3,)."""
        return self._frame_pose(q, self._need_secondary())[0]

    def elbow_jacobian(self, q) -> np.ndarray:
        """Secondary-frame linear Jacobian [m/rad], (3, n)."""
        return self._frame_jacobian(q, self._need_secondary())[:3]

    def elbow_z_jacobian(self, q) -> np.ndarray:
        """Gradient of the secondary-frame height d z_e / dq [m/rad], (1, n)."""
        return self.elbow_jacobian(q)[2:3]

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia M(q) [kg m^2] (CRBA), (n, n), symmetric."""
        mat = pin.crba(self.model, self._aux, self._pin_q(q)).copy()
        mat = np.triu(mat) + np.triu(mat, 1).T   # CRBA fills the upper triangle
        return self._user_cols(mat[self._from_pin])

    def gravity(self, q) -> np.ndarray:
        """Generalised gravity g(q) [N m] such that M qdd + h(q, qd) = tau, (n,)."""
        g = pin.computeGeneralizedGravity(self.model, self._aux, self._pin_q(q))
        return g[self._from_pin].copy()

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """RNEA tau = M(q) qdd + C(q, qd) qd + g(q) [N m], (n,)."""
        tau = pin.rnea(self.model, self._aux, self._pin_q(q), self._pin_q(qd, 'qd'),
                       self._pin_q(qdd, 'qdd'))
        return tau[self._from_pin].copy()


def default_kinematics(config=None, max_batch: int = 8) -> Kinematics:
    """Return a :class:`Kinematics` of ``config.robot`` (default: ``load_config()``)."""
    robot = (load_config() if config is None else config).robot
    return Kinematics(robot.urdf_path(), robot.joints, task_frame=robot.task_frame,
                      secondary_frame=robot.secondary_frame, max_batch=max_batch)
