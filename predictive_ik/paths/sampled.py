"""A trajectory tabulated once and interpolated on the 1 ms path (quintic Hermite).

The closed-form paths cost some 25 small numpy operations per evaluation (timing law (27),
then the path); the IK evaluates p + 1 instants every tick. A table of x, x', x'' at knots
sigma_j = j h, interpolated by the quintic Hermite polynomial that matches all three at both
ends of the knot interval, gives the same values with a fixed, small number of operations
for any path type. For a C^6 trajectory the error is O(h^6) in x and O(h^5) in x'; on X1 at
T_tot = 0.5 s (11.8 m/s peak) with h = 1 ms it is below 1e-9 m and 1e-6 m/s (the tests measure
it against the closed form).
"""
from typing import Optional

from numba import njit
import numpy as np

from predictive_ik.errors import InputError

#: Default knot spacing h [s].
DEFAULT_STEP = 1e-3
#: Largest number of knot intervals of one table (18 floats each: about 29 MB).
MAX_INTERVALS = 200_000


def _hermite_coefficients() -> np.ndarray:
    """Return C (6, 6): basis_b(t) = sum_e C[e, b] t^e on [0, 1].

    The bases multiply (y0, h y0', h^2 y0'', y1, h y1', h^2 y1'') in this order: each one has
    value, first and second derivative 1 in its own slot at t = 0 or t = 1, 0 in the others.
    """
    rows = []
    for t in (0.0, 1.0):
        rows.append([t ** e for e in range(6)])
        rows.append([e * t ** (e - 1) if e >= 1 else 0.0 for e in range(6)])
        rows.append([e * (e - 1) * t ** (e - 2) if e >= 2 else 0.0 for e in range(6)])
    conditions = np.array(rows)                  # rows: (y0, y0', y0'', y1, y1', y1'')
    return np.linalg.inv(conditions)


class SampledTrajectory:
    """Table of a trajectory's x, x', x'' at sigma_j = j h, j = 0..N, h = T_tot / N.

    Between knots, with t = sigma / h - j in [0, 1] and g = (x_j, h x'_j, h^2 x''_j, x_{j+1},
    h x'_{j+1}, h^2 x''_{j+1}),

        x(sigma)   = sum_b B_b(t) g_b,        x'(sigma) = sum_b B_b'(t) g_b / h,
        x''(sigma) = sum_b B_b''(t) g_b / h^2,

    with the quintic Hermite bases B_b. sigma is clamped to [0, T_tot], where the trajectory
    rests (27). Everything other than ``evaluate`` is the exact trajectory's.

    Args:
        trajectory: a :class:`~predictive_ik.paths.Trajectory` (anything with ``duration`` and
            ``sample(sigmas) -> (x, x', x'')``).
        step: knot spacing h [s] (at most; a trajectory longer than MAX_INTERVALS steps gets
            MAX_INTERVALS intervals).
    """

    def __init__(self, trajectory, step: float = DEFAULT_STEP):
        if isinstance(trajectory, SampledTrajectory):
            trajectory = trajectory.exact
        step = float(step)
        if not step > 0.0:
            raise InputError(f'step must be > 0 s, got {step!r}')
        self.exact = trajectory
        t_tot = float(trajectory.duration)
        # a long trajectory gets MAX_INTERVALS wider intervals (its derivatives are small)
        n = min(max(int(np.ceil(t_tot / step - 1e-9)), 1), MAX_INTERVALS)
        self.h = t_tot / n
        self.intervals = n
        x, xd, xdd = trajectory.sample(np.arange(n + 1) * self.h)
        knots = np.concatenate([x, self.h * xd, self.h ** 2 * xdd], axis=1).reshape(n + 1, 3, 3)
        # row j holds both ends of interval j, g (6, 3) flattened, so that one row serves the
        # interval; row n repeats knot n at both ends: sigma >= T_tot (t = 0 in row n) needs no
        # special case
        ends = np.concatenate([knots[1:], knots[-1:]])
        self._table = np.ascontiguousarray(
            np.concatenate([knots, ends], axis=1).reshape(n + 1, 18))
        c = _hermite_coefficients()
        d = np.zeros_like(c)
        d[:-1] = c[1:] * np.arange(1, 6)[:, None]          # d/dt of the bases
        dd = np.zeros_like(c)
        dd[:-1] = d[1:] * np.arange(1, 6)[:, None]
        self._basis = np.ascontiguousarray(np.concatenate([c, d / self.h, dd / self.h ** 2],
                                                          axis=1))   # (6 powers, 18)
        self._no_xdd = np.zeros((0, 3))
        self._normal, self._peaks = _normal_table(xd, xdd)

    # ------------------------------------------------------------------ hot path
    def evaluate(self, sigmas: np.ndarray, out_x: np.ndarray, out_xd: np.ndarray,
                 out_xdd: Optional[np.ndarray] = None) -> None:
        """Write x, x', x'' at ``sigmas`` (k,) [s] into (k, 3) arrays; allocation-free."""
        _hermite(self._table, 1.0 / self.h, self.intervals, self._basis, sigmas, out_x, out_xd,
                 self._no_xdd if out_xdd is None else out_xdd, out_xdd is not None)

    def normal_peaks(self, sigmas: np.ndarray, out: np.ndarray) -> None:
        """Write the largest normal acceleration on each [sigma_i, sigma_i+1] into out[i].

        The normal part x''_n = x'' - (x'' . x') x' / |x'|^2 of the knot with the largest |x''_n|
        among the knots from floor(sigma_i / h) to ceil(sigma_i+1 / h) [m/s^2 at s = 1; at the
        rate s the TCP's is s^2 x''_n]; a range-maximum table built once makes it O(1) an
        interval. sigmas (k + 1,) non-decreasing [s], out (k, 3); allocation-free.
        """
        _range_peaks(self._peaks, self._normal, 1.0 / self.h, self.intervals, sigmas, out)

    # ------------------------------------------------------------------ the exact trajectory
    @property
    def duration(self) -> float:
        """Nominal duration T_tot [s]."""
        return self.exact.duration

    @property
    def length(self) -> float:
        """Path length L [m]."""
        return self.exact.length

    @property
    def path(self):
        """The geometric path."""
        return self.exact.path

    @property
    def timing(self):
        """The timing law (27)."""
        return self.exact.timing

    def __getattr__(self, name):
        """Everything else (eta, deta, x, sample, ...) is the exact trajectory's."""
        if name.startswith('_') or name == 'exact':
            raise AttributeError(name)
        return getattr(self.exact, name)

    def __repr__(self) -> str:
        return f'SampledTrajectory({self.exact!r}, h={self.h!r})'


@njit(cache=True, nogil=True)
def _hermite(table, inv_h, intervals, basis, sigmas, out_x, out_xd, out_xdd, want_xdd):
    """x^(d)(sigma) = sum_b B_b^(d)(t) g_b over the row g of sigma's interval (Horner in t)."""
    for i in range(sigmas.shape[0]):
        u = min(max(sigmas[i] * inv_h, 0.0), float(intervals))
        j = int(np.floor(u))
        t = u - j
        for a in range(3):
            out_x[i, a] = 0.0
            out_xd[i, a] = 0.0
            if want_xdd:
                out_xdd[i, a] = 0.0
        for bb in range(6):
            wx = basis[5, bb]
            wd = basis[5, 6 + bb]
            wdd = basis[5, 12 + bb]
            for e in range(4, -1, -1):
                wx = wx * t + basis[e, bb]
                wd = wd * t + basis[e, 6 + bb]
                wdd = wdd * t + basis[e, 12 + bb]
            for a in range(3):
                g = table[j, 3 * bb + a]
                out_x[i, a] += wx * g
                out_xd[i, a] += wd * g
                if want_xdd:
                    out_xdd[i, a] += wdd * g


def _normal_table(xd: np.ndarray, xdd: np.ndarray):
    """Return the knots' normal accelerations (N + 1, 3) and their range-maximum table.

    peaks[k, j] is the knot of largest |x''_n| among j .. j + 2^k - 1 (clipped at N), so the
    maximum over j0 .. j1 is the larger of peaks[k, j0] and peaks[k, j1 - 2^k + 1] with
    2^k <= j1 - j0 + 1 < 2^(k + 1).
    """
    speed2 = np.einsum('ij,ij->i', xd, xd)
    along = np.einsum('ij,ij->i', xdd, xd) / np.where(speed2 > 0.0, speed2, 1.0)
    normal = np.ascontiguousarray(xdd - along[:, None] * xd)
    normal[speed2 <= 0.0] = 0.0      # at rest the path does not bend the TCP's motion
    mag = np.einsum('ij,ij->i', normal, normal)
    count = mag.shape[0]
    levels = max(1, int(np.floor(np.log2(count))) + 1)
    peaks = np.zeros((levels, count), dtype=np.int32)
    peaks[0] = np.arange(count, dtype=np.int32)
    for k in range(1, levels):
        half = 1 << (k - 1)
        a = peaks[k - 1]
        b = np.concatenate([a[half:], a[-1:].repeat(half)])
        peaks[k] = np.where(mag[b] > mag[a], b, a)
    return normal, peaks


@njit(cache=True, nogil=True)
def _range_peaks(peaks, normal, inv_h, intervals, sigmas, out):
    """out[i] = normal[argmax |normal| over the knots of [sigmas[i], sigmas[i + 1]]]."""
    for i in range(out.shape[0]):
        j0 = int(np.floor(min(max(sigmas[i] * inv_h, 0.0), float(intervals))))
        j1 = int(np.ceil(min(max(sigmas[i + 1] * inv_h, 0.0), float(intervals))))
        if j1 < j0:
            j0, j1 = j1, j0
        k = 0
        while (2 << k) <= j1 - j0 + 1:
            k += 1
        a, b = peaks[k, j0], peaks[k, j1 - (1 << k) + 1]
        ma = normal[a, 0] ** 2 + normal[a, 1] ** 2 + normal[a, 2] ** 2
        mb = normal[b, 0] ** 2 + normal[b, 1] ** 2 + normal[b, 2] ** 2
        best = b if mb > ma else a
        for c in range(3):
            out[i, c] = normal[best, c]
