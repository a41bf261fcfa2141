"""The small dense QP solver of the fair curves (`diffhull._qp`): its linear algebra against
NumPy, and no LAPACK call in its batched programs."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffhull as dh
from diffhull import _qp
from diffhull._design import solve_curves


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


def test_batched_fair_curves_call_no_lapack():
    """jaxlib's batched LAPACK kernels can deadlock XLA:CPU's thread pool; the fair curves'
    vmapped programs must not contain them (nor any other custom call)."""
    opts = dh.DesignOptions(curves="fair")
    p = dh.presets.patrol_boat()
    batch = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), p)

    def curves(q):  # the SAC, the waterline for it, and both solved together (lax.cond)
        return solve_curves(q, opts)[1].control_points

    text = jax.jit(jax.vmap(curves)).lower(batch).as_text()
    assert "custom_call" not in text and "lapack" not in text.lower()
    out = np.asarray(jax.jit(jax.vmap(curves))(batch))
    np.testing.assert_array_equal(out[0], out[1])
