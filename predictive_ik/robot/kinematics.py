"""Forward kinematics, frame Jacobians and dynamics terms of the robot URDF (pinocchio).

The hot path is :meth:`Kinematics.evaluate`: for up to ``max_batch`` configurations (the
prediction instants of the horizon) it writes the task-frame position x(q) [m], rotation R(q),
Jacobian J(q) = [dx/dq; omega/qd] (LOCAL_WORLD_ALIGNED, 6 x n) and the secondary (elbow) frame
position and linear Jacobian into buffers allocated once in the constructor. For a tree of
revolute joints about x, y or z (the robots here) it is one compiled call (chain_kinematics,
the same products as pinocchio's, agreeing to 1e-14); other models go through pinocchio.
"""
import math
from pathlib import Path
from typing import Optional, Sequence, Tuple

from numba import njit
import numpy as np
import pinocchio as pin

from predictive_ik.config import load_config
from predictive_ik.errors import ConfigError, InputError

#: Frame Jacobians are expressed at the frame origin with world-aligned axes.
REFERENCE_FRAME = pin.LOCAL_WORLD_ALIGNED
#: Revolute joints that evaluate computes itself (chain_kinematics), by the axis of their
#: motion (0, 1, 2: x, y, z); a model with other joints is evaluated by pinocchio.
REVOLUTE_AXES = {'JointModelRX': 0, 'JointModelRY': 1, 'JointModelRZ': 2}


@njit(cache=True, nogil=True)
def _rotate_about(R, axis, c, s, out):
    """Write out = R Rot_axis(q), c = cos q, s = sin q (axis x, y or z: exact zeros)."""
    i, j = (axis + 1) % 3, (axis + 2) % 3
    for r in range(3):
        out[r, axis] = R[r, axis]
        out[r, i] = R[r, i] * c + R[r, j] * s
        out[r, j] = R[r, j] * c - R[r, i] * s


@njit(cache=True, nogil=True)
def symmetric_from_upper(upper, perm, out):
    """out[i, j] = M[perm[i], perm[j]] from M's upper triangle (pinocchio's CRBA)."""
    n = perm.shape[0]
    for i in range(n):
        a = perm[i]
        for j in range(n):
            b = perm[j]
            out[i, j] = upper[a, b] if a <= b else upper[b, a]


@njit(cache=True, nogil=True)
def chain_kinematics(Q, k, jac_from, poses, parent, axis, iq, place_R, place_p, frame_joint,
                     frame_R, frame_p, support, oR, op, tmp, x, R, J, xe, Je):
    """Poses and LOCAL_WORLD_ALIGNED Jacobians of two frames for the rows of Q (revolute tree).

    Joint j (1.., parent[j] < j, 0 = the world) turns by q[iq[j]] about its axis axis[j]
    (0, 1, 2) after its placement (place_R, place_p) in its parent: oM_j = oM_parent
    place_j Rot(q), as pinocchio's forward kinematics. Frame f (0: task, 1: secondary;
    frame_joint[1] < 0: none) sits at (frame_R[f], frame_p[f]) in joint frame_joint[f]. Its
    Jacobian column of a joint j that supports it (support[f, j]) is [w x (p_f - p_j); w],
    w = oR_j e_axis; the other columns are 0. Rows i < poses or i < jac_from get x, R (xe),
    rows i >= jac_from get J (Je), as Kinematics.evaluate. Work: oR (joints x 3 x 3), op
    (joints x 3), tmp (3 x 3).
    """
    nj = parent.shape[0]
    for row in range(k):
        q = Q[row]
        for j in range(1, nj):
            a = parent[j]
            t = q[iq[j]]
            _rotate_about(place_R[j], axis[j], math.cos(t), math.sin(t), tmp)
            for r in range(3):
                acc = op[a, r]
                for c in range(3):
                    acc += oR[a, r, c] * place_p[j, c]
                op[j, r] = acc
                for c in range(3):
                    oR[j, r, c] = (oR[a, r, 0] * tmp[0, c] + oR[a, r, 1] * tmp[1, c]
                                   + oR[a, r, 2] * tmp[2, c])
        for f in range(2):
            fj = frame_joint[f]
            if fj < 0:
                continue
            pf = tmp[0]
            for r in range(3):
                acc = op[fj, r]
                for c in range(3):
                    acc += oR[fj, r, c] * frame_p[f, c]
                pf[r] = acc
            if row < poses or row < jac_from:
                if f == 0:
                    for r in range(3):
                        x[row, r] = pf[r]
                        for c in range(3):
                            R[row, r, c] = (oR[fj, r, 0] * frame_R[f, 0, c]
                                            + oR[fj, r, 1] * frame_R[f, 1, c]
                                            + oR[fj, r, 2] * frame_R[f, 2, c])
                else:
                    for r in range(3):
                        xe[row, r] = pf[r]
            if row < jac_from:
                continue
            out = J[row] if f == 0 else Je[row]
            rows = out.shape[0]
            for r in range(rows):
                for c in range(out.shape[1]):
                    out[r, c] = 0.0
            for j in range(1, nj):
                if not support[f, j]:
                    continue
                col = iq[j]
                w0, w1, w2 = oR[j, 0, axis[j]], oR[j, 1, axis[j]], oR[j, 2, axis[j]]
                d0, d1, d2 = pf[0] - op[j, 0], pf[1] - op[j, 1], pf[2] - op[j, 2]
                out[0, col] = w1 * d2 - w2 * d1
                out[1, col] = w2 * d0 - w0 * d2
                out[2, col] = w0 * d1 - w1 * d0
                if rows >= 6:
                    out[3, col] = w0
                    out[4, col] = w1
                    out[5, col] = w2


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
        self._dyn = self.model.createData()       # dynamics() of the 1 ms path
        self._dyn_q, self._dyn_v, self._dyn_a = (np.zeros(self.n) for _ in range(3))
        self._dyn_M = np.zeros((self.n, self.n))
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
        self._chain = self._chain_data()

    def _chain_data(self):
        """Arguments of chain_kinematics for this model, or None (a joint it does not know).

        Measured (X1, p = 5): pinocchio's calls for the 6 configurations of a tick took 29 us,
        mostly the Python bindings' per-call cost.
        """
        model = self.model
        nj = model.njoints
        axis = np.zeros(nj, dtype=np.intp)
        for j in range(1, nj):
            kind = REVOLUTE_AXES.get(model.joints[j].shortname())
            if kind is None:
                return None
            axis[j] = kind
        parent = np.array([model.parents[j] for j in range(nj)], dtype=np.intp)
        iq = np.array([model.joints[j].idx_q if j else 0 for j in range(nj)], dtype=np.intp)
        iq[1:] = np.argsort(self._to_pin)[iq[1:]]       # the column of q in joint_names order
        place_R = np.array([model.jointPlacements[j].rotation for j in range(nj)])
        place_p = np.array([model.jointPlacements[j].translation for j in range(nj)])
        fids = [self._fid, self._fid_e]
        frame_joint = np.full(2, -1, dtype=np.intp)
        frame_R, frame_p = np.zeros((2, 3, 3)), np.zeros((2, 3))
        support = np.zeros((2, nj), dtype=np.bool_)
        for f, fid in enumerate(fids):
            if fid is None:
                continue
            frame = model.frames[fid]
            frame_joint[f] = frame.parentJoint
            frame_R[f], frame_p[f] = frame.placement.rotation, frame.placement.translation
            support[f, list(model.supports[frame.parentJoint])] = True
        support[:, 0] = False
        oR = np.zeros((nj, 3, 3))
        oR[0] = np.eye(3)
        return (parent, axis, iq, place_R, place_p, frame_joint, frame_R, frame_p, support,
                oR, np.zeros((nj, 3)), np.zeros((3, 3)))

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
            No buffer is allocated here (chain_kinematics). On pinocchio's path, each 4.1
            ``getFrameJacobian`` call returns a 6 x n array (its Python binding has no
            ``out=`` form); it is copied into ``J`` / ``Je`` at once.
        """
        k = Q.shape[0]
        if Q.ndim != 2 or Q.shape[1] != self.n or not 1 <= k <= self.max_batch:
            raise InputError(f'Q must have shape (k <= {self.max_batch}, {self.n}), '
                             f'got {Q.shape}')
        if self._chain is not None:
            chain_kinematics(Q, k, jacobians_from, k if poses_until is None else poses_until,
                             *self._chain, self.x, self.R, self.J, self.xe, self.Je)
            return k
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

    @property
    def effort_limit(self) -> np.ndarray:
        """The URDF's joint effort limits tau_max [N m], (n,)."""
        return np.asarray(self.model.effortLimit)[self._from_pin].copy()

    def dynamics(self, q: np.ndarray, qd: np.ndarray, M_out: np.ndarray,
                 h_out: np.ndarray) -> None:
        """M(q) (CRBA, symmetric) and h(q, qd) = C qd + g (RNEA at qdd = 0), in place.

        For the 1 ms path: q, qd are (n,) finite values in joint_names order (not checked);
        M_out (n, n) and h_out (n,) are the caller's buffers.
        """
        model, data = self.model, self._dyn
        if self._identity:
            qp, vp = q, qd
        else:
            qp, vp = self._dyn_q, self._dyn_v
            np.put(qp, self._to_pin, q)                # in place: q_pin[perm] = q
            np.put(vp, self._to_pin, qd)
        # data.M holds the upper triangle only; copied into our own buffer first (a numba call
        # on pinocchio's array took 8 us to dispatch, on ours 0.3 us)
        np.copyto(self._dyn_M, pin.crba(model, data, qp))
        symmetric_from_upper(self._dyn_M, self._from_pin, M_out)
        tau = pin.rnea(model, data, qp, vp, self._dyn_a)
        if self._identity:
            np.copyto(h_out, tau)
        else:
            np.take(tau, self._from_pin, out=h_out)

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
