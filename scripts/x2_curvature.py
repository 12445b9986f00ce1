#!/usr/bin/env python3
"""Curvature of X2's crests and the TCP acceleration its nominal timing asks (docs/robot.md).

X2 as printed: z = 1.2 + A sin(4 pi - k x), A = 0.2 m, k = 8 pi rad/m, x from 0.5 to 0 m. At a
crest the curvature is kappa = A k^2. With the quintic timing law (27) the speed at arc length
l is v = L eta'(sigma) / T_tot with eta(sigma) = l / L, and the normal acceleration v^2 kappa.

    .venv/bin/python scripts/x2_curvature.py
"""
import numpy as np

AMPLITUDE, WAVENUMBER = 0.2, 8.0 * np.pi      # [m], [rad/m]
SAMPLES = 2_000_001
T_TOTS = (0.8, 1.2, 1.6, 2.0)                 # the paper's X2 durations [s]


def main() -> int:
    """Print the crest radius, the path length and v, v^2 kappa at each crest per T_tot."""
    kappa_crest = AMPLITUDE * WAVENUMBER ** 2
    print(f'crest curvature A k^2 = {kappa_crest:.2f} 1/m, radius {1e3 / kappa_crest:.2f} mm')
    x = np.linspace(0.5, 0.0, SAMPLES)
    phase = 4.0 * np.pi - WAVENUMBER * x
    z = 1.2 + AMPLITUDE * np.sin(phase)
    ell = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(z)))])
    length = ell[-1]
    slope = -AMPLITUDE * WAVENUMBER * np.cos(phase)
    kappa = AMPLITUDE * WAVENUMBER ** 2 * np.abs(np.sin(phase)) / (1.0 + slope ** 2) ** 1.5
    crests = np.flatnonzero(np.abs(np.sin(phase)) > 1.0 - 1e-12)
    crests = [c[len(c) // 2] for c in np.split(crests, np.flatnonzero(np.diff(crests) > 1) + 1)]
    print(f'path length L = {length:.4f} m')
    r = np.linspace(0.0, 1.0, SAMPLES)                  # sigma / T_tot
    eta = 10 * r ** 3 - 15 * r ** 4 + 6 * r ** 5
    for t_tot in T_TOTS:
        cells = []
        for i in crests:
            ri = r[min(np.searchsorted(eta, ell[i] / length), SAMPLES - 1)]
            v = length * (30 * ri ** 2 - 60 * ri ** 3 + 30 * ri ** 4) / t_tot
            cells.append(f'x {x[i]:.4f} m: v {v:.2f} m/s, a_n {v * v * kappa[i]:.0f} m/s^2')
        print(f'T_tot {t_tot:.1f} s: ' + '; '.join(cells))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
