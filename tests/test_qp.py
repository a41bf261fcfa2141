"""The small dense QP solver of the fair curves (`diffhull._qp`): its linear algebra against
NumPy. (That the fair curves' batched programs call no LAPACK: tests/test_fair.py.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffhull import _qp


@pytest.mark.parametrize("seed", [0, 1])
def test_lu_solve_matches_numpy_with_pivoting(seed):
    rng = np.random.default_rng(seed)
    m = 24
    M = rng.normal(size=(m, m))
    M[0, 0] = 0.0  # needs a row exchange at the first step
    # a symmetric indefinite KKT matrix like the QP's: [[H, Aᵀ], [A, 0]]
    H = rng.normal(size=(16, 16))
    A = rng.normal(size=(8, 16))
    K = np.block([[H @ H.T, A.T], [A, np.zeros((8, 8))]])
    for mat in (M, K):
        rhs = rng.normal(size=(mat.shape[0], 3))
        got = np.asarray(jax.jit(_qp.lu_solve)(jnp.asarray(mat), jnp.asarray(rhs)))
        np.testing.assert_allclose(got, np.linalg.solve(mat, rhs), rtol=1e-10, atol=1e-10)
    assert not np.all(np.isfinite(np.asarray(_qp.lu_solve(jnp.zeros((3, 3)), jnp.ones(3)))))


def test_householder_qr_is_a_complete_orthogonal_factorisation():
    M = np.random.default_rng(3).normal(size=(16, 7))
    Q, R = (np.asarray(v) for v in jax.jit(_qp.householder_qr)(jnp.asarray(M)))
    np.testing.assert_allclose(Q.T @ Q, np.eye(16), atol=1e-13)
    np.testing.assert_allclose(Q[:, :7] @ R, M, atol=1e-13)
    np.testing.assert_allclose(np.tril(R, -1), 0.0, atol=0)
    np.testing.assert_allclose(M.T @ Q[:, 7:], 0.0, atol=1e-13)  # the null space of Mᵀ
