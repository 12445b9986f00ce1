"""Desired task x(sigma): a geometric path traversed with the timing law (27)."""
from typing import Optional, Tuple

import numpy as np

from predictive_ik.errors import InputError
from predictive_ik.paths.geometric import GeometricPath, Scratch
from predictive_ik.paths.timing import TimingLaw


class Trajectory:
    """x(sigma) = p(L eta(sigma)) for the nominal time sigma [s] (Section IV, (27)).

    With l = L eta(sigma), the nominal-time derivatives are

        x'(sigma)  = p'(l) L eta'(sigma)                                   [m/s]
        x''(sigma) = p''(l) (L eta'(sigma))^2 + p'(l) L eta''(sigma)       [m/s^2]

    Before sigma = 0 the task rests at the start, after T_tot at the end (zero derivatives).
    The scaling s of the IK stretches sigma, not this object.

    Args:
        path: the geometric path p(l).
        t_tot: nominal duration T_tot > 0 [s].
    """

    def __init__(self, path: GeometricPath, t_tot: float):
        if not isinstance(path, GeometricPath):
            raise InputError(f'path must be a GeometricPath, got {type(path).__name__}')
        self._path = path
        self._timing = TimingLaw(t_tot)
        self._L = float(path.length)
        self._scratch = Scratch()

    @property
    def path(self) -> GeometricPath:
        """The geometric path."""
        return self._path

    @property
    def timing(self) -> TimingLaw:
        """The timing law (27)."""
        return self._timing

    @property
    def duration(self) -> float:
        """Nominal duration T_tot [s]."""
        return self._timing.t_tot

    @property
    def length(self) -> float:
        """Path length L [m]."""
        return self._L

    def eta(self, sigma):
        """Return eta [-] of (27) at sigma."""
        return self._timing.eta(sigma)

    def deta(self, sigma):
        """Return d eta / d sigma [1/s].

        The paper's secondary task asks |d eta / d sigma| as the desired elbow z velocity.
        """
        return self._timing.deta(sigma)

    def ddeta(self, sigma):
        """d^2 eta / d sigma^2 [1/s^2]."""
        return self._timing.ddeta(sigma)

    def ell(self, sigma):
        """Arc length l = L eta(sigma) [m]."""
        return self._L * self._timing.eta(sigma)

    def evaluate(self, sigmas: np.ndarray, out_x: np.ndarray, out_xd: np.ndarray,
                 out_xdd: Optional[np.ndarray] = None) -> None:
        """Write x, x', x'' at the nominal times ``sigmas`` (k,) [s] into (k, 3) arrays.

        Hot path: nothing is returned and, for the circle and the sine, no array is allocated
        (work arrays are kept per k, grown if k increases; only same-shape numpy operations,
        which need no iterator buffers). The spline allocates a few temporaries of size k
        (scipy evaluation). ``sigmas`` must be a float array of shape (k,); shapes are not
        re-checked here. Not thread-safe (shared work arrays).
        """
        sig, eta, deta, ddeta, tmp = self._scratch.memo('eval', sigmas.shape[0], self._views)
        # Every per-instant quantity is kept repeated in 3 columns, so that all operations
        # are same-shape (k, 3) ones: numpy allocates iterator buffers for broadcasting.
        sig[:, 0] = sigmas
        sig[:, 1] = sigmas
        sig[:, 2] = sigmas
        self._timing.evaluate_into(sig, eta, deta, ddeta if out_xdd is not None else None)
        eta *= self._L          # l, in [0, L]
        deta *= self._L         # L eta'
        self._path.evaluate_tiled(eta, out_x, out_xd, out_xdd)
        if out_xdd is not None:
            ddeta *= self._L    # L eta''
            np.multiply(deta, deta, out=eta)
            out_xdd *= eta
            np.multiply(out_xd, ddeta, out=tmp)
            out_xdd += tmp
        out_xd *= deta

    def _views(self, k: int) -> tuple:
        sc = self._scratch
        return tuple(sc.get(name, k, 3) for name in ('sigma', 'eta', 'deta', 'ddeta', 'tmp'))

    def sample(self, sigmas) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, x', x'') at ``sigmas`` (k,) [s] as new (k, 3) arrays (off-line use)."""
        sigmas = np.atleast_1d(np.asarray(sigmas, dtype=float)).reshape(-1)
        k = sigmas.shape[0]
        x, xd, xdd = np.empty((k, 3)), np.empty((k, 3)), np.empty((k, 3))
        self.evaluate(sigmas, x, xd, xdd)
        return x, xd, xdd

    def x(self, sigma) -> np.ndarray:
        """Return the position x [m] at sigma: (3,) for a scalar sigma, else (k, 3)."""
        out = self.sample(sigma)[0]
        return out[0] if np.ndim(sigma) == 0 else out

    def xd(self, sigma) -> np.ndarray:
        """x'(sigma) [m/s]: (3,) for a scalar sigma, else (k, 3)."""
        out = self.sample(sigma)[1]
        return out[0] if np.ndim(sigma) == 0 else out

    def xdd(self, sigma) -> np.ndarray:
        """x''(sigma) [m/s^2]: (3,) for a scalar sigma, else (k, 3)."""
        out = self.sample(sigma)[2]
        return out[0] if np.ndim(sigma) == 0 else out

    def __repr__(self) -> str:
        return f'Trajectory({self._path!r}, t_tot={self.duration!r})'
