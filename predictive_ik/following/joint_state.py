"""Checks of a measured joint state: structure, finiteness, position and speed limits."""
import math
from typing import Sequence

import numpy as np

from predictive_ik.errors import BadInput, InputError


class JointStateCheck:
    """Reads a JointState into (q, qd) in URDF order and checks it against the limits.

    Hot path (1 kHz): the arrays are preallocated; detailed messages are built only on failure.

    Args:
        mapper: reads a message into (q, qd) arrays in URDF order (``read(msg, q, qd)``,
            ``joint_names``, ``n``), e.g. ``predictive_ik.ros.conversions.JointStateMapper``;
            the message is duck-typed (``name``, ``position``, ``velocity``).
        q_min, q_max: position limits [rad], (n,).
        qd_max: speed limits [rad/s], (n,).
        position_slack: accepted excess over the position limits [rad].
        velocity_slack: accepted relative excess over the speed limits [-].
    """

    def __init__(self, mapper, q_min, q_max, qd_max, position_slack: float,
                 velocity_slack: float):
        self.mapper = mapper
        self.names = mapper.joint_names
        n = mapper.n
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self._lo = np.asarray(q_min, dtype=float) - position_slack
        self._hi = np.asarray(q_max, dtype=float) + position_slack
        self._vmax = np.asarray(qd_max, dtype=float) * (1.0 + velocity_slack)
        self._bad = np.zeros(n, dtype=bool)
        self._tmp = np.zeros(n, dtype=bool)
        self._absqd = np.zeros(n)

    def read(self, msg) -> None:
        """Fill ``q`` [rad] and ``qd`` [rad/s] (0 when absent) from ``msg``.

        Raises:
            BadInput: missing joints, wrong array lengths, non-finite values, positions or
                speeds outside the limits.
        """
        try:
            _, qd = self.mapper.read(msg, self.q, self.qd)
        except InputError as exc:
            field, value = self._structure_problem(msg)
            raise BadInput(field, value, str(exc)) from exc
        if qd is None:
            self.qd[:] = 0.0
        if not math.isfinite(float(self.q.sum()) + float(self.qd.sum())):
            for name, arr in (('position', self.q), ('velocity', self.qd)):
                bad = np.flatnonzero(~np.isfinite(arr))
                if bad.size:
                    k = int(bad[0])
                    raise BadInput(f'JointState.{name}[{self.names[k]}]', float(arr[k]),
                                   'must be finite')
        np.less(self.q, self._lo, out=self._bad)
        np.greater(self.q, self._hi, out=self._tmp)
        self._bad |= self._tmp
        if self._bad.any():
            k = int(np.flatnonzero(self._bad)[0])
            raise BadInput(f'JointState.position[{self.names[k]}]', float(self.q[k]),
                           f'outside the joint limits [{self._lo[k]:.4g}, {self._hi[k]:.4g}] rad')
        np.abs(self.qd, out=self._absqd)
        np.greater(self._absqd, self._vmax, out=self._bad)
        if self._bad.any():
            k = int(np.flatnonzero(self._bad)[0])
            raise BadInput(f'JointState.velocity[{self.names[k]}]', float(self.qd[k]),
                           f'above the speed limit {self._vmax[k]:.4g} rad/s')

    def _structure_problem(self, msg):
        names = list(msg.name)
        missing = [n for n in self.names if n not in names]
        if len(set(names)) != len(names):
            return 'JointState.name', names
        if missing:
            return 'JointState.name', names
        for field in ('position', 'velocity'):
            values = getattr(msg, field)
            if len(values) != len(names) and not (field == 'velocity' and len(values) == 0):
                return f'len(JointState.{field})', len(values)
        return 'JointState', names


def first_far_joint(a: np.ndarray, b: np.ndarray, names: Sequence[str]):
    """(name, |a - b|) of the joint where a and b differ most [rad]."""
    d = np.abs(a - b)
    k = int(np.argmax(d))
    return names[k], float(d[k])
