# Reference paths of Faroni et al. (T-RO 2019), Section IV, and their nominal durations T_tot [s].
# Format: predictive_ik/paths/path_file.py. Lengths [m], angles [rad].
paths:
  # X1: circle in the plane x = 0.35 m, centre P1 = (0.35, -0.3, 1.3) m, R = 0.25 m, performed
  # twice; starts at angle 0 from +y, i.e. at (0.35, -0.05, 1.3) m, first moving towards +z.
  - name: X1
    kind: circle
    center: [0.35, -0.3, 1.3]
    radius: 0.25
    normal: [1.0, 0.0, 0.0]
    ref_dir: [0.0, 1.0, 0.0]
    start_angle: 0.0
    turns: 2
    t_tot: [0.5, 1.0, 2.0, 4.0]
  # X2: z = 1.2 + 0.2 sin(4 pi - 8 pi x) in the plane y = 0.1 m, from P2 = (0.5, 0.1, 1.2) m
  # (printed as (0.5, 1, 1.2)) to P3 = (0, 0.1, 1.2) m: a sine of 2 cycles about the chord
  # P2 -> P3, c(u) = P2 + u (P3 - P2) + 0.2 sin(2 pi 2 u) z, u in [0, 1].
  - name: X2
    kind: sine
    start: [0.5, 0.1, 1.2]
    end: [0.0, 0.1, 1.2]
    amplitude: 0.2
    cycles: 2
    phase: 0.0
    lateral: [0.0, 0.0, 1.0]
    t_tot: [0.8, 1.2, 1.6, 2.0]
