"""Small dense convex QPs, ``min ½cᵀHc`` s.t. ``A c = b``, ``G c ≤ h``, in plain JAX.

The fair curves (`diffhull._fair`) solve batches of them under `jax.vmap`. Their dense
linear algebra (Householder QR, Gaussian elimination with partial pivoting) is written
here with `jax.lax` loops rather than called from LAPACK: jaxlib 0.10.2's batched LAPACK
kernels on XLA:CPU fan out on the intra-op thread pool that runs them, and two at once
deadlock a small pool (both threads seen waiting in ``lapack_dtrsm_ffi``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

TOL = 1e-9  # feasibility and dual sign of the polished solution, relative
IP_STEPS = 40  # interior-point steps


class QP:
    """``min ½ cᵀHc`` s.t. ``A c = b``, ``G c ≤ h`` (static sizes, arrays traced)."""

    def __init__(self, H, A, b, G, h):
        self.H, self.A, self.b, self.G, self.h = H, A, b, G, h


def unit_rows(rows, rhs):
    """Rows scaled to unit largest entry (the QP's conditioning), with their right sides."""
    s = jnp.max(jnp.abs(rows), axis=-1)
    s = jnp.where(s > 0, s, 1.0)
    return rows / s[..., None], rhs / s


def lu_factor_solve(M: Float[Array, "m m"], rhs: Float[Array, "m ..."]):
    """``(M⁻¹ rhs, factors)`` by Gaussian elimination with partial pivoting (Golub & Van
    Loan, Alg. 3.4.1) and back substitution; ``factors`` (the upper triangle, each step's
    pivot row and multipliers) solve for further right sides with `lu_apply`. A singular
    ``M`` gives non-finite entries."""
    m = M.shape[0]
    idx = jnp.arange(m)

    def eliminate(k, carry):
        M, r, pivots, mult = carry
        piv = jnp.argmax(jnp.where(idx >= k, jnp.abs(M[:, k]), -1.0))
        perm = _swap(idx, k, piv)
        M, r = M[perm], r[perm]
        f = jnp.where(idx > k, M[:, k] / M[k, k], 0.0)
        M = M - f[:, None] * M[k]
        r = r - f.reshape((m,) + (1,) * (r.ndim - 1)) * r[k]
        return M, r, pivots.at[k].set(piv), mult.at[k].set(f)

    init = (M, rhs, jnp.zeros(m, idx.dtype), jnp.zeros_like(M))
    U, y, pivots, mult = jax.lax.fori_loop(0, m, eliminate, init)
    return _back_substitute(U, y), (U, pivots, mult)


def _swap(idx, k, piv):
    return jnp.where(idx == k, piv, jnp.where(idx == piv, k, idx))


def _back_substitute(U, y):
    m = U.shape[0]

    def substitute(i, x):
        k = m - 1 - i
        return x.at[k].set((y[k] - U[k] @ x) / U[k, k])

    return jax.lax.fori_loop(0, m, substitute, jnp.zeros_like(y))


def lu_apply(factors, rhs: Float[Array, "m ..."]) -> Float[Array, "m ..."]:
    """``M⁻¹ rhs`` from `lu_factor_solve`'s factors of ``M``: its eliminations repeated on
    ``rhs``, then back substitution (the same arithmetic, so the same result)."""
    U, pivots, mult = factors
    m = U.shape[0]
    idx = jnp.arange(m)

    def eliminate(k, r):
        r = r[_swap(idx, k, pivots[k])]
        return r - mult[k].reshape((m,) + (1,) * (r.ndim - 1)) * r[k]

    return _back_substitute(U, jax.lax.fori_loop(0, m, eliminate, rhs))


def lu_solve(M: Float[Array, "m m"], rhs: Float[Array, "m ..."]) -> Float[Array, "m ..."]:
    """``M⁻¹ rhs`` (`lu_factor_solve`); a singular ``M`` gives non-finite entries."""
    return lu_factor_solve(M, rhs)[0]


def householder_qr(M: Float[Array, "n k"]) -> tuple[Float[Array, "n n"], Float[Array, "k k"]]:
    """Complete QR of a tall ``M`` (n ≥ k) by Householder reflections (Golub & Van Loan,
    Alg. 5.2.1): ``M = Q[:, :k] R``, ``Q[:, k:]`` an orthonormal basis of the null space of
    ``Mᵀ``. Returns ``(Q, R)``."""
    n, k = M.shape
    idx = jnp.arange(n)

    def reflect(j, carry):
        Q, R = carry
        x = jnp.where(idx >= j, R[:, j], 0.0)
        alpha = -jnp.where(x[j] >= 0, 1.0, -1.0) * jnp.linalg.norm(x)
        v = x - alpha * (idx == j)
        vv = v @ v
        v = jnp.where(vv > 0, v / jnp.sqrt(jnp.where(vv > 0, vv, 1.0)), 0.0)
        R = R - 2.0 * jnp.outer(v, v @ R)
        Q = Q - 2.0 * jnp.outer(Q @ v, v)
        return Q, R

    Q, R = jax.lax.fori_loop(0, k, reflect, (jnp.eye(n, dtype=M.dtype), M))
    return Q, jnp.triu(R[:k])


def _independent(basis_eq, G, score, active):
    """Active inequality rows, most active first, kept only while they are linearly
    independent of the equalities (orthonormal columns ``basis_eq``) and the rows kept
    before (Gram–Schmidt); at most n − (number of equalities) rows."""
    n, ne = basis_eq.shape
    basis0 = jnp.zeros((n, n)).at[:, :ne].set(basis_eq)
    order = jnp.argsort(-score)
    n_active = jnp.sum(active)

    def body(carry):
        i, vecs, count, keep = carry
        j = order[i]
        g = G[j]
        r = g - vecs @ (vecs.T @ g)
        nr = jnp.linalg.norm(r)
        ok = active[j] & (nr > 1e-7 * jnp.linalg.norm(g)) & (count < n)
        slot = jnp.minimum(count, n - 1)
        col = jnp.where(ok, r / jnp.where(ok, nr, 1.0), vecs[:, slot])
        vecs = jax.lax.dynamic_update_slice(vecs, col[:, None], (0, slot))
        return i + 1, vecs, count + ok.astype(count.dtype), keep.at[j].set(ok)

    def running(carry):  # the active rows come first in ``order``; the rest are not kept
        i, _, count, _ = carry
        return (i < n_active) & (count < n)

    init = (jnp.asarray(0), basis0, jnp.asarray(ne), jnp.zeros(G.shape[0], bool))
    return jax.lax.while_loop(running, body, init)[3]


def _kkt(H, A, b, G, h, keep):
    """Solve the KKT system of the equalities and the kept inequalities (as equalities).
    The kept rows (at most n − ne, `_independent`) are gathered into n − ne slots, unused
    slots a unit diagonal, so the symmetric system has 2n rows whatever G's size; it is
    solved by `lu_solve` inside `jax.lax.custom_linear_solve`, so its derivatives are
    implicit (one more solve), not through the elimination. Returns ``(c, multipliers)``,
    the multipliers per row of G (0 where not kept)."""
    n, ne = H.shape[0], A.shape[0]
    slots = n - ne
    (idx,) = jnp.nonzero(keep, size=slots, fill_value=0)
    used = jnp.arange(slots) < jnp.sum(keep)
    Gk = G[idx] * used[:, None]
    K = jnp.block([
        [H, A.T, Gk.T],
        [A, jnp.zeros((ne, ne + slots))],
        [Gk, jnp.zeros((slots, ne)), jnp.diag(jnp.where(used, 0.0, 1.0))],
    ])
    rhs = jnp.concatenate([jnp.zeros(n), b, jnp.where(used, h[idx], 0.0)])
    K_held = jax.lax.stop_gradient(K)
    sol = jax.lax.custom_linear_solve(lambda x: K @ x, rhs, lambda _, r: lu_solve(K_held, r), symmetric=True)
    lam = jnp.zeros(G.shape[0]).at[idx].add(jnp.where(used, sol[n + ne :], 0.0))
    return sol[:n], lam


def _infeasible(G, h, z):
    """Whether ``z ≥ 0`` is a Farkas certificate that ``G u ≤ h`` has no solution:
    ``Gᵀz ≈ 0`` with ``hᵀz < 0`` (then ``zᵀ(G u − h) > 0`` for every bounded u, so some row is
    violated by about ``−hᵀz / Σz``). The interior point's multipliers approach one on an
    infeasible QP while its primal residual stalls. The margin 1e-6 lies far above
    `solve_qp`'s feasibility test `TOL`, so a QP stopped here fails that test anyway."""
    total = jnp.sum(z)
    return (jnp.max(jnp.abs(G.T @ z)) <= 1e-9 * total) & (h @ z <= -1e-6 * total)


def _interior_point(Q, q, G, h):
    """Mehrotra predictor–corrector primal–dual interior point for the strictly convex
    ``min ½uᵀQu + qᵀu`` s.t. ``G u ≤ h`` (Nocedal & Wright, Alg. 16.4), until converged or
    `IP_STEPS` steps, or until its multipliers prove the constraints infeasible
    (`_infeasible`), it stalls on the boundary or it takes a non-finite step; under vmap
    until every lane has stopped, a stopped lane no longer moving. The normal-equations
    matrix is factored once per step for both the predictor and the corrector. Returns
    ``(s, z, steps)``: the slacks and multipliers of the inequalities, from which
    `solve_qp` takes the active set, and the steps taken."""
    m = G.shape[0]
    u0 = lu_solve(Q, -q)
    s0 = h - G @ u0
    s0 = jnp.where(jnp.min(s0) > 0, s0, s0 + 1.0 - jnp.min(s0))
    z0 = jnp.ones(m)

    def residuals(u, s, z):
        return Q @ u + q + G.T @ z, G @ u + s - h

    def rhs(s, z, rd, rp, rc):  # of the reduced (normal-equations) Newton system
        return -rd - G.T @ ((z * rp - rc) / s)

    def direction(du, s, z, rp, rc):
        ds = -rp - G @ du
        return du, ds, (-rc - z * ds) / s

    def max_step(v, dv):
        ratio = jnp.where(dv < 0, -v / jnp.where(dv < 0, dv, -1.0), jnp.inf)
        return jnp.minimum(1.0, jnp.min(ratio))

    def step(state):
        i, u, s, z, rd, rp, done = state
        mu = s @ z / m
        lhs = Q + G.T @ ((z / s)[:, None] * G)
        rc = s * z
        du, factors = lu_factor_solve(lhs, rhs(s, z, rd, rp, rc))  # predictor
        du, ds, dz = direction(du, s, z, rp, rc)
        a = jnp.minimum(max_step(s, ds), max_step(z, dz))
        mu_aff = (s + a * ds) @ (z + a * dz) / m
        sigma = (mu_aff / mu) ** 3
        rc = s * z + ds * dz - sigma * mu
        du = lu_apply(factors, rhs(s, z, rd, rp, rc))  # corrector, the same factors
        du, ds, dz = direction(du, s, z, rp, rc)
        a = 0.99 * jnp.minimum(max_step(s, ds), max_step(z, dz))
        new = (u + a * du, s + a * ds, z + a * dz)
        nrd, nrp = residuals(*new)
        conv = (jnp.max(jnp.abs(nrd)) < 1e-12) & (jnp.max(jnp.abs(nrp)) < 1e-12) & (new[1] @ new[2] / m < 1e-13)
        # a non-finite step keeps the iterate, and would recur identically every step after
        broken = ~jnp.all(jnp.isfinite(new[0]))
        keep = done | broken
        u, s, z, rd, rp = (jnp.where(keep, old, nw) for old, nw in zip((u, s, z, rd, rp), (*new, nrd, nrp)))
        # a slack at ~0 with no complementarity left (e.g. two rows that pin a value, so no
        # strict interior): later steps no longer change which rows are active
        stalled = (jnp.min(new[1]) < 1e-20) & (new[1] @ new[2] / m < 1e-20)
        return i + 1, u, s, z, rd, rp, done | conv | broken | stalled | _infeasible(G, h, new[2])

    def running(state):
        return (state[0] < IP_STEPS) & ~state[-1]

    init = (0, u0, s0, z0, *residuals(u0, s0, z0), jnp.asarray(False))
    steps, _, s, z, *_ = jax.lax.while_loop(running, step, init)
    return s, z, steps


def reduce_to_null_space(H, A, b, G, h):
    """The QP in the null space of its equalities, c = c0 + Z u (Householder QR of Aᵀ; c0 the
    least-norm point of A c = b): ``(basis_eq, (Q, q, Gz, hz), fixed)``, ``basis_eq`` the
    orthonormal columns spanning Aᵀ, ``(Q, q, Gz, hz)`` `_interior_point`'s problem, and
    ``fixed`` the rows that the equalities already fix (e.g. y ≥ 0 where an end value is 0:
    0 ≤ ±rounding in the null space), left out of it (a slack of 1)."""
    ne = A.shape[0]
    qa, ra = householder_qr(A.T)
    Z = qa[:, ne:]
    c0 = qa[:, :ne] @ lu_solve(ra.T, b)  # Q₁ R⁻ᵀ b
    Gz, hz = G @ Z, h - G @ c0
    fixed = jnp.linalg.norm(Gz, axis=1) <= 1e-12 * jnp.linalg.norm(G, axis=1)
    return qa[:, :ne], (Z.T @ H @ Z, Z.T @ (H @ c0), Gz, jnp.where(fixed, 1.0, hz)), fixed


def solve_qp(qp: QP) -> tuple[Float[Array, " n"], Bool[Array, ""], Float[Array, ""]]:
    """Solve ``qp``: `_interior_point` in the null space of the equalities (on
    gradient-stopped data) finds the active set; the KKT system of the equalities and the
    active inequalities is then solved exactly, and differentiably. Returns the solution,
    whether it is verified optimal (feasible to `TOL`, multipliers ≥ 0), and ½cᵀHc."""
    H, A, b, G, h = (jax.lax.stop_gradient(m) for m in (qp.H, qp.A, qp.b, qp.G, qp.h))
    basis_eq, reduced, fixed = reduce_to_null_space(H, A, b, G, h)
    s, z, _ = _interior_point(*reduced)
    z = jnp.where(fixed, 0.0, z)
    keep = _independent(basis_eq, G, z - s, z > s)
    c, lam = _kkt(qp.H, qp.A, qp.b, qp.G, qp.h, keep)
    c_s, lam_s = jax.lax.stop_gradient(c), jax.lax.stop_gradient(lam)
    scale = jnp.maximum(1.0, jnp.max(jnp.abs(c_s)))
    feasible = jnp.all(G @ c_s <= h + TOL * scale)
    dual = jnp.all(jnp.where(keep, lam_s, 0.0) >= -TOL * jnp.maximum(1.0, jnp.max(jnp.abs(lam_s))))
    ok = feasible & dual & jnp.all(jnp.isfinite(c_s))
    return c, ok, 0.5 * c @ (qp.H @ c)
