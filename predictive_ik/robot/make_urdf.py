"""Generate ``urdf/iiwa14_on_planar_arm.urdf``, the paper's 9-dof robot (a maintenance tool).

The committed URDF is the single source of truth for every other module; this script only
documents where its numbers come from and how they were converted. Run it as
``python -m predictive_ik.robot.make_urdf [OUT]`` after changing a table below.

Sources:
  * planar arm: the paper gives no geometry. Two revolute joints about world z hung from the
    ceiling, joint 1 at (PLANAR_BASE_XY, CEILING_Z), links of PLANAR_LENGTHS along their x, a
    PLANAR_DROP down to the next joint and to the iiwa base, which is rotated 180 deg about x
    so the iiwa hangs down (iiwa base height CEILING_Z - 2 PLANAR_DROP). The base position and
    the height were identified from the paper's own local-method results on X1 (Table I);
    the link lengths are the first guess of ``robot-and-stack-notes.md``, which the fit did
    not improve on (``docs/robot.md``, ``scripts/identify_geometry.py``).
    :class:`PlanarGeometry` holds these parameters, so candidates can be generated.
  * iiwa14 chain: Drake's public iiwa14 description (BSD-3) as tabulated in the notes; the
    orientations there are quaternions (w x y z, unnormalised), converted here to URDF rpy.
  * limits: the paper's q_max and qd_max (symmetric, ``paper_results.json`` setup); effort is the
    torque limit of each joint.

Visuals are primitives only (cylinders, spheres); there are no collision elements, so the
MuJoCo model has no self-contacts. The ``<mujoco>`` block keeps the fixed frames (``tcp``,
``elbow``) as bodies and the URDF inertias untouched when MuJoCo compiles this file.
"""
from dataclasses import dataclass
from pathlib import Path
import sys
from typing import Optional, Sequence, Tuple
from xml.sax.saxutils import quoteattr

import numpy as np

URDF_DIR = Path(__file__).resolve().parent / 'urdf'
URDF_NAME = 'iiwa14_on_planar_arm.urdf'

# Rounding of generated numbers: removes 1e-17 noise of the rotations [-].
DIGITS = 12

# --- planar arm (identified, docs/robot.md) ----------------------------------------------------
PLANAR_BASE_XY = (0.0, 0.6)            # planar joint 1 position in the world x, y [m]
CEILING_Z = 1.94                       # planar joint 1 height [m] (iiwa base at 1.70 m)
PLANAR_LENGTHS = (0.8, 0.6)            # link lengths along their x [m]
PLANAR_DROP = 0.12                     # z offset down to the next joint [m]
PLANAR_MASSES = (15.0, 10.0)           # [kg], centre of mass mid-link
PLANAR_BEAM = 0.12                     # square cross-section side used for the inertia [m]
PLANAR_RADIUS = 0.06                   # visual radius [m]

# --- paper limits (paper_results.json setup) and torque limits (notes) ----------------------
Q_MAX = (3.00, 3.00, 2.96, 2.09, 2.96, 2.09, 2.96, 2.09, 3.05)            # [rad]
QD_MAX = (1.48, 1.48, 1.48, 1.48, 1.74, 1.30, 2.26, 2.35, 2.35)           # [rad/s]
EFFORT = (800.0, 500.0, 320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0)    # [N m]
JOINTS = ('planar_1', 'planar_2') + tuple(f'iiwa_{i}' for i in range(1, 8))

# --- iiwa14 (notes table; Drake iiwa14) -----------------------------------------------------
# body: (pos in parent [m], quat in parent (w x y z), mass [kg], com [m],
#        principal inertia [kg m^2], inertia-frame quat (w x y z))
IDENTITY = (1.0, 0.0, 0.0, 0.0)
IIWA_BODIES = (
    ((0.0, 0.0, 0.0), IDENTITY, 5.0, (-0.1, 0.0, 0.07), (0.05, 0.06, 0.03), IDENTITY),
    ((0.0, 0.0, 0.1575), IDENTITY, 5.76, (0.0, -0.03, 0.12), (0.0333, 0.033, 0.0123), IDENTITY),
    ((0.0, 0.0, 0.2025), (0, 0, 1, 1), 6.35, (0.0003, 0.059, 0.042), (0.0305, 0.0304, 0.011),
     (0, 0, 1, 1)),
    ((0.0, 0.2045, 0.0), (0, 0, 1, 1), 3.5, (0.0, 0.03, 0.13), (0.025, 0.0238, 0.0076),
     IDENTITY),
    ((0.0, 0.0, 0.2155), (1, 1, 0, 0), 3.5, (0.0, 0.067, 0.034), (0.017, 0.0164, 0.006),
     (1, 1, 0, 0)),
    ((0.0, 0.1845, 0.0), (0, 0, 1, 1), 3.5, (0.0001, 0.021, 0.076), (0.01, 0.0087, 0.00449),
     IDENTITY),
    ((0.0, 0.0, 0.2155), (1, 1, 0, 0), 1.8, (0.0, 0.0006, 0.0004), (0.0049, 0.0047, 0.0036),
     (1, 1, 0, 0)),
    ((0.0, 0.081, 0.0), (0, 0, 1, 1), 1.2, (0.0, 0.0, 0.02), (0.001, 0.001, 0.001), IDENTITY),
)
FLANGE_Z = 0.045                       # flange in link 7 [m]
IIWA_RADIUS = 0.065                    # visual radius [m]
ELBOW_LINK = 4                         # elbow frame = origin of iiwa link 4 (notes)

# --- tool (notes / paper: 0.2 m along the flange z, 0.4 kg) ---------------------------------
TOOL_LENGTH = 0.2                      # [m]
TOOL_MASS = 0.4                        # [kg], uniform cylinder
TOOL_RADIUS = 0.02                     # [m]

COLORS = {'planar': (0.55, 0.57, 0.6, 1.0), 'iiwa': (1.0, 0.45, 0.05, 1.0),
          'joint': (0.2, 0.2, 0.22, 1.0), 'tool': (0.1, 0.4, 0.9, 1.0)}


def quat_to_matrix(quat: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z), normalised first."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll) (fixed axes x, y, z)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_to_rpy(rot: np.ndarray) -> Tuple[float, float, float]:
    """Inverse of :func:`rpy_to_matrix` (pitch in [-pi/2, pi/2]); checked by a round trip."""
    pitch = np.arctan2(-rot[2, 0], np.hypot(rot[0, 0], rot[1, 0]))
    if np.hypot(rot[0, 0], rot[1, 0]) < 1e-9:   # gimbal lock: put everything in roll
        roll, yaw = np.arctan2(-rot[1, 2], rot[1, 1]), 0.0
    else:
        roll, yaw = np.arctan2(rot[2, 1], rot[2, 2]), np.arctan2(rot[1, 0], rot[0, 0])
    rpy = (float(roll), float(pitch), float(yaw))
    if not np.allclose(rpy_to_matrix(rpy), rot, atol=1e-12):
        raise ValueError(f'rpy conversion failed for {rot!r}')
    return rpy


def _fmt(values: Sequence[float], digits=DIGITS) -> str:
    """Shortest round-trip text; ``digits=None`` keeps full precision (angles)."""
    return ' '.join(repr((float(v) if digits is None else round(float(v), digits)) + 0.0)
                    for v in values)


def _origin(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy, None)}"/>'


def _inertial(mass: float, com, inertia: np.ndarray) -> str:
    i = inertia
    return (f'    <inertial>\n      {_origin(com)}\n      <mass value="{_fmt([mass])}"/>\n'
            f'      <inertia ixx="{_fmt([i[0, 0]])}" ixy="{_fmt([i[0, 1]])}" '
            f'ixz="{_fmt([i[0, 2]])}" iyy="{_fmt([i[1, 1]])}" iyz="{_fmt([i[1, 2]])}" '
            f'izz="{_fmt([i[2, 2]])}"/>\n    </inertial>\n')


def _segment(start, end, radius: float, material: str) -> str:
    """Make a cylinder visual from ``start`` to ``end`` (link frame) plus a sphere at ``end``."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    z = axis / length
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    return (f'    <visual>\n      {_origin((start + end) / 2, matrix_to_rpy(rot))}\n'
            f'      <geometry><cylinder radius="{_fmt([radius])}" length="{_fmt([length])}"/>'
            f'</geometry>\n      <material name="{material}"/>\n    </visual>\n'
            f'    <visual>\n      {_origin(end)}\n'
            f'      <geometry><sphere radius="{_fmt([radius * 1.05])}"/></geometry>\n'
            f'      <material name="joint"/>\n    </visual>\n')


def _link(name: str, body: str = '') -> str:
    return f'  <link name={quoteattr(name)}>\n{body}  </link>\n' if body else \
        f'  <link name={quoteattr(name)}/>\n'


def _joint(name, kind, parent, child, xyz, rpy=(0.0, 0.0, 0.0), index=None) -> str:
    text = (f'  <joint name="{name}" type="{kind}">\n    {_origin(xyz, rpy)}\n'
            f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n')
    if index is not None:
        text += (f'    <axis xyz="0 0 1"/>\n'
                 f'    <limit lower="{_fmt([-Q_MAX[index]])}" upper="{_fmt([Q_MAX[index]])}" '
                 f'effort="{_fmt([EFFORT[index]])}" velocity="{_fmt([QD_MAX[index]])}"/>\n')
    return text + '  </joint>\n'


def _box_inertia(mass: float, length: float, side: float) -> np.ndarray:
    """Solid bar along x of square section: I = m/12 diag(2 a^2, l^2 + a^2, l^2 + a^2)."""
    return mass / 12.0 * np.diag([2 * side ** 2, length ** 2 + side ** 2, length ** 2 + side ** 2])


@dataclass(frozen=True)
class PlanarGeometry:
    """The planar arm's free parameters (the paper gives none of them).

    Attributes:
        base_xy: planar joint 1 position in the world x, y [m].
        ceiling_z: planar joint 1 height [m].
        lengths: the two link lengths [m].
        drop: z offset down from each planar joint to the next joint (and to the iiwa base) [m].
    """

    base_xy: Tuple[float, float] = PLANAR_BASE_XY
    ceiling_z: float = CEILING_Z
    lengths: Tuple[float, float] = PLANAR_LENGTHS
    drop: float = PLANAR_DROP

    def __post_init__(self):
        if len(self.base_xy) != 2 or len(self.lengths) != 2:
            raise ValueError(f'base_xy and lengths need 2 entries, got {self.base_xy!r}, '
                             f'{self.lengths!r}')
        if min(self.lengths) <= 0.0 or self.drop < 0.0:
            raise ValueError(f'lengths must be > 0 and drop >= 0 [m], got {self.lengths!r}, '
                             f'{self.drop!r}')
        object.__setattr__(self, 'base_xy', tuple(float(v) for v in self.base_xy))
        object.__setattr__(self, 'lengths', tuple(float(v) for v in self.lengths))

    @property
    def iiwa_base_z(self) -> float:
        """Height of the iiwa base, ceiling_z - 2 drop [m] (the only height that matters)."""
        return self.ceiling_z - 2.0 * self.drop


def build_urdf(geometry: Optional[PlanarGeometry] = None) -> str:
    """Build the URDF text of the 9-dof robot (see the module docstring for the sources).

    Args:
        geometry: the planar arm (default: the identified one, the constants above).
    """
    g = PlanarGeometry() if geometry is None else geometry
    parts = ['<?xml version="1.0"?>\n',
             '<!-- Generated by predictive_ik/robot/make_urdf.py: KUKA iiwa14 (Drake parameters)'
             ' hung from a 2-dof planar ceiling arm, Faroni et al. 2019. -->\n',
             '<robot name="iiwa14_on_planar_arm">\n',
             '  <mujoco>\n    <compiler fusestatic="false" discardvisual="false" '
             'balanceinertia="false" inertiafromgeom="false" strippath="false" '
             'angle="radian"/>\n  </mujoco>\n']
    for name, rgba in COLORS.items():
        parts.append(f'  <material name="{name}"><color rgba="{_fmt(rgba)}"/></material>\n')
    parts.append(_link('world'))
    parent = 'world'
    origins = ((g.base_xy[0], g.base_xy[1], g.ceiling_z), (g.lengths[0], 0.0, -g.drop))
    for k in range(2):
        link = f'planar_link_{k + 1}'
        length, mass = g.lengths[k], PLANAR_MASSES[k]
        body = _inertial(mass, (length / 2, 0.0, -g.drop / 2),
                         _box_inertia(mass, length, PLANAR_BEAM))
        body += _segment((0.0, 0.0, 0.0), (length, 0.0, 0.0), PLANAR_RADIUS, 'planar')
        if g.drop > 0.0:
            body += _segment((length, 0.0, 0.0), (length, 0.0, -g.drop), PLANAR_RADIUS,
                             'planar')
        parts.append(_link(link, body))
        parts.append(_joint(JOINTS[k], 'revolute', parent, link, origins[k], index=k))
        parent = link
    # iiwa base: at (l2, 0, -drop) in planar link 2, turned 180 deg about x (hangs down).
    for i, (pos, quat, mass, com, principal, iquat) in enumerate(IIWA_BODIES):
        link = f'iiwa_link_{i}'
        rot_i = quat_to_matrix(iquat)
        body = _inertial(mass, com, rot_i @ np.diag(principal) @ rot_i.T)
        child_pos = IIWA_BODIES[i + 1][0] if i + 1 < len(IIWA_BODIES) else (0, 0, FLANGE_Z)
        body += _segment((0.0, 0.0, 0.0), child_pos, IIWA_RADIUS, 'iiwa')
        parts.append(_link(link, body))
        if i == 0:
            parts.append(_joint('iiwa_base_joint', 'fixed', parent, link,
                                (g.lengths[1], 0.0, -g.drop), (np.pi, 0.0, 0.0)))
        else:
            parts.append(_joint(JOINTS[i + 1], 'revolute', parent, link, pos,
                                matrix_to_rpy(quat_to_matrix(quat)), index=i + 1))
        parent = link
    parts.append(_link('elbow'))
    parts.append(_joint('elbow_joint', 'fixed', f'iiwa_link_{ELBOW_LINK}', 'elbow',
                        (0.0, 0.0, 0.0)))
    parts.append(_link('flange'))
    parts.append(_joint('flange_joint', 'fixed', 'iiwa_link_7', 'flange', (0.0, 0.0, FLANGE_Z)))
    r, h, m = TOOL_RADIUS, TOOL_LENGTH, TOOL_MASS
    tool_inertia = np.diag([m * (3 * r * r + h * h) / 12, m * (3 * r * r + h * h) / 12,
                            m * r * r / 2])   # uniform solid cylinder about its centre
    body = _inertial(m, (0.0, 0.0, h / 2), tool_inertia)
    body += (f'    <visual>\n      {_origin((0.0, 0.0, h / 2))}\n'
             f'      <geometry><cylinder radius="{_fmt([r])}" length="{_fmt([h])}"/></geometry>\n'
             f'      <material name="tool"/>\n    </visual>\n')
    parts.append(_link('tool', body))
    parts.append(_joint('tool_joint', 'fixed', 'flange', 'tool', (0.0, 0.0, 0.0)))
    parts.append(_link('tcp'))
    parts.append(_joint('tcp_joint', 'fixed', 'tool', 'tcp', (0.0, 0.0, h)))
    parts.append('</robot>\n')
    return ''.join(parts)


def main(argv=None) -> int:
    """Write the URDF to ``argv[0]`` (default: the packaged file)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else URDF_DIR / URDF_NAME
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(build_urdf(), encoding='utf-8')
    print(out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
