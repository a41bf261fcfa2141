"""The small dense QP solver of the fair curves (`diffhull._qp`): its linear algebra against
NumPy. (That the fair curves' batched programs call no LAPACK: tests/test_fair.py.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffhull import _qp


def _test_matrices(seed):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(24, 24))
    M[0, 0] = 0.0  # needs a row exchange at the first step
    # a symmetric indefinite KKT matrix like the QP's: [[H, Aᵀ], [A, 0]]
    H = rng.normal(size=(16, 16))
    A = rng.normal(size=(8, 16))
    K = np.block([[H @ H.T, A.T], [A, np.zeros((8, 8))]])
    return rng, (M, K)


@pytest.mark.parametrize("seed", [0, 1])
def test_lu_solve_matches_numpy_with_pivoting(seed):
    """`lu_solve` (LAPACK) and `eliminate_solve` (the loops its batched path runs) against
    NumPy, for a vector and a block of right sides."""
    rng, mats = _test_matrices(seed)
    for mat in mats:
        for shape in ((mat.shape[0],), (mat.shape[0], 3)):
            rhs = rng.normal(size=shape)
            want = np.linalg.solve(mat, rhs)
            for solve in (_qp.lu_solve, _qp.eliminate_solve):
                got = np.asarray(jax.jit(solve)(jnp.asarray(mat), jnp.asarray(rhs)))
                np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)
    for solve in (_qp.lu_solve, _qp.eliminate_solve):
        assert not np.all(np.isfinite(np.asarray(solve(jnp.zeros((3, 3)), jnp.ones(3)))))


def test_lu_solve_under_vmap_calls_no_batched_lapack():
    """Under `jax.vmap` (once and nested) `lu_solve` equals NumPy whichever of the matrix
    and the right sides is batched; a batched matrix is eliminated in loops (no LAPACK call
    at all), one matrix with batched right sides is one unbatched LAPACK solve. jaxlib's
    batched LAPACK kernels can deadlock XLA:CPU's thread pool."""
    rng, (M, _) = _test_matrices(2)
    Ms = np.stack([M, M + np.eye(24), 2.0 * M])
    rs = rng.normal(size=(3, 24))
    cases = {
        "both": (jax.vmap(_qp.lu_solve), (Ms, rs), [np.linalg.solve(a, r) for a, r in zip(Ms, rs)]),
        "matrix": (jax.vmap(_qp.lu_solve, in_axes=(0, None)), (Ms, rs[0]), [np.linalg.solve(a, rs[0]) for a in Ms]),
        "rhs": (jax.vmap(_qp.lu_solve, in_axes=(None, 0)), (M, rs), [np.linalg.solve(M, r) for r in rs]),
        "nested rhs": (jax.vmap(jax.vmap(_qp.lu_solve, in_axes=(None, 0)), in_axes=(None, 0)),
                       (M, np.stack([rs, 2 * rs])), [[np.linalg.solve(M, f * r) for r in rs] for f in (1, 2)]),
        "nested matrix": (jax.vmap(jax.vmap(_qp.lu_solve, in_axes=(None, 0)), in_axes=(0, None)),
                          (Ms, rs), [[np.linalg.solve(a, r) for r in rs] for a in Ms]),
    }
    for name, (fun, args, want) in cases.items():
        args = tuple(jnp.asarray(a) for a in args)
        np.testing.assert_allclose(np.asarray(jax.jit(fun)(*args)), np.asarray(want), rtol=1e-10, atol=1e-10,
                                   err_msg=name)
        calls = [line for line in jax.jit(fun).lower(*args).as_text().splitlines() if "lapack" in line]
        assert all('num_batch_dims = "0"' in line for line in calls), name
        assert bool(calls) == name.endswith("rhs"), name


@pytest.mark.parametrize("qr", ["householder_qr", "complete_qr", "complete_qr vmap"])
def test_qr_is_a_complete_orthogonal_factorisation(qr):
    """Householder's loops, LAPACK, and LAPACK's batched path (the loops): M = Q₁R with Q
    orthogonal and R upper triangular, Q₂ spanning the null space of Mᵀ."""
    Ms = jnp.asarray(np.random.default_rng(3).normal(size=(2, 16, 7)))
    if qr == "complete_qr vmap":
        Qs, Rs = jax.jit(jax.vmap(_qp.complete_qr))(Ms)
    else:
        Qs, Rs = zip(*(jax.jit(getattr(_qp, qr))(M) for M in Ms))
    for M, Q, R in zip(np.asarray(Ms), Qs, Rs):
        Q, R = np.asarray(Q), np.asarray(R)
        np.testing.assert_allclose(Q.T @ Q, np.eye(16), atol=1e-13)
        np.testing.assert_allclose(Q[:, :7] @ R, M, atol=1e-13)
        np.testing.assert_allclose(np.tril(R, -1), 0.0, atol=0)
        np.testing.assert_allclose(M.T @ Q[:, 7:], 0.0, atol=1e-13)  # the null space of Mᵀ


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


def test_dual_active_set_steps_find_the_optimum_or_hand_over(monkeypatch):
    """`_active_set` (Goldfarb–Idnani steps, as `solve_qp` runs them one QP at a time) on
    random strictly convex QPs with two to six active rows: it verifies every one, each
    set giving SciPy's solution. With one step allowed it verifies only those with at most
    one active row, and `solve_qp` then gets the rest from the interior point: the same
    solutions."""
    rng = np.random.default_rng(7)
    n, m = 8, 14
    probs = []
    for _ in range(30):
        G = rng.normal(size=(m, n))
        x = 3.0 + rng.normal(size=n)  # strictly feasible, far from the unconstrained minimum
        h = G @ x + np.abs(rng.normal(size=m))
        A = rng.normal(size=(2, n))
        M = rng.normal(size=(n, n))
        probs.append((M @ M.T + 0.1 * np.eye(n), A, A @ x, G, h))
    steps = jax.jit(lambda *m: _qp._active_set(*m))
    verified, refs, actives = 0, [], []
    for prob in probs:
        ref = _slsqp(*prob)
        refs.append(ref)
        actives.append(int(np.sum(prob[3] @ ref > prob[4] - 1e-7)))
        keep, ok, _ = steps(*(jnp.asarray(a) for a in prob))
        if bool(ok):
            verified += 1
            c = np.asarray(_qp._kkt(*(jnp.asarray(a) for a in prob), keep)[0])
            np.testing.assert_allclose(c, ref, atol=1e-6)
    assert verified == len(probs) and min(actives) >= 2 and max(actives) >= 5
    monkeypatch.setattr(_qp, "ACTIVE_STEPS", 1)
    one_step = jax.jit(lambda *m: _qp._active_set(*m)[1])
    solve = jax.jit(lambda *m: _qp.solve_qp(_qp.QP(*m))[:2])
    for prob, ref, active in zip(probs, refs, actives):
        args = tuple(jnp.asarray(a) for a in prob)
        assert bool(one_step(*args)) <= (active <= 1)
        c, ok = solve(*args)
        assert bool(ok)
        np.testing.assert_allclose(np.asarray(c), ref, atol=1e-6)
