"""The compiled small-matrix routines against numpy's LAPACK SVD (seeded, random shapes)."""

import numpy as np
import pytest

from usm_qp.resolutions import linalg as kernels

SHAPES = [(m, n) for m in (1, 2, 3, 5, 8) for n in (1, 3, 8, 11, 14)]


def _matrix(rng, m, n, deficient: bool) -> np.ndarray:
    A = rng.standard_normal((m, n)) * 10.0 ** rng.uniform(-3, 3)
    if deficient and m > 1:
        A[-1] = 2.0 * A[0] - A[1 % m]  # rank drops by one (or A[-1] = A[0] for m = 2)
    return A


@pytest.mark.parametrize(("m", "n"), SHAPES)
@pytest.mark.parametrize("deficient", [False, True])
def test_decompose_matches_lapack(m, n, deficient):
    rng = np.random.default_rng(100 * m + n + deficient)
    for _ in range(20):
        A = _matrix(rng, m, n, deficient)
        U, s, Vt = kernels.decompose(A)
        s_ref = np.linalg.svd(A, compute_uv=False)
        scale = max(1.0, s_ref[0])
        k = min(m, n)
        np.testing.assert_allclose(s[:k], s_ref, atol=1e-13 * scale)
        assert kernels.rank_of(s) == kernels.rank_of(s_ref)
        np.testing.assert_allclose(U[:, :k] * s[:k] @ Vt[:k], A, atol=1e-13 * scale)
        np.testing.assert_allclose(Vt @ Vt.T, np.eye(n), atol=1e-13)
        r = kernels.rank_of(s)
        assert np.abs(A @ Vt[r:].T).max(initial=0.0) <= 1e-13 * scale  # null(A) basis
        if r:  # the left vectors of the kept singular values are orthonormal
            np.testing.assert_allclose(U[:, :r].T @ U[:, :r], np.eye(r), atol=1e-12)


def test_zero_matrix_and_row_space():
    U, s, Vt = kernels.decompose(np.zeros((3, 7)))
    assert kernels.rank_of(s) == 0 and np.allclose(Vt @ Vt.T, np.eye(7))
    rng = np.random.default_rng(7)
    A = _matrix(rng, 3, 14, deficient=True)
    R, k = kernels.row_space(A)
    assert k == 2 and R.shape == (14, 2)
    P = A.T @ np.linalg.pinv(A.T)  # projector onto the row space, independently
    np.testing.assert_allclose(R @ R.T, P, atol=1e-12)
