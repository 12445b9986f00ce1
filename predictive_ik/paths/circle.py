"""Circular path (the paper's X1), in closed form."""
import math

import numpy as np

from predictive_ik.errors import InputError
from predictive_ik.paths.geometric import GeometricPath, PERTURBATION_AMPLITUDE, Scratch
from predictive_ik.paths.validation import check_positive, check_real, check_unit, check_vector

# Below this norm a projected reference direction counts as parallel to the normal.
_MIN_IN_PLANE_NORM = 1e-9


def default_reference_direction(normal: np.ndarray) -> np.ndarray:
    """Return the world axis least aligned with ``normal``, made normal to it.

    Ties go to the first of x, y, z. For the normal (1, 0, 0) of X1 this is +y.
    """
    axis = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = axis - np.dot(axis, normal) * normal
    return e1 / np.linalg.norm(e1)


class CirclePath(GeometricPath):
    """Circle (or arc, or several turns) of radius R about ``center`` in the plane normal to n.

    With e1 the in-plane reference direction (angle 0) and e2 = n x e1, the path is

        p(l) = c + R (cos(theta) e1 + sin(theta) e2),   theta = theta0 + l / R,

    for l in [0, L], L = 2 pi R turns. The direction of travel is counter-clockwise seen from
    the tip of n (right-hand rule about n). Then p'(l) = -sin(theta) e1 + cos(theta) e2 and
    p''(l) = -(p(l) - c) / R^2.

    X1 (paper): c = (0.35, -0.3, 1.3) m, R = 0.25 m, n = (1, 0, 0), 2 turns, theta0 = 0 with
    e1 = +y, so it starts at (0.35, -0.05, 1.3) m and first moves towards +z (e2 = +z).

    Args:
        center: circle centre c (3,) [m].
        radius: R > 0 [m].
        normal: plane normal n (3,), any non-zero length (normalised).
        start_angle: theta0 [rad], measured from e1 towards e2.
        turns: number of turns > 0 (fractions give an arc).
        ref_dir: direction of angle 0 (projected onto the plane); default
            :func:`default_reference_direction`.
    """

    def __init__(self, center, radius, normal, start_angle: float = 0.0, turns: float = 1.0,
                 ref_dir=None):
        self._center = check_vector(center, 'center')
        self._radius = check_positive(radius, 'radius')
        self._normal = check_unit(normal, 'normal')
        self._theta0 = check_real(start_angle, 'start_angle')
        self._turns = check_positive(turns, 'turns')
        if ref_dir is None:
            e1 = default_reference_direction(self._normal)
        else:
            raw = check_unit(ref_dir, 'ref_dir')
            e1 = raw - np.dot(raw, self._normal) * self._normal
            if np.linalg.norm(e1) < _MIN_IN_PLANE_NORM:
                raise InputError(f'ref_dir must not be parallel to the normal, got {ref_dir!r}')
            e1 = e1 / np.linalg.norm(e1)
        self._e1 = e1
        self._e2 = np.cross(self._normal, e1)
        self._Re1 = self._radius * self._e1
        self._Re2 = self._radius * self._e2
        self._neg_e1 = -self._e1
        self._length = 2.0 * math.pi * self._radius * self._turns
        self._scratch = Scratch()
        for a in (self._e1, self._e2, self._Re1, self._Re2, self._neg_e1):
            a.setflags(write=False)

    # ------------------------------------------------------------------ properties
    @property
    def length(self) -> float:
        """L = 2 pi R turns [m]."""
        return self._length

    @property
    def center(self) -> np.ndarray:
        """Centre c (3,) [m]."""
        return self._center

    @property
    def radius(self) -> float:
        """Radius R [m]."""
        return self._radius

    @property
    def normal(self) -> np.ndarray:
        """Unit plane normal n (3,)."""
        return self._normal

    @property
    def ref_dir(self) -> np.ndarray:
        """Unit in-plane direction e1 of angle 0 (3,)."""
        return self._e1

    @property
    def start_angle(self) -> float:
        """theta0 [rad]."""
        return self._theta0

    @property
    def turns(self) -> float:
        """Number of turns [-]."""
        return self._turns

    # ------------------------------------------------------------------ evaluation
    def evaluate_into(self, ells, out_p, out_t=None, out_k=None) -> None:
        """Evaluate in closed form; allocation-free (work arrays are reused)."""
        k = ells.shape[0]
        ell3 = self._scratch.memo('ell3', k, self._ell3_view)[0]
        ell3[:, 0] = ells
        ell3[:, 1] = ells
        ell3[:, 2] = ells
        np.maximum(ell3, 0.0, out=ell3)
        np.minimum(ell3, self._length, out=ell3)
        self.evaluate_tiled(ell3, out_p, out_t, out_k)

    def evaluate_tiled(self, ell3, out_p, out_t=None, out_k=None) -> None:
        """Evaluate in closed form on (k, 3) arrays only; allocation-free.

        ``ell3`` is not clamped.
        """
        th, c, s, tmp, Re1, Re2, center, neg_e1, e2 = self._scratch.memo(
            'tiled', ell3.shape[0], self._tiled_views)
        np.multiply(ell3, 1.0 / self._radius, out=th)
        th += self._theta0
        np.cos(th, out=c)
        np.sin(th, out=s)
        np.multiply(c, Re1, out=out_p)
        np.multiply(s, Re2, out=tmp)
        out_p += tmp
        if out_k is not None:
            # p'' = -(p - c) / R^2, from the radial part before the centre is added.
            np.multiply(out_p, -1.0 / self._radius ** 2, out=out_k)
        out_p += center
        if out_t is not None:
            np.multiply(s, neg_e1, out=out_t)
            np.multiply(c, e2, out=tmp)
            out_t += tmp

    def _ell3_view(self, k: int) -> tuple:
        return (self._scratch.get('ell3', k, 3),)

    def _tiled_views(self, k: int) -> tuple:
        sc = self._scratch
        return (sc.get('theta', k, 3), sc.get('cos', k, 3), sc.get('sin', k, 3),
                sc.get('tmp', k, 3), sc.tile('Re1', k, self._Re1), sc.tile('Re2', k, self._Re2),
                sc.tile('center', k, self._center), sc.tile('-e1', k, self._neg_e1),
                sc.tile('e2', k, self._e2))

    def exact_distance(self, X) -> np.ndarray:
        """Distance of X (N, 3) [m] to the circle (or the arc, if turns < 1), closed form.

        With r = x - c, a = r.n and rho the norm of the in-plane part of r, the distance to
        the full circle is sqrt(a^2 + (rho - R)^2). On an arc, a point whose in-plane angle is
        outside the arc is closest to the nearer end point, since the distance grows with the
        angle away from the point's own angle.
        """
        X = np.asarray(X, dtype=float).reshape(-1, 3)
        r = X - self._center
        a = r @ self._normal
        x1 = r @ self._e1
        x2 = r @ self._e2
        rho = np.hypot(x1, x2)
        d = np.hypot(a, rho - self._radius)
        arc = 2.0 * math.pi * self._turns
        if arc >= 2.0 * math.pi:
            return d
        phi = np.mod(np.arctan2(x2, x1) - self._theta0, 2.0 * math.pi)
        outside = phi > arc
        if np.any(outside):
            ends = self.points([0.0, self._length])
            d0 = np.linalg.norm(X[outside] - ends[0], axis=1)
            d1 = np.linalg.norm(X[outside] - ends[1], axis=1)
            d[outside] = np.minimum(d0, d1)
        return d

    # ------------------------------------------------------------------ variants
    def parameters(self) -> dict:
        return {'center': self._center.tolist(), 'radius': self._radius,
                'normal': self._normal.tolist(), 'start_angle': self._theta0,
                'turns': self._turns, 'ref_dir': self._e1.tolist()}

    def perturbed(self, rng: np.random.Generator,
                  amplitude: float = PERTURBATION_AMPLITUDE) -> 'CirclePath':
        """Centre (3 coordinates) and radius each shifted by U(-a, a) [m], drawn in that order.

        Normal, reference direction, start angle and turns are kept.
        """
        amplitude = check_positive(amplitude, 'amplitude')
        delta = rng.uniform(-amplitude, amplitude, size=4)
        return CirclePath(self._center + delta[:3], self._radius + delta[3], self._normal,
                          self._theta0, self._turns, self._e1)

    def with_turns(self, turns: float) -> 'CirclePath':
        """Return the same circle with another number of turns."""
        return CirclePath(self._center, self._radius, self._normal, self._theta0, turns,
                          self._e1)
