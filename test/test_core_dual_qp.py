"""The Goldfarb-Idnani fallback of the hierarchy against DAQP on random strictly convex QPs."""
import numpy as np

from predictive_ik.core.dual_qp import OPTIMAL, solve_dual


def test_dual_method_against_daqp():
    """300 QPs (d <= 30, m <= 70, a third with duplicated rows, a third one-sided): the same z.

    Also the multipliers' signs: at the solution, H z + f = sum over the active rows of
    u side a (u >= 0), the rows' own bounds met to 1e-9.
    """
    import daqp
    rng = np.random.default_rng(0)
    for trial in range(300):
        d, m = int(rng.integers(2, 30)), int(rng.integers(1, 70))
        M = rng.normal(size=(d, d))
        H = M @ M.T + 1e-3 * np.eye(d)
        f, A = 10.0 * rng.normal(size=d), rng.normal(size=(m, d))
        if trial % 3 == 0:                       # duplicated rows: a degenerate set
            A[m // 2:] = A[:m - m // 2]
        lo, hi = -rng.uniform(0.0, 1.0, m), rng.uniform(0.0, 1.0, m)
        if trial % 3 == 1:
            lo[rng.uniform(size=m) < 0.5] = -1e30
        x, _, flag, _ = daqp.solve(H, f, A, hi, lo, np.zeros(m, dtype=np.int32),
                                   primal_tol=1e-9)
        assert flag in (1, 2)
        z, J, R = np.zeros(d), np.zeros((d, d)), np.zeros((d, d))
        dv, zd, r, u = (np.zeros(d) for _ in range(4))
        act, side = np.zeros(d, dtype=np.intp), np.zeros(d, dtype=np.intp)
        status, _, q = solve_dual(H.ravel(), f, A.ravel(), lo, hi, d, m, 1e-9, 1000, z, J, R,
                                  dv, zd, r, u, act, side)
        assert status == OPTIMAL, trial
        np.testing.assert_allclose(z, x, atol=1e-6 * (1.0 + np.abs(x).max()))
        assert np.all(A @ z >= lo - 1e-9) and np.all(A @ z <= hi + 1e-9)
        assert np.all(u[:q] >= -1e-12)
        grad = H @ z + f
        normals = A[act[:q]] * side[:q, None]
        np.testing.assert_allclose(grad, normals.T @ u[:q], atol=1e-6 * (1.0 + np.abs(f).max()))
