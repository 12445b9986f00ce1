#!/usr/bin/env python3
"""Write config/path_set.yaml: the evaluation's own path set (issue 13), from fixed seeds.

Shapes (all in the region of X1 and X2: x in [0, 0.6], y in [-0.6, 0.2], z in [1.0, 1.6] m):
a rounded square with tight corners, a slot (long straight sides, tight U-turns), a
figure-eight, a helix, two random smooth splines (seeds 1 and 2), a long straight line, a
path along the top of the workspace (just below the iiwa base of the identified geometry) and
X1, X2. Every shape is written as points through which the path file's C^2 spline passes
(``kind: points``), sampled at most SPACING apart on the arcs, 6 decimals (1 um: the rounding
adds no visible curvature). Each entry has a fast T_tot (the local method must scale, s < 1)
and a slow one (s ~ 1), chosen from local-method runs on the nominal paths (see the header).

With ``--holdout`` it writes config/path_set_holdout.yaml instead: shapes the method was never
tuned on (four more random splines, a tilted circle, a zigzag, a spiral, a path along the
bottom of the region), made once to check that the shipped configuration generalises
(docs/evaluation.md; results in docs/results/pathset_holdout.md). Tests only check its
format, so that it stays held out.

With ``--holdout2`` it writes config/path_set_holdout2.yaml: a second held-out set, made at
stop 24 after every method change up to then (a trefoil knot, a Lissajous curve, a star with
36 deg tips, a raster, a pick-and-place arch, a wave and four more random splines), its T_tot
from each path's length (HOLDOUT2_SPEEDS), not from runs.

With ``--holdout3`` it writes config/path_set_holdout3.yaml: a third held-out set, made at
stop 31 after the blended preview (a three-petal rose, a limacon with an inner loop, a square
spiral, an ellipse 0.5 x 0.12 m, a circle at the far reach, a vertical zigzag in depth, a
straight stroke out and back, a 5 mm fillet, and two random splines of 12 points), its T_tot
from each length as the second's.

Usage: ``scripts/make_path_set.py [--holdout | --holdout2 | --holdout3] [--out FILE]
[--check]``;
``--check`` runs the static IK of the evaluation along every path (nominal and perturbed
seeds 1-3).
"""
import argparse
from pathlib import Path
import sys

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / 'config' / 'path_set.yaml'
HOLDOUT_OUT = ROOT / 'config' / 'path_set_holdout.yaml'
HOLDOUT2_OUT = ROOT / 'config' / 'path_set_holdout2.yaml'
HOLDOUT3_OUT = ROOT / 'config' / 'path_set_holdout3.yaml'
#: Largest distance between consecutive points on curved parts [m].
SPACING = 0.01
#: Decimals written [m].
DECIMALS = 6


def rounded_rectangle(center, u, v, width, height, radius, spacing=SPACING):
    """Return a closed rounded rectangle in the plane (u, v) through center [m].

    It starts in the middle of the -v side and runs counter-clockwise about u x v; the corner
    arcs have points every <= spacing [m].
    """
    c, u, v = (np.asarray(a, dtype=float) for a in (center, u, v))
    a, b = width / 2 - radius, height / 2 - radius
    # corners (centre in (u, v) coordinates, start angle)
    corners = (((a, -b), -np.pi / 2), ((a, b), 0.0), ((-a, b), np.pi / 2),
               ((-a, -b), np.pi))
    pts = [(0.0, -height / 2)]
    for (cu, cv), th0 in corners:
        start = (cu + radius * np.cos(th0), cv + radius * np.sin(th0))
        prev = pts[-1]
        pts += _segment(prev, start, spacing * 5)[1:]
        n = max(2, int(np.ceil(radius * np.pi / 2 / spacing)))
        th = th0 + np.linspace(0.0, np.pi / 2, n + 1)
        pts += [(cu + radius * np.cos(t), cv + radius * np.sin(t)) for t in th[1:]]
    pts += _segment(pts[-1], (0.0, -height / 2), spacing * 5)[1:]
    uv = np.array(pts)
    return c + uv[:, :1] * u + uv[:, 1:] * v


def _segment(p0, p1, spacing):
    """Points from p0 to p1 (both included) at most spacing apart, denser at both ends."""
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    length = float(np.linalg.norm(p1 - p0))
    if length < 1e-12:
        return [tuple(p0)]
    n = max(1, int(np.ceil(length / spacing)))
    # cosine spacing: short steps next to the arcs keep the spline from bulging there
    f = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, n + 3))
    return [tuple(p0 + t * (p1 - p0)) for t in f]


def figure_eight(center, half_width, half_height, depth, n=96):
    """Return a figure-eight (Gerono lemniscate) in y-z, bent in x: one loop, n intervals."""
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    c = np.asarray(center, dtype=float)
    return c + np.stack([depth * np.cos(t), half_width * np.sin(t),
                         half_height * np.sin(2 * t)], axis=1)


def helix(center_xy, radius, z0, z1, turns, per_turn=32):
    """Return a helix about a vertical axis from z0 to z1 [m]."""
    n = int(round(turns * per_turn))
    t = np.linspace(0.0, 2 * np.pi * turns, n + 1)
    cx, cy = center_xy
    return np.stack([cx + radius * np.cos(t), cy + radius * np.sin(t),
                     np.linspace(z0, z1, n + 1)], axis=1)


def filleted_polyline(center, u, v, corners, radius, spacing=SPACING):
    """Return an open polyline through corners (in the plane (u, v) about center) [m].

    Every inner corner is rounded by an arc of the given radius, with points every <= spacing.
    """
    c, u, v = (np.asarray(a, dtype=float) for a in (center, u, v))
    P = np.asarray(corners, dtype=float)
    pts = [tuple(P[0])]
    for a, b, d in zip(P[:-2], P[1:-1], P[2:]):
        t0, t1 = (a - b) / np.linalg.norm(a - b), (d - b) / np.linalg.norm(d - b)
        half = 0.5 * np.arccos(np.clip(t0 @ t1, -1.0, 1.0))      # half the inner angle
        p_in, p_out = b + t0 * radius / np.tan(half), b + t1 * radius / np.tan(half)
        centre = b + (t0 + t1) / np.linalg.norm(t0 + t1) * radius / np.sin(half)
        th0, th1 = (np.arctan2(w[1], w[0]) for w in (p_in - centre, p_out - centre))
        sweep = (th1 - th0 + np.pi) % (2 * np.pi) - np.pi
        n = max(2, int(np.ceil(radius * abs(sweep) / spacing)))
        pts += _segment(pts[-1], p_in, spacing * 5)[1:]
        pts += [(centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t))
                for t in th0 + np.linspace(0.0, sweep, n + 1)[1:]]
    pts += _segment(pts[-1], P[-1], spacing * 5)[1:]
    uv = np.array(pts)
    return c + uv[:, :1] * u + uv[:, 1:] * v


def spiral(center, r0, r1, turns, per_turn=48):
    """Return an Archimedean spiral in the horizontal plane through center, radius r0 -> r1."""
    n = int(round(turns * per_turn))
    t = np.linspace(0.0, 2 * np.pi * turns, n + 1)
    r = np.linspace(r0, r1, n + 1)
    return np.asarray(center, dtype=float) + np.stack(
        [r * np.cos(t), r * np.sin(t), np.zeros_like(t)], axis=1)


def tilted_circle(center, radius, normal, n=64):
    """Return one turn of a circle about the unit normal's direction, n intervals."""
    w = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    a = np.cross(w, (0.0, 0.0, 1.0))
    a /= np.linalg.norm(a)
    b = np.cross(w, a)
    t = np.linspace(0.0, 2 * np.pi, n + 1)[:, None]
    return np.asarray(center, dtype=float) + radius * (np.cos(t) * a + np.sin(t) * b)


def trefoil(center, scale, n=120):
    """Return a trefoil knot about center: its loops in y-z, its crossings 0.5 scale deep in x."""
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    loops_y, loops_z = np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t)
    return np.asarray(center, dtype=float) + scale * np.stack(
        [-0.5 * np.sin(3 * t), loops_y, loops_z], axis=1)


def lissajous(center, half_y, half_z, n=160):
    """Return the closed 3:2 Lissajous curve y = half_y sin 3t, z = half_z sin 2t about center."""
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    return np.asarray(center, dtype=float) + np.stack(
        [np.zeros_like(t), half_y * np.sin(3 * t), half_z * np.sin(2 * t)], axis=1)


def star(center, circumradius, radius):
    """Return a closed pentagram in y-z, its five 36 deg tips filleted."""
    angles = np.pi / 2 + np.arange(6) * 4 * np.pi / 5
    tips = [(circumradius * np.cos(a), circumradius * np.sin(a)) for a in angles]
    start = tuple(0.5 * (np.asarray(tips[0]) + np.asarray(tips[1])))   # mid-stroke: every
    return filleted_polyline(center, (0, 1, 0), (0, 0, 1),              # tip is inner
                             [start] + tips[1:] + [start], radius)


def raster(center, u, v, length, pitch, strokes, radius):
    """Return a lawn-mower pattern: strokes along u, pitch apart along v, filleted."""
    corners = []
    for k in range(strokes):
        w = (k - 0.5 * (strokes - 1)) * pitch
        ends = [(-0.5 * length, w), (0.5 * length, w)]
        corners += ends if k % 2 == 0 else ends[::-1]
    return filleted_polyline(center, u, v, corners, radius)


def arch(a, b, z_top, radius):
    """Return a pick-and-place move: up from a to z_top, across, down to b; corners filleted."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    u = np.array([b[0] - a[0], b[1] - a[1], 0.0])
    span = float(np.linalg.norm(u))
    corners = [(0.0, 0.0), (0.0, z_top - a[2]), (span, z_top - a[2]), (span, b[2] - a[2])]
    return filleted_polyline(a, u / span, (0, 0, 1), corners, radius)


def wave(start, end, amplitude, cycles, n=240):
    """Return a sine of the given cycles about the segment start -> end, horizontally."""
    s, e = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    lateral = np.cross(e - s, (0.0, 0.0, 1.0))
    lateral /= np.linalg.norm(lateral)
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return s + t * (e - s) + amplitude * np.sin(2 * np.pi * cycles * t) * lateral


def random_spline(seed, n=8, low=(0.05, -0.55, 1.05), high=(0.55, 0.15, 1.55),
                  min_step=0.15, max_turn=np.deg2rad(100.0)):
    """Return n random points in a box, consecutive ones >= min_step apart, turns <= max_turn.

    Drawn again (same generator) until the spline through them stays in the box.
    """
    from predictive_ik.paths import SplinePath
    rng = np.random.default_rng(seed)
    low, high = np.asarray(low), np.asarray(high)
    while True:
        pts = [rng.uniform(low, high)]
        while len(pts) < n:
            p = rng.uniform(low, high)
            if np.linalg.norm(p - pts[-1]) < min_step:
                continue
            if len(pts) >= 2:
                d0, d1 = pts[-1] - pts[-2], p - pts[-1]
                cos = d0 @ d1 / (np.linalg.norm(d0) * np.linalg.norm(d1))
                if np.arccos(np.clip(cos, -1.0, 1.0)) > max_turn:
                    continue
            pts.append(p)
        pts = np.round(np.array(pts), DECIMALS)
        path = SplinePath(pts)
        xs = path.points(np.linspace(0.0, path.length, 2000))
        if np.all(xs >= low - 1e-9) and np.all(xs <= high + 1e-9):
            return pts


def polar(center, u, v, radius_of, n=240):
    """Return the closed polar curve r(t) = radius_of(t), t in [0, 2 pi], in the plane (u, v)."""
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    r = radius_of(t)
    c, u, v = (np.asarray(a, dtype=float) for a in (center, u, v))
    return c + (r * np.cos(t))[:, None] * u + (r * np.sin(t))[:, None] * v


def ellipse(center, u, v, half_u, half_v, n=160):
    """Return one turn of the ellipse of half-axes half_u, half_v in the plane (u, v)."""
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    c, u, v = (np.asarray(a, dtype=float) for a in (center, u, v))
    return c + (half_u * np.cos(t))[:, None] * u + (half_v * np.sin(t))[:, None] * v


def square_spiral(center, u, v, first, shrink, sides, radius):
    """Return a square spiral inwards: sides of first, first, first - shrink, ... [m]."""
    corners, p, d = [(0.0, 0.0)], np.zeros(2), np.array([1.0, 0.0])
    for k in range(sides):
        p = p + d * (first - shrink * ((k + 1) // 2))
        corners.append(tuple(p))
        d = np.array([-d[1], d[0]])
    corners = np.asarray(corners) - np.mean(corners, axis=0)
    return filleted_polyline(center, u, v, corners, radius)


def _points_yaml(pts) -> str:
    rows = [f'[{", ".join(f"{v:.{DECIMALS}f}" for v in p)}]' for p in np.asarray(pts)]
    return '[' + ',\n      '.join(rows) + ']'


def entries():
    """Return the path set: (name, comment, points (k, 3) [m], (fast, slow) T_tot [s], pert)."""
    y_x1 = (0.35, -0.3, 1.3)
    return [
        ('square', 'rounded square 0.4 m in the plane x = 0.35 (as X1), corner radius 0.03 m',
         rounded_rectangle(y_x1, (0, 1, 0), (0, 0, 1), 0.4, 0.4, 0.03), (1.2, 4.0), 'shift'),
        ('slot', 'slot 0.5 x 0.12 m in the horizontal plane z = 1.15: long straight sides, '
         'U-turns of radius 0.05 m',
         rounded_rectangle((0.3, -0.25, 1.15), (0.6, -0.8, 0), (0.8, 0.6, 0), 0.5, 0.12, 0.05),
         (1.0, 3.0), 'shift'),
        ('figure8', 'figure-eight 0.5 x 0.3 m in y-z, bent 0.1 m in x',
         figure_eight((0.3, -0.25, 1.3), 0.25, 0.15, 0.1), (1.0, 5.0), 'shift'),
        ('helix', 'helix of radius 0.15 m about the vertical through (0.3, -0.25), 3 turns '
         'from z = 1.05 to 1.55 m', helix((0.3, -0.25), 0.15, 1.05, 1.55, 3), (2.0, 6.0),
         'shift'),
        ('spline1', 'random smooth spline, 8 points (seed 1)', random_spline(1), (1.2, 4.0),
         'points'),
        ('spline2', 'random smooth spline, 8 points (seed 2)', random_spline(2), (1.2, 4.0),
         'points'),
        ('line', 'long straight line across the region, 0.99 m',
         np.array([[0.05, -0.55, 1.05], [0.55, 0.15, 1.55]]), (0.3, 2.0), 'points'),
        ('top', 'rounded rectangle 0.5 x 0.6 m along the top of the region, z = 1.575 m, '
         '0.125 m below the iiwa base of the identified robot (1.70 m): the arm folded up',
         rounded_rectangle((0.3, -0.2, 1.575), (1, 0, 0), (0, 1, 0), 0.5, 0.6, 0.1),
         (1.2, 6.0), 'shift'),
    ]


def holdout_entries():
    """Return the held-out set, as entries(): shapes of other kinds and other seeds.

    T_tot: 1 s fast and 3 s slow for all (local method, nominal: s_mean 0.43-0.63 at 1 s,
    0.94-1.0 at 3 s), the tilted circle 0.5 s fast (its 1 s gives s_mean 0.95). Random spline
    seed 4 is skipped: its draw does not end (the turn and step rules reject every point).
    """
    h = 0.5 ** 0.5
    splines = [(f'spline{k}', f'random smooth spline, 8 points (seed {k})', random_spline(k),
                (1.0, 3.0), 'points') for k in (3, 5, 6, 7)]
    return splines + [
        ('tilted_circle', 'circle of radius 0.2 m about (1, 1, 1) through (0.3, -0.25, 1.3)',
         tilted_circle((0.3, -0.25, 1.3), 0.2, (1, 1, 1)), (0.5, 3.0), 'shift'),
        ('zigzag', 'zigzag of four 0.34 m strokes in the plane x = 0.3, corners rounded to '
         '0.02 m', filleted_polyline((0.3, -0.25, 1.3), (0, 1, 0), (0, 0, 1),
                                     [(-0.3, -0.15), (-0.15, 0.15), (0.0, -0.15),
                                      (0.15, 0.15), (0.3, -0.15)], 0.02), (1.0, 3.0), 'shift'),
        ('spiral', 'spiral at z = 1.25 m, radius 0.04 -> 0.24 m in 2 turns',
         spiral((0.3, -0.25, 1.25), 0.04, 0.24, 2), (1.0, 3.0), 'shift'),
        ('bottom', 'rounded rectangle 0.45 x 0.3 m at the bottom of the region, z = 1.05 m: '
         'the arm stretched down',
         rounded_rectangle((0.3, -0.2, 1.05), (h, -h, 0), (h, h, 0), 0.45, 0.3, 0.06),
         (1.0, 3.0), 'shift'),
    ]


#: The second held-out set's speeds: T_tot = L / v at these mean TCP speeds [m/s], fast and
#: slow, rounded to 0.1 s (fixed before any predictive run; the local method, nominal paths:
#: s_mean 0.42-0.80 fast, 0.99-1.0 slow).
HOLDOUT2_SPEEDS = (1.5, 0.35)


def _timed_by_speed(shapes):
    """Return entries() rows of (name, comment, points, pert): T_tot = L / v, HOLDOUT2_SPEEDS."""
    from predictive_ik.paths import SplinePath
    out = []
    for name, comment, pts, pert in shapes:
        pts = np.round(np.asarray(pts, dtype=float), DECIMALS)
        length = SplinePath(pts).length
        t_tot = tuple(round(length / v, 1) for v in HOLDOUT2_SPEEDS)
        out.append((name, comment, pts, t_tot, pert))
    return out


def holdout2_entries():
    """Return the second held-out set (stop 24), as entries(): ten shapes of other kinds.

    Made after every method change up to then, so that none was measured on it: a trefoil
    knot, a 3:2 Lissajous curve, a five-pointed star (36 deg tips, 0.02 m fillets), a raster
    pattern, a pick-and-place arch, a gentle wave and random splines of seeds 8-11. T_tot by
    HOLDOUT2_SPEEDS from each path's length, not from any run.
    """
    h = [('trefoil', 'trefoil knot, loops 0.38 x 0.35 m in y-z, crossings 0.07 m deep in x',
          trefoil((0.3, -0.25, 1.3), 0.07), 'shift'),
         ('lissajous', '3:2 Lissajous curve 0.5 x 0.4 m in the plane x = 0.4',
          lissajous((0.4, -0.25, 1.3), 0.25, 0.2), 'shift'),
         ('star', 'five-pointed star of circumradius 0.22 m in the plane x = 0.35, tips '
          'filleted to 0.02 m', star((0.35, -0.25, 1.3), 0.22, 0.02), 'shift'),
         ('raster', 'raster of four 0.45 m strokes 0.12 m apart at z = 1.2 m, U-turns of '
          'radius 0.04 m', raster((0.3, -0.2, 1.2), (0.6, -0.8, 0), (0.8, 0.6, 0), 0.45, 0.12,
                                  4, 0.04), 'shift'),
         ('arch', 'pick and place: 0.35 m up, 0.68 m across at z = 1.45 m, 0.35 m down, '
          'corners filleted to 0.05 m', arch((0.5, -0.5, 1.1), (0.1, 0.05, 1.1), 1.45, 0.05),
          'shift'),
         ('wave', 'wave of 3 cycles, amplitude 0.05 m, about a 0.78 m segment at z = 1.4 m',
          wave((0.05, -0.5, 1.4), (0.55, 0.1, 1.4), 0.05, 3), 'shift')]
    h += [(f'spline{k}', f'random smooth spline, 8 points (seed {k})', random_spline(k),
           'points') for k in (8, 9, 10, 11)]
    return _timed_by_speed(h)


def holdout3_entries():
    """Return the third held-out set (stop 31), as entries(): ten shapes of other kinds again.

    Made after the blended preview (stop 30), so that no method change was measured on it:
    tight petal tips, an inner loop, shrinking square turns, an eccentric ellipse, the far
    reach, depth strokes, a reversal, a near-corner and two longer random splines (seeds 12,
    13). T_tot by HOLDOUT2_SPEEDS from each path's length, not from any run.
    """
    y, z, x = (0, 1, 0), (0, 0, 1), (1, 0, 0)
    h = [('rose', 'three-petal rose r = 0.2 cos 3t m in the plane x = 0.35, tips of radius '
          '0.02 m', polar((0.35, -0.25, 1.3), y, z, lambda t: 0.2 * np.cos(3 * t), 360),
          'shift'),
         ('limacon', 'limacon r = 0.07 + 0.14 cos t m in y-z (x = 0.3): an inner loop',
          polar((0.3, -0.3, 1.3), y, z, lambda t: 0.07 + 0.14 * np.cos(t)), 'shift'),
         ('squarespiral', 'square spiral inwards in the plane z = 1.25 m, sides 0.4 m '
          'shrinking by 0.06 m, corners filleted to 0.02 m',
          square_spiral((0.3, -0.25, 1.25), x, y, 0.4, 0.06, 9, 0.02), 'shift'),
         ('ellipse', 'ellipse 0.5 x 0.12 m in a plane tilted 45 deg about y: tight ends',
          ellipse((0.3, -0.25, 1.3), (0, 1, 0), (0.5 ** 0.5, 0, 0.5 ** 0.5), 0.25, 0.06),
          'shift'),
         ('farcircle', 'circle of radius 0.12 m in the plane x = 0.58 m, at the far reach',
          tilted_circle((0.58, -0.2, 1.3), 0.12, (1, 0, 0)), 'shift'),
         ('depthzigzag', 'zigzag of 0.4 m strokes in depth (x) in the plane y = -0.2, four '
          'of them 0.1 m apart in z, corners filleted to 0.03 m',
          filleted_polyline((0.3, -0.2, 1.3), x, z, [(-0.2, -0.15), (0.2, -0.05),
                                                     (-0.2, 0.05), (0.2, 0.15)], 0.03),
          'shift'),
         ('outback', 'a 0.6 m straight stroke out and back along it, turned on a 0.03 m '
          'half-circle', filleted_polyline((0.3, -0.25, 1.2), (0.6, -0.8, 0), (0.8, 0.6, 0),
                                           [(-0.3, 0.0), (0.3, 0.0), (0.3, 0.06),
                                            (-0.3, 0.06)], 0.03), 'shift'),
         ('sharp', 'an L of 0.4 m legs in the plane x = 0.35, its corner filleted to 5 mm',
          filleted_polyline((0.35, -0.25, 1.3), y, z,
                            [(-0.2, 0.2), (-0.2, -0.2), (0.2, -0.2)], 0.005), 'shift')]
    h += [(f'spline{k}', f'random smooth spline, 12 points (seed {k})',
           random_spline(k, n=12), 'points') for k in (12, 13)]
    return _timed_by_speed(h)


HOLDOUT3_HEADER = """\
# Third held-out set (issue 13, stop 31): generated by scripts/make_path_set.py --holdout3
# (do not edit by hand). Ten shapes made after the blended preview, never tuned on; T_tot from
# each length at mean TCP speeds of 1.5 and 0.35 m/s. Format and keys as config/path_set.yaml.
# Run: scripts/evaluate_pathset.py --path-file config/path_set_holdout3.yaml
# (docs/results/pathset_holdout3.md).
paths:
"""


HOLDOUT2_HEADER = """\
# Second held-out set (issue 13, stop 24): generated by scripts/make_path_set.py --holdout2
# (do not edit by hand). Ten shapes made after the last method change, never tuned on; T_tot
# from each length at mean TCP speeds of 1.5 and 0.35 m/s. Format and keys as
# config/path_set.yaml. Run: scripts/evaluate_pathset.py --path-file
# config/path_set_holdout2.yaml (docs/results/pathset_holdout2.md).
paths:
"""


HOLDOUT_HEADER = """\
# Held-out paths (issue 13): generated by scripts/make_path_set.py --holdout (do not edit by
# hand). Shapes that the method was never tuned on, kept out of the tests; the format and keys
# are those of config/path_set.yaml. Run: scripts/evaluate_pathset.py --path-file
# config/path_set_holdout.yaml (docs/results/pathset_holdout.md).
paths:
"""

HEADER = """\
# The evaluation's path set (issue 13): generated by scripts/make_path_set.py (do not edit by
# hand; change the script and re-run it). Format: predictive_ik/paths/path_file.py, plus the
# evaluation's keys (predictive_ik/evaluation/experiment.py): formulation, perturbation
# (points: each point shifted by U(-0.05, 0.05) m per coordinate; shift: the whole path shifted
# by one such draw, its shape kept). Lengths [m], T_tot [s]: a fast one (the local method has to
# scale, s < 1) and a slow one (s about 1). Local method, nominal paths, s_mean at the fast /
# slow T_tot: 0.33-0.73 / 0.95-1.0 on the identified robot (planar joint 1 at (0, 0.6, 1.94) m,
# commit c460c31), 0.15-0.65 / 0.82-1.0 on the first guess (joint 1 at (0, 0, 2.55) m). Region
# of X1 / X2: x in [0, 0.6], y in [-0.6, 0.2], z in [1.0, 1.6] m; every entry (nominal and
# seeds 1-3) is reached by the static IK on both (test/test_path_set.py, make_path_set.py
# --check).
# Run: predictive-ik-eval --path-file config/path_set.yaml, or scripts/evaluate_pathset.py.
paths:
"""

PAPER = """\
  # X1, X2 of the paper (config/paper_paths.yaml): X1 at the paper's fastest and slowest T_tot,
  # X2 at its fastest and at 4 s (the local method still scales at the paper's 2 s: s 0.54)
  - name: X1
    kind: circle
    center: [0.35, -0.3, 1.3]
    radius: 0.25
    normal: [1.0, 0.0, 0.0]
    ref_dir: [0.0, 1.0, 0.0]
    start_angle: 0.0
    turns: 2
    t_tot: [0.5, 4.0]
  - name: X2
    kind: sine
    start: [0.5, 0.1, 1.2]
    end: [0.0, 0.1, 1.2]
    amplitude: 0.2
    cycles: 2
    phase: 0.0
    lateral: [0.0, 0.0, 1.0]
    t_tot: [0.8, 4.0]
"""


#: The sets this script writes: name -> (header, entries, default output file).
SETS = {'main': (HEADER, entries, DEFAULT_OUT),
        'holdout': (HOLDOUT_HEADER, holdout_entries, HOLDOUT_OUT),
        'holdout2': (HOLDOUT2_HEADER, holdout2_entries, HOLDOUT2_OUT),
        'holdout3': (HOLDOUT3_HEADER, holdout3_entries, HOLDOUT3_OUT)}


def render(which: str = 'main') -> str:
    """Return the YAML text of one set of SETS (the paper's X1 and X2 only in 'main')."""
    header, rows, _ = SETS[which]
    out = [header]
    for name, comment, pts, t_tot, pert in rows():
        out.append(f'  # {comment}\n')
        out.append(f'  - name: {name}\n    kind: points\n')
        out.append(f'    t_tot: [{", ".join(f"{t:g}" for t in t_tot)}]\n')
        out.append(f'    perturbation: {pert}\n')
        out.append(f'    points: {_points_yaml(pts)}\n')
    if which == 'main':
        out.append(PAPER)
    return ''.join(out)


def main(argv=None) -> int:
    """Write the file; with --check, report the static-IK reach of every path."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    which = p.add_mutually_exclusive_group()
    which.add_argument('--holdout', dest='which', action='store_const', const='holdout',
                       default='main', help='write the held-out set')
    which.add_argument('--holdout2', dest='which', action='store_const', const='holdout2',
                       help='write the second held-out set')
    which.add_argument('--holdout3', dest='which', action='store_const', const='holdout3',
                       help='write the third held-out set')
    p.add_argument('--out', default=None, help='output file (default: config/path_set.yaml, '
                   "or the held-out set's file in config/)")
    p.add_argument('--check', action='store_true', help='static IK along every path')
    args = p.parse_args(argv)
    if args.out is None:
        args.out = str(SETS[args.which][2])
    Path(args.out).write_text(render(args.which))
    print(f'wrote {args.out}')
    if args.check:
        from predictive_ik.evaluation.reachability import check_path_file
        bad = 0
        for line, ok in check_path_file(args.out, seeds=(0, 1, 2, 3)):
            print(line)
            bad += not ok
        return 1 if bad else 0
    return 0


if __name__ == '__main__':
    sys.exit(main())
