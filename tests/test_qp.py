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


def test_lu_factor_once_applied_twice_equals_solving_twice():
    """The interior point factors its matrix once per step for both directions: the factors
    applied to each right side give `lu_solve`'s result exactly."""
    rng = np.random.default_rng(4)
    M = jnp.asarray(rng.normal(size=(12, 12)))
    r1, r2 = (jnp.asarray(rng.normal(size=12)) for _ in range(2))
    _, factors = jax.jit(_qp.lu_factor_solve)(M, r1)
    for r in (r1, r2):
        np.testing.assert_array_equal(np.asarray(jax.jit(_qp.lu_apply)(factors, r)),
                                      np.asarray(jax.jit(_qp.lu_solve)(M, r)))


def _boxed_qp(lo_x0):
    """min ½|c|² s.t. c0 + c1 = 1, c0 ≥ lo_x0, c0 ≤ 2, c1 ≥ −5: infeasible for lo_x0 > 2."""
    H, A, b = jnp.eye(2), jnp.array([[1.0, 1.0]]), jnp.array([1.0])
    G = jnp.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
    h = jnp.array([-lo_x0, 2.0, 5.0])
    return H, A, b, G, h


def _reduced_interior_point(H, A, b, G, h):
    """`_qp._interior_point` on the QP reduced to the null space of its equalities, as
    `solve_qp` runs it: its step count and whether its multipliers certify infeasibility."""
    _, (Q, q, Gz, hz), _, _ = _qp.reduce_to_null_space(H, A, b, G, h)
    _, z, steps, _, _ = _qp._interior_point(Q, q, Gz, hz)
    return steps, _qp._infeasible(Gz, hz, z)


def test_interior_point_stops_on_a_farkas_certificate():
    """An infeasible QP stops well before `IP_STEPS` with a certificate (z ≥ 0, Gᵀz ≈ 0,
    hᵀz < 0 in the null space of the equalities) and is reported not optimal and proven
    infeasible; a feasible one still converges to the closed form."""
    def run(lo):
        H, A, b, G, h = _boxed_qp(lo)
        steps, certified = _reduced_interior_point(H, A, b, G, h)
        c, ok, _, infeasible = _qp.solve_qp(_qp.QP(H, A, b, G, h))
        return steps, certified, c, ok, infeasible

    steps, certified, _, ok, infeasible = jax.jit(run)(3.0)
    assert bool(certified) and not bool(ok) and bool(infeasible)
    assert int(steps) < _qp.IP_STEPS // 2
    steps, certified, c, ok, infeasible = jax.jit(run)(0.8)  # c0 ≥ 0.8 active: c = (0.8, 0.2)
    assert bool(ok) and not bool(certified) and not bool(infeasible)
    np.testing.assert_allclose(np.asarray(c), [0.8, 0.2], atol=1e-12)
    # a certificate needs hᵀz < 0 by a margin: no z ≥ 0 certifies a feasible system
    rng = np.random.default_rng(5)
    G, h = _boxed_qp(0.8)[3:]
    for _ in range(20):
        assert not bool(_qp._infeasible(G, h, jnp.asarray(rng.uniform(0, 1, 3))))


def test_interior_point_stops_where_pinned_rows_leave_no_interior():
    """Rows pinning a value (row and its negative) leave no strict interior: there the
    iterates reach the boundary with the complementarity spent and the dual residual stuck,
    and the loop stops instead of running out `IP_STEPS`. Random strictly convex QPs with one
    pinned pair each: nearly all stop early, and every verified solution is SciPy's."""
    rng = np.random.default_rng(1)
    n, m, count = 5, 8, 400
    probs = []
    for _ in range(count):
        G = rng.normal(size=(m, n))
        x = rng.normal(size=n)
        h = G @ x + np.abs(rng.normal(size=m)) * (rng.uniform(size=m) < 0.5)
        h[0] = G[0] @ x  # x is feasible: on row 0, which the last row pins
        G[-1], h[-1] = -G[0], -h[0]
        A = rng.normal(size=(1, n))
        M = rng.normal(size=(n, n))
        probs.append((M @ M.T + 0.1 * np.eye(n), A, A @ x, G, h))
    H, A, b, G, h = (jnp.asarray(np.stack(v)) for v in zip(*probs))

    def run(H, A, b, G, h):
        return (_reduced_interior_point(H, A, b, G, h)[0], *_qp.solve_qp(_qp.QP(H, A, b, G, h))[:2])

    steps, c, ok = (np.asarray(v) for v in jax.jit(jax.vmap(run))(H, A, b, G, h))
    assert np.sum(steps >= _qp.IP_STEPS) <= count // 20  # 38 of 400 without the stall test
    assert np.sum(ok) >= 0.9 * count
    for i in np.nonzero(ok)[0][:60]:
        np.testing.assert_allclose(c[i], _slsqp(*probs[i]), atol=1e-6)


def _slsqp(H, A, b, G, h):
    """SciPy's SLSQP on ``min ½cᵀHc``, ``A c = b``, ``G c ≤ h`` (the oracle)."""
    from scipy.optimize import minimize

    eq = {"type": "eq", "fun": lambda c: A @ c - b, "jac": lambda c: A}
    ineq = {"type": "ineq", "fun": lambda c: h - G @ c, "jac": lambda c: -G}
    ref = minimize(lambda c: 0.5 * c @ H @ c, np.zeros(H.shape[0]), jac=lambda c: H @ c, method="SLSQP",
                   constraints=[eq, ineq], options={"ftol": 1e-15, "maxiter": 500})
    return ref.x


def test_interior_point_stops_at_a_non_finite_step():
    """c0 ≤ c1 ≤ c2 ≤ c3 with c1 ≤ c0 and Σc = 1: every row active at the optimum (all
    0.25). Its steps turn non-finite near the end (steps 18 to 20, depending on how the
    program is compiled: the last steps are at slacks of 1e-16); the iterate is then kept,
    and the loop stops rather than repeat the same step to `IP_STEPS`. The KKT solve still
    gives the optimum."""
    H, A, b = jnp.eye(4), jnp.ones((1, 4)), jnp.array([1.0])
    G = jnp.array([[1.0, -1, 0, 0], [0, 1, -1, 0], [0, 0, 1, -1], [-1.0, 1, 0, 0]])
    h = jnp.zeros(4)
    steps = jax.jit(_reduced_interior_point)(H, A, b, G, h)[0]
    c, ok, *_ = jax.jit(lambda *a: _qp.solve_qp(_qp.QP(*a)))(H, A, b, G, h)
    assert int(steps) <= 20 < _qp.IP_STEPS
    assert bool(ok)
    np.testing.assert_allclose(np.asarray(c), 0.25, atol=1e-12)
