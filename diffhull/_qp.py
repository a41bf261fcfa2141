"""Small dense convex QPs, ``min ½cᵀHc`` s.t. ``A c = b``, ``G c ≤ h``, in plain JAX.

The fair curves (`diffhull._fair`) solve them one design at a time: a few dual active-set
steps (Goldfarb & Idnani) from the equality-constrained minimiser, and where those do not
verify an active set, a primal–dual interior point; then the KKT system of the active set,
differentiably. Their linear solves call LAPACK (`lu_solve`, `complete_qr`), except where
a matrix is batched under `jax.vmap`: there they are `jax.lax` loops, because jaxlib
0.10.2's batched LAPACK kernels on XLA:CPU fan out on the intra-op thread pool that runs
them, and two at once deadlock a small pool (both threads seen waiting in
``lapack_dtrsm_ffi``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

TOL = 1e-9  # feasibility and dual sign of the polished solution, relative
IP_STEPS = 40  # interior-point steps
DROPS = 8  # rows with negative multipliers dropped from the active set
ACTIVE_STEPS = 16  # KKT solves of `_active_set` before the interior point takes over


class QP:
    """``min ½ cᵀHc`` s.t. ``A c = b``, ``G c ≤ h`` (static sizes, arrays traced)."""

    def __init__(self, H, A, b, G, h):
        self.H, self.A, self.b, self.G, self.h = H, A, b, G, h


def unit_rows(rows, rhs):
    """Rows scaled to unit largest entry (the QP's conditioning), with their right sides."""
    s = jnp.max(jnp.abs(rows), axis=-1)
    s = jnp.where(s > 0, s, 1.0)
    return rows / s[..., None], rhs / s


def eliminate_solve(M: Float[Array, "m m"], rhs: Float[Array, "m ..."]) -> Float[Array, "m ..."]:
    """``M⁻¹ rhs`` by Gaussian elimination with partial pivoting (Golub & Van Loan, Alg.
    3.4.1) and back substitution, in `jax.lax` loops (no LAPACK). A singular ``M`` gives
    non-finite entries."""
    m = M.shape[0]
    idx = jnp.arange(m)

    def eliminate(k, carry):
        M, r = carry
        piv = jnp.argmax(jnp.where(idx >= k, jnp.abs(M[:, k]), -1.0))
        perm = jnp.where(idx == k, piv, jnp.where(idx == piv, k, idx))
        M, r = M[perm], r[perm]
        f = jnp.where(idx > k, M[:, k] / M[k, k], 0.0)
        return M - f[:, None] * M[k], r - f.reshape((m,) + (1,) * (r.ndim - 1)) * r[k]

    U, y = jax.lax.fori_loop(0, m, eliminate, (M, rhs))

    def substitute(i, x):
        k = m - 1 - i
        return x.at[k].set((y[k] - U[k] @ x) / U[k, k])

    return jax.lax.fori_loop(0, m, substitute, jnp.zeros_like(y))


@jax.custom_batching.custom_vmap
def lu_solve(M: Float[Array, "m m"], rhs: Float[Array, "m ..."]) -> Float[Array, "m ..."]:
    """``M⁻¹ rhs`` by LAPACK's LU with partial pivoting (`jnp.linalg.solve`). Under
    `jax.vmap` with a batched ``M``, `eliminate_solve` instead (no batched LAPACK kernel);
    with one ``M`` and batched right sides, one LAPACK solve with them as columns. A
    singular ``M`` gives non-finite entries."""
    return jnp.linalg.solve(M, rhs.reshape(M.shape[0], -1)).reshape(rhs.shape)


@lu_solve.def_vmap
def _lu_solve_vmap(axis_size, in_batched, M, rhs):
    m_batched, rhs_batched = in_batched
    if not rhs_batched:
        rhs = jnp.broadcast_to(rhs, (axis_size, *rhs.shape))
    if m_batched:
        return jax.vmap(eliminate_solve)(M, rhs), True
    columns = jnp.moveaxis(rhs, 0, -1)  # (m, ..., batch); lu_solve again, for an outer vmap
    return jnp.moveaxis(lu_solve(M, columns), -1, 0), True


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


@jax.custom_batching.custom_vmap
def complete_qr(M: Float[Array, "n k"]) -> tuple[Float[Array, "n n"], Float[Array, "k k"]]:
    """`householder_qr`'s contract by LAPACK (`jnp.linalg.qr`); under `jax.vmap`,
    `householder_qr` itself (no batched LAPACK kernel)."""
    Q, R = jnp.linalg.qr(M, mode="complete")
    return Q, R[: M.shape[1]]


@complete_qr.def_vmap
def _complete_qr_vmap(axis_size, in_batched, M):
    return jax.vmap(householder_qr)(M), (True, True)


def _independent(basis_eq, G, active):
    """Active inequality rows spanning what they span together with the equalities
    (orthonormal columns ``basis_eq``), chosen greedily as in QR with column pivoting
    (Golub & Van Loan, Alg. 5.4.1): each next row the one farthest, relative to its norm,
    from the span of the equalities and the rows chosen before, while that exceeds 1e-7;
    at most n − (number of equalities) rows. Densely sampled shape rows that are active
    along an interval (a flat of the SAC) are nearly dependent, and this keeps the
    subset that spans them well conditioned. The rows' residuals are updated by one
    projection per row chosen (modified Gram–Schmidt)."""
    n, ne = basis_eq.shape
    g_norm = jnp.maximum(jnp.linalg.norm(G, axis=1), 1e-300)

    def body(carry):
        r, count, keep, _ = carry
        far = jnp.where(active & ~keep, jnp.linalg.norm(r, axis=1) / g_norm, -1.0)
        j = jnp.argmax(far)
        ok = (far[j] > 1e-7) & (count < n)
        col = r[j] / jnp.where(ok, jnp.linalg.norm(r[j]), 1.0)
        r = jnp.where(ok, r - (r @ col)[:, None] * col[None, :], r)
        return r, count + ok.astype(count.dtype), keep.at[j].set(keep[j] | ok), ~ok

    def running(carry):
        return ~carry[3]

    r0 = G - (G @ basis_eq) @ basis_eq.T
    init = (r0, jnp.asarray(ne), jnp.zeros(G.shape[0], bool), jnp.asarray(False))
    return jax.lax.while_loop(running, body, init)[2]


def _kkt_system(H, A, G, keep):
    """`_kkt`'s matrix ``K`` for the kept rows of ``G``, the indices of those rows in its
    slots (``idx``) and which slots are used."""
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
    return K, idx, used


def _row_values(sol, idx, used, m, n, ne):
    """The slot entries of a KKT solution ``sol`` scattered to the ``m`` rows of G."""
    return jnp.zeros(m).at[idx].add(jnp.where(used, sol[n + ne :], 0.0))


def _kkt(H, A, b, G, h, keep):
    """Solve the KKT system of the equalities and the kept inequalities (as equalities).
    The kept rows (at most n − ne) are gathered into n − ne slots, unused slots a unit
    diagonal, so the symmetric system has 2n rows whatever G's size; it is solved by
    `lu_solve` inside `jax.lax.custom_linear_solve`, so its derivatives are implicit (one
    more solve), not through the elimination. Returns ``(c, multipliers)``, the
    multipliers per row of G (0 where not kept)."""
    n, ne = H.shape[0], A.shape[0]
    K, idx, used = _kkt_system(H, A, G, keep)
    rhs = jnp.concatenate([jnp.zeros(n), b, jnp.where(used, h[idx], 0.0)])
    K_held = jax.lax.stop_gradient(K)
    sol = jax.lax.custom_linear_solve(lambda x: K @ x, rhs, lambda _, r: lu_solve(K_held, r), symmetric=True)
    return sol[:n], _row_values(sol, idx, used, G.shape[0], n, ne)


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
    until every lane has stopped, a stopped lane no longer moving. Each step solves the
    normal equations (`lu_solve`) for the predictor and for the corrector. Returns
    ``(s, z, steps, u, converged)``: the slacks and multipliers of the inequalities, from
    which `solve_qp` takes the active set, the steps taken, the primal point and whether
    it converged (residuals < 1e-12, mean complementarity s·z/m < 1e-13).

    Past 1e-13 it goes on to 1e-16: where a smooth inequality is sampled densely, the rows
    next to one that is active have slacks of 1e-8 and less, and only there do their
    multipliers fall below their slacks. Where it then stalls or diverges instead (rows that
    pin a value leave no interior), the first iterate below 1e-13 is returned."""
    m = G.shape[0]
    u0 = lu_solve(Q, -q)
    s0 = h - G @ u0
    s0 = jnp.where(jnp.min(s0) > 0, s0, s0 + 1.0 - jnp.min(s0))
    z0 = jnp.ones(m)

    def residuals(u, s, z):
        return Q @ u + q + G.T @ z, G @ u + s - h

    def converged(rd, rp, mu, below=1e-13):
        return (jnp.max(jnp.abs(rd)) < 1e-12) & (jnp.max(jnp.abs(rp)) < 1e-12) & (mu < below)

    def rhs(s, z, rd, rp, rc):  # of the reduced (normal-equations) Newton system
        return -rd - G.T @ ((z * rp - rc) / s)

    def direction(du, s, z, rp, rc):
        ds = -rp - G @ du
        return du, ds, (-rc - z * ds) / s

    def max_step(v, dv):
        ratio = jnp.where(dv < 0, -v / jnp.where(dv < 0, dv, -1.0), jnp.inf)
        return jnp.minimum(1.0, jnp.min(ratio))

    def step(state):
        i, u, s, z, rd, rp, done, first, got = state
        mu = s @ z / m
        lhs = Q + G.T @ ((z / s)[:, None] * G)
        rc = s * z
        du = lu_solve(lhs, rhs(s, z, rd, rp, rc))  # predictor
        du, ds, dz = direction(du, s, z, rp, rc)
        a = jnp.minimum(max_step(s, ds), max_step(z, dz))
        mu_aff = (s + a * ds) @ (z + a * dz) / m
        sigma = (mu_aff / mu) ** 3
        rc = s * z + ds * dz - sigma * mu
        du = lu_solve(lhs, rhs(s, z, rd, rp, rc))  # corrector
        du, ds, dz = direction(du, s, z, rp, rc)
        a = 0.99 * jnp.minimum(max_step(s, ds), max_step(z, dz))
        new = (u + a * du, s + a * ds, z + a * dz)
        nrd, nrp = residuals(*new)
        sz = new[1] @ new[2]
        # a non-finite step keeps the iterate, and would recur identically every step after
        broken = ~jnp.all(jnp.isfinite(new[0]))
        keep = done | broken
        u, s, z, rd, rp = (jnp.where(keep, old, nw) for old, nw in zip((u, s, z, rd, rp), (*new, nrd, nrp)))
        save = ~keep & ~got & converged(nrd, nrp, sz / m)
        first = tuple(jnp.where(save, nw, old) for old, nw in zip(first, (*new, nrd, nrp)))
        got = got | save
        # a slack at ~0 with no complementarity left (e.g. two rows that pin a value, so no
        # strict interior): later steps no longer change which rows are active
        stalled = (jnp.min(new[1]) < 1e-20) & (sz / m < 1e-20)
        diverging = got & (sz > first[1] @ first[2])
        stop = converged(nrd, nrp, sz / m, 1e-16) | broken | stalled | diverging | _infeasible(G, h, new[2])
        return i + 1, u, s, z, rd, rp, done | stop, first, got

    def running(state):
        return (state[0] < IP_STEPS) & ~state[6]

    start = (u0, s0, z0, *residuals(u0, s0, z0))
    init = (0, *start, jnp.asarray(False), start, jnp.asarray(False))
    steps, u, s, z, rd, rp, _, first, got = jax.lax.while_loop(running, step, init)
    back = got & ~converged(rd, rp, s @ z / m, 1e-16)  # stalled or diverged past 1e-13
    u, s, z, rd, rp = (jnp.where(back, f, v) for f, v in zip(first, (u, s, z, rd, rp)))
    return s, z, steps, u, converged(rd, rp, s @ z / m)


def reduce_to_null_space(H, A, b, G, h):
    """The QP in the null space of its equalities, c = c0 + Z u (Householder QR of Aᵀ; c0 the
    least-norm point of A c = b): ``(basis_eq, (Q, q, Gz, hz), fixed)``, ``basis_eq`` the
    orthonormal columns spanning Aᵀ, ``(Q, q, Gz, hz)`` `_interior_point`'s problem,
    ``fixed`` the rows that the equalities already fix (e.g. y ≥ 0 where an end value is 0:
    0 ≤ ±rounding in the null space), left out of it (a slack of 1), and ``(c0, Z)``."""
    ne = A.shape[0]
    qa, ra = complete_qr(A.T)
    Z = qa[:, ne:]
    c0 = qa[:, :ne] @ lu_solve(ra.T, b)  # Q₁ R⁻ᵀ b
    Gz, hz = G @ Z, h - G @ c0
    fixed = jnp.linalg.norm(Gz, axis=1) <= 1e-12 * jnp.linalg.norm(G, axis=1)
    return qa[:, :ne], (Z.T @ H @ Z, Z.T @ (H @ c0), Gz, jnp.where(fixed, 1.0, hz)), fixed, (c0, Z)


def _scale(c):
    """The size that `TOL` is relative to: the largest entry of ``c``, at least 1."""
    return jnp.maximum(1.0, jnp.max(jnp.abs(c)))


def _feasible(G, h, c):
    """Whether ``c`` is finite and meets ``G c ≤ h`` to `TOL` (relative, `_scale`)."""
    return jnp.all(G @ c <= h + TOL * _scale(c)) & jnp.all(jnp.isfinite(c))


def _most_negative(keep, lam):
    """The kept row with the most negative multiplier, and whether it is below ``-TOL``
    (relative to the largest)."""
    lam_kept = jnp.where(keep, lam, jnp.inf)
    worst = jnp.argmin(lam_kept)
    return worst, lam_kept[worst] < -TOL * _scale(lam)


def _active_set(H, A, b, G, h):
    """The dual active-set method of Goldfarb & Idnani (Math. Prog. 27, 1983) from the
    equality-constrained minimiser, for `solve_qp`: while a row is violated by more than
    1e-12 (relative), the most violated one's multiplier grows along the KKT direction of
    the kept rows (one `lu_solve` per step) until the row holds (it is kept) or a kept
    row's multiplier reaches zero (that row is dropped, and the same row goes on). Every
    iterate is dual feasible, so where no row is violated it is optimal. (The presets' fair
    SAC QPs have no active row; their waterline QPs one and four, found in 5 and 10
    steps.) Stops unverified at `ACTIVE_STEPS` steps, at n − ne kept rows, or where no
    step exists (infeasible, or rows that depend on the kept ones); verified means
    `_kkt`'s solution for the kept set is feasible to `TOL` with multipliers ≥ ``-TOL``
    (relative), as in `solve_qp`. The steps run on gradient-stopped data; that solution is
    `_kkt`'s of the data given, so it is `solve_qp`'s differentiable one. Returns ``(keep,
    verified, c)``."""
    n, ne, m = H.shape[0], A.shape[0], G.shape[0]
    data = (H, A, b, G, h)
    H, A, b, G, h = (jax.lax.stop_gradient(x) for x in data)

    def most_violated(c, keep):
        excess = jnp.where(keep, -jnp.inf, G @ c - h)
        most = jnp.argmax(excess)
        return most, excess[most] > 1e-12 * _scale(c)

    def step(carry):
        i, keep, c, lam, p, _ = carry
        K, idx, used = _kkt_system(H, A, G, keep)
        sol = lu_solve(K, jnp.concatenate([-G[p], jnp.zeros(n)]))
        z, r = sol[:n], _row_values(sol, idx, used, m, n, ne)
        slope = G[p] @ z  # ≤ 0: the row's value falls as its multiplier grows
        steep = slope < -1e-14 * jnp.linalg.norm(G[p]) ** 2
        full = jnp.where(steep, (G[p] @ c - h[p]) / -jnp.where(steep, slope, -1.0), jnp.inf)
        ratios = jnp.where(keep & (r < 0), lam / -jnp.where(r < 0, r, -1.0), jnp.inf)
        j = jnp.argmin(ratios)
        t = jnp.minimum(full, ratios[j])
        add = full <= ratios[j]
        move = jnp.isfinite(t) & jnp.all(jnp.isfinite(sol)) & (~add | (jnp.sum(keep) < n - ne))
        t = jnp.where(move, t, 0.0)
        c = c + t * z
        lam = (lam + t * r).at[p].add(t)
        keep = jnp.where(move & add, keep.at[p].set(True), jnp.where(move, keep.at[j].set(False), keep))
        lam = jnp.where(move & ~add, lam.at[j].set(0.0), lam)
        most, violated = most_violated(c, keep)
        going = move & (~add | violated) & (i + 1 < ACTIVE_STEPS)
        return i + 1, keep, c, lam, jnp.where(add, most, p), going

    none = jnp.zeros(m, bool)
    c0, _ = _kkt(H, A, b, G, h, none)
    most, violated = most_violated(c0, none)
    start = (0, none, c0, jnp.zeros(m), most, violated & (ACTIVE_STEPS > 0))
    _, keep, *_ = jax.lax.while_loop(lambda carry: carry[-1], step, start)
    c, lam = _kkt(*data, keep)
    c_held, lam_held = jax.lax.stop_gradient(c), jax.lax.stop_gradient(lam)
    return keep, _feasible(G, h, c_held) & ~_most_negative(keep, lam_held)[1] & (ACTIVE_STEPS > 0), c


def _interior_point_active_set(H, A, b, G, h):
    """The active set from `_interior_point` (see `solve_qp`): ``(keep, verified,
    infeasible)``."""
    basis_eq, reduced, fixed, (c0, Z) = reduce_to_null_space(H, A, b, G, h)
    s, z, _, u, converged = _interior_point(*reduced)
    infeasible = _infeasible(reduced[2], reduced[3], z)
    z = jnp.where(fixed, 0.0, z)
    keep = _independent(basis_eq, G, z > s)
    c_ip = c0 + Z @ u

    def settle(carry):
        i, keep, _, _ = carry
        c, lam = _kkt(H, A, b, G, h, keep)
        certified = converged & (jnp.max(jnp.abs(c - c_ip)) <= 1e-6 * _scale(c))
        worst, negative = _most_negative(keep, lam)
        ok = _feasible(G, h, c) & (~negative | certified)
        drop = jnp.where(i == 0, ~ok & converged, True) & negative & (i < DROPS)
        return i + 1, keep.at[worst].set(keep[worst] & ~drop), ok, drop

    _, last, ok, _ = jax.lax.while_loop(lambda carry: carry[3], settle, (0, keep, False, True))
    return jnp.where(ok, last, keep), ok, ~ok & infeasible


def solve_qp(qp: QP) -> tuple[Float[Array, " n"], Bool[Array, ""], Float[Array, ""], Bool[Array, ""]]:
    """Solve ``qp``. The active set is found on gradient-stopped data: first by
    `_active_set`'s few steps from the equality-constrained minimiser; where those do not
    verify a set, by `_interior_point` in the null space of the equalities, whose set is
    then polished: where its KKT solution is not verified optimal although the interior
    point converged, and a kept row's multiplier is negative (a row taken as active that is
    not), the row with the most negative multiplier is dropped and the system solved
    again, until none is negative or `DROPS` rows are dropped (primal active-set steps
    without a ratio test); that set is taken where its solution is verified. The KKT
    system of the equalities and the active rows is then solved exactly, and
    differentiably. Returns the solution, whether it is verified optimal (feasible to
    `TOL`; its multipliers ≥ 0, or, where the active rows are degenerate and the kept ones'
    multipliers are not all ≥ 0, the converged interior point's multipliers certify the
    same point), ½cᵀHc, and whether the interior point's multipliers prove the constraints
    infeasible (`_infeasible`; then so is every QP with these rows and more)."""
    data = (qp.H, qp.A, qp.b, qp.G, qp.h)
    _, verified, c_dual = _active_set(*data)

    def interior_point():
        keep, ok, infeasible = _interior_point_active_set(*(jax.lax.stop_gradient(x) for x in data))
        return _kkt(*data, keep)[0], ok, infeasible

    c, ok, infeasible = jax.lax.cond(verified, lambda: (c_dual, verified, jnp.asarray(False)), interior_point)
    return c, ok, 0.5 * c @ (qp.H @ c), infeasible
