"""Constrained least-squares B-spline fit of each station (Sec. 3.4)."""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ._bspline import SpanPolynomials, basis, clamped_uniform_knots
from ._params import DesignOptions
from ._stations import Stations


class StationFits(eqx.Module):
    """Fitted stations: degree-p B-splines on one shared clamped uniform knot vector."""

    control_points: Float[Array, "n_st n_ctrl 3"]
    """Control points in (x, y, z); x is the station's own x."""
    knots: Float[Array, " m"]
    degree: int = eqx.field(static=True)
    params: Float[Array, "n_st n_pts"]
    """Foot-point parameter of every sample on its fitted curve."""
    distances: Float[Array, "n_st n_pts"]
    """Sample-to-curve distance, m."""
    max_distance: Float[Array, " n_st"]
    converged: Bool[Array, " n_st"]
    """The anchored fit met its convergence test within ``options.fit_iterations``."""
    iterations: Int[Array, " n_st"]
    """Newton systems the station's fit solved."""
    tolerance: float = eqx.field(static=True)

    @property
    def within_tolerance(self) -> Array:
        """Converged, and every sample within ``tolerance`` of its curve."""
        return self.converged & (self.max_distance <= self.tolerance)


def centripetal(points: Float[Array, "n 2"], exponent: float = 0.5) -> Float[Array, " n"]:
    """Centripetal parameters ``Δt ∝ |ΔQ|^(1/2)`` (NURBS Book Eq. 9.6 with exponent ½);
    ``exponent=1`` gives chord-length parameters (Eq. 9.5)."""
    d2 = jnp.sum(jnp.diff(points, axis=0) ** 2, -1)
    pos = d2 > 0
    step = jnp.where(pos, jnp.where(pos, d2, 1.0) ** (exponent / 2), 0.0)
    c = jnp.concatenate([jnp.zeros(1, points.dtype), jnp.cumsum(step)])
    return c / c[-1]


def _constrained_lsq(t, points, d0, d1, spline: SpanPolynomials):
    """Least squares with exact end points and end tangent directions (P&T §9.4.2).

    The first and last control points are the end samples; the second and the
    second-to-last lie on the imposed tangent lines, ``P1 = Q0 + α·d0`` and
    ``P_{N−1} = Q_n − γ·d1``. The unknowns (α, γ, P2 … P_{N−2}) minimise
    ``Σ|C(t_k) − Q_k|²``, which depends on the samples only through the Gram matrix
    ``G = AᵀA`` and ``H = AᵀQ`` of the basis matrix A (n_pts × (N+1)). Its stationarity
    conditions are solved as the paper's Eq. (19) with the constraints substituted: the
    interior rows ``G_II X = H_I − …`` (one Cholesky factorisation of the (N−3) × (N−3)
    interior block, shared by x and y) give X as an affine function of α and γ, and the
    α, γ rows then leave a 2 × 2 system (its Schur complement). The paper warns that the
    normal equations can be ill-conditioned with many control points and uses SVD:
    ``cond(G_II) = cond(B)²`` for the interior columns B of A, which costs accuracy against
    a QR solution only where B is ill-conditioned (`benchmarks/fit_kernels.py` compares
    them). Where B is nearly rank deficient the control points are undetermined along a
    null direction by any method (the fitted curve's distances to the samples are not). If
    B is rank deficient (no samples under some interior basis function) the Cholesky
    factor is NaN, so are the control points, and the station fails its tolerance check
    (NaN ≤ tolerance is False), so the status says so.

    Derivatives come from the optimality conditions (`_lsq`'s JVP) with the forward's
    Cholesky factor, not from AD through the factorisation: forward-mode AD through
    ``cho_factor`` hung XLA:CPU (jax 0.10.2) with 2100 stations in a batch
    (`tests/test_fit_loft.py`). The two agree to ≤ 1e-14 relative on 2100 sailing-ship
    stations and cost about the same in the fit's gradient (`benchmarks/fit_kernels.py`).
    """
    return _lsq(basis(spline.knots, spline.degree, t), points, d0, d1)


def _schur(g, d0, d1, x0, w, e1, e2):
    """Control points ``M z`` of the constrained system's solution ``z = (α, γ, X)`` for the
    rows' right-hand sides: ``x0 = G_II⁻¹ b_I`` (interior rows), ``e1`` and ``e2`` (the α and
    γ rows, as ``d0·Y_1`` and ``d1·Y_{N−1}``), with ``w = G_II⁻¹ [G_I1, G_I,N−1]``. Rows 0
    and N are zero."""
    n, inner = g.shape[0], slice(2, g.shape[0] - 2)
    w_a, w_g = w[:, 0], w[:, 1]  # X = x0 − α·w_a d0ᵀ + γ·w_g d1ᵀ

    def row(r):  # row r of G·Mz = G_rI x0 + α·k_a·d0 + γ·k_g·d1
        return g[r, inner] @ x0, g[r, 1] - g[r, inner] @ w_a, g[r, inner] @ w_g - g[r, n - 2]

    (c1, k1a, k1g), (c2, k2a, k2g) = row(1), row(n - 2)
    m = jnp.array([[k1a * (d0 @ d0), k1g * (d0 @ d1)], [k2a * (d1 @ d0), k2g * (d1 @ d1)]])
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    f1, f2 = e1 - d0 @ c1, e2 - d1 @ c2
    alpha = (f1 * m[1, 1] - m[0, 1] * f2) / det
    gamma = (m[0, 0] * f2 - m[1, 0] * f1) / det
    interior = x0 - alpha * w_a[:, None] * d0 + gamma * w_g[:, None] * d1
    return _rows(alpha * d0, interior, -gamma * d1), alpha, gamma


def _rows(second, interior, second_last, first=None, last=None):
    """Control points from their rows; the first and last rows zero unless given."""
    zero = jnp.zeros(2, interior.dtype)
    first, last = (zero if r is None else r for r in (first, last))
    return jnp.concatenate([first[None], second[None], interior, second_last[None], last[None]], 0)


def _ends(q0, qn, n):
    """The held part of the control points: ``Q0`` in rows 0, 1 and ``Qn`` in rows N−1, N."""
    return _rows(q0, jnp.zeros((n - 4, 2), q0.dtype), qn, q0, qn)


def _lsq_solve(a, points, d0, d1):
    n, inner = a.shape[-1], slice(2, a.shape[-1] - 2)
    g = a.T @ a
    p_fix = _ends(points[0], points[-1], n)
    y = a.T @ points - g @ p_fix  # Y = H − G·P_fix: the system's right-hand side is MᵀY
    factor = jax.scipy.linalg.cho_factor(g[inner, inner])
    rhs = jnp.concatenate([y[inner], g[inner, 1][:, None], g[inner, n - 2][:, None]], 1)
    sol = jax.scipy.linalg.cho_solve(factor, rhs)
    x0, w = sol[:, :2], sol[:, 2:]
    mz, alpha, gamma = _schur(g, d0, d1, x0, w, d0 @ y[1], d1 @ y[n - 2])
    return p_fix + mz, (g, factor, w, alpha, gamma)


@jax.custom_jvp
def _lsq(a, points, d0, d1):
    """`_constrained_lsq` for the basis matrix ``a``; differentiated through its
    optimality conditions (below), not through the factorisation."""
    return _lsq_solve(a, points, d0, d1)[0]


@_lsq.defjvp
def _lsq_jvp(primals, tangents):
    """Differentiating the optimality conditions ``Mᵀ(G·P − H) = 0``, ``P = P_fix + M z``:
    ``K dz = Mᵀ dY − dMᵀ Γ`` with ``K = MᵀGM``, ``Γ = Aᵀ(AP − Q)`` and ``dY = Aᵀ(dQ − dA P)
    − dAᵀ(AP − Q) − G(dP_fix + dM z)``; solved with the forward's Cholesky factor and Schur
    complement (`_schur`), so its transpose (the reverse pass) is the same solve again."""
    a, points, d0, d1 = primals
    da, dq, dd0, dd1 = tangents
    p, (g, factor, w, alpha, gamma) = _lsq_solve(a, points, d0, d1)
    n, inner = a.shape[-1], slice(2, a.shape[-1] - 2)
    res = a @ p - points
    gam1, gam2 = a[:, 1] @ res, a[:, n - 2] @ res  # the rows of Γ that dM acts on
    dm_z = _rows(alpha * dd0, jnp.zeros((n - 4, 2), p.dtype), -gamma * dd1)
    dp_fix = _ends(dq[0], dq[-1], n)
    dy = a.T @ (dq - da @ p) - da.T @ res - g @ (dp_fix + dm_z)
    x0 = jax.scipy.linalg.cho_solve(factor, dy[inner])
    e1 = d0 @ dy[1] - dd0 @ gam1
    e2 = d1 @ dy[n - 2] - dd1 @ gam2
    mdz, _, _ = _schur(g, d0, d1, x0, w, e1, e2)
    return p, dp_fix + dm_z + mdz


def _to_ctrl(z, q0, qn, d0, d1):
    """Control points ``P(z) = P_fix + M z`` of the constrained unknowns ``z = (α, γ, X)``:
    ``P_0 = Q_0``, ``P_1 = Q_0 + α·d0``, ``P_2 … P_{N−2} = X``, ``P_{N−1} = Q_n − γ·d1``,
    ``P_N = Q_n``."""
    interior = z[2:].reshape(-1, 2)
    return _rows(q0 + z[0] * d0, interior, qn - z[1] * d1, q0, qn)


def _mt(v, d0, d1):
    """``Mᵀ`` of `_to_ctrl` on the last two axes ``(n, 2)`` of ``v``: row vectors in the
    control points' coordinates to row vectors in ``z``."""
    return _mt_inner(v[..., 1:-1, :], d0, d1)


def _mt_inner(v, d0, d1):
    """`_mt` for rows of the unknown control points ``P_1 … P_{N−1}`` only."""
    k = v.shape[-2]
    return jnp.concatenate(
        [(v[..., 0, :] @ d0)[..., None], -(v[..., k - 1, :] @ d1)[..., None],
         v[..., 1 : k - 1, :].reshape(v.shape[:-2] + (2 * (k - 2),))], -1)  # fmt: skip


class _Anchored(eqx.Module):
    """One station's data for the anchored objective (Eq. below in `fit_station`)."""

    points: Float[Array, "n_pts 2"]
    d0: Float[Array, " 2"]
    d1: Float[Array, " 2"]
    s: Float[Array, " n_pts"]
    mu: Float[Array, ""]
    length: Float[Array, ""]


def _free(m):
    """True for the samples whose parameter is an unknown (all but the end samples)."""
    return (jnp.arange(m) > 0) & (jnp.arange(m) < m - 1)


def _gradient(z, t, data: _Anchored, spline: SpanPolynomials):
    """``½∇E``: ``g_z = Mᵀ Aᵀ R`` and ``g_t,k = C'(t_k)·r_k + μ (t_k − s_k)`` (zero at the held
    end samples), with ``R`` the residuals ``r_k = C(t_k) − Q_k`` and ``A`` the basis matrix."""
    ctrl = _to_ctrl(z, data.points[0], data.points[-1], data.d0, data.d1)
    a, a1 = spline.basis(t, (0, 1))
    r = a @ ctrl - data.points
    g_t = jnp.sum((a1 @ ctrl) * r, -1) + data.mu * (t - data.s)
    return _mt(a.T @ r, data.d0, data.d1), jnp.where(_free(t.shape[0]), g_t, 0.0)


def _local(z, t, data: _Anchored, spline: SpanPolynomials):
    """E and the blocks of ``½∇²E`` and ``½∇E`` at ``(z, t)``, from one basis evaluation.

    Exact Newton, not Gauss–Newton: ``H_zz = Mᵀ(G ⊗ I₂)M`` (``G = AᵀA``; E is quadratic
    in the control points), per sample ``h_k = |C'_k|² + r_k·C''_k + μ`` and the column
    ``Z_k = Mᵀ vec(a'_k r_kᵀ + a_k C'_kᵀ)`` of ``∂²E/∂z∂t_k`` (each ``t_k`` touches only its
    own residual ``r_k = C(t_k) − Q_k``), with the held end samples' rows replaced by the
    identity; also the Gauss–Newton part ``|C'_k|² + μ`` of ``h_k`` (for the damping), and
    the gradient ``g_z = Mᵀ Aᵀ R``, ``g_t,k = C'_k·r_k + μ (t_k − s_k)``. Only the rows of
    ``G`` of the unknown control points ``P_1 … P_{N−1}`` are formed."""
    d0, d1 = data.d0, data.d1
    ctrl = _to_ctrl(z, data.points[0], data.points[-1], d0, d1)
    a, a1, a2 = spline.basis(t, (0, 1, 2))
    r = a @ ctrl - data.points
    c1, c2 = a1 @ ctrl, a2 @ ctrl
    free = _free(t.shape[0])
    anchor = t - data.s
    energy = jnp.sum(r * r) + data.mu * jnp.sum(anchor * anchor)
    inner = a[:, 1:-1]
    g = inner.T @ inner
    g4 = g[:, None, :, None] * jnp.eye(2, dtype=g.dtype)[None, :, None, :]
    h_zz = _mt_inner(jnp.moveaxis(_mt_inner(g4, d0, d1), -1, 0), d0, d1)
    n = a.shape[-1]
    zk = jnp.concatenate(
        [(a1[:, 1] * (r @ d0) + a[:, 1] * (c1 @ d0))[:, None],
         -(a1[:, n - 2] * (r @ d1) + a[:, n - 2] * (c1 @ d1))[:, None],
         (a1[:, 2:-2, None] * r[:, None, :] + a[:, 2:-2, None] * c1[:, None, :]).reshape(t.shape[0], 2 * (n - 4))],
        -1)  # fmt: skip
    zk = jnp.where(free[:, None], zk, 0.0)
    speed2 = jnp.sum(c1 * c1, -1) + data.mu
    h_t = jnp.where(free, speed2 + jnp.sum(r * c2, -1), 1.0)
    gn_t = jnp.where(free, speed2, 1.0)
    g_t = jnp.where(free, jnp.sum(c1 * r, -1) + data.mu * anchor, 0.0)
    return energy, (h_zz, zk, h_t, gn_t, _mt(a.T @ r, d0, d1), g_t)


def _schur_factor(h_zz, zk, h_t):
    """Cholesky factor of the Schur complement ``S = H_zz − Σ_k Z_k Z_kᵀ / h_k`` (the
    ``t_k`` eliminated per sample); NaN when the Hessian is not positive definite."""
    s = h_zz - zk.T @ (zk / h_t[:, None])
    ok = jnp.all(h_t > 0)
    return jnp.where(ok, jnp.linalg.cholesky(s), jnp.nan)


def _schur_solve(chol, zk, h_t, b_z, b_t):
    """Solves ``[[H_zz, Z], [Zᵀ, diag h]] (dz, dt) = (b_z, b_t)`` with `_schur_factor`'s
    factor: ``S dz = b_z − Z (b_t / h)``, then ``dt = (b_t − Zᵀ dz) / h``."""
    rhs = b_z - zk.T @ (b_t / h_t)
    y = jax.scipy.linalg.solve_triangular(chol, rhs, lower=True)
    dz = jax.scipy.linalg.solve_triangular(chol.T, y, lower=False)
    return dz, (b_t - zk @ dz) / h_t


def _project(t, points, ctrl, spline: SpanPolynomials, steps):
    """Foot points: ``steps`` (≥ 1) Newton steps on ``(C(t) − Q)·C'(t) = 0`` per sample
    (Eq. 20) from ``t``, end samples held at 0 and 1. Differentiated implicitly
    (`_foot_points`)."""
    return _foot_points(spline, steps, t, points, ctrl)


def _orthogonality(t, points, ctrl, spline: SpanPolynomials):
    """``f = (C(t) − Q)·C'(t)`` (Eq. 20) and ``∂f/∂t = |C'|² + (C − Q)·C''`` per sample."""
    c, c1, c2 = spline.curve_components(ctrl, t, (0, 1, 2))
    r = [a - points[:, d] for d, a in enumerate(c)]
    f = sum(a * b for a, b in zip(r, c1))
    return f, sum(a * a for a in c1) + sum(a * b for a, b in zip(r, c2))


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _foot_points(spline: SpanPolynomials, steps: int, t, points, ctrl):
    max_step = 0.5 / (ctrl.shape[0] - spline.degree)

    def newton(t):
        f, df = _orthogonality(t, points, ctrl, spline)
        step = jnp.where(df > 0, f / jnp.where(df > 0, df, 1.0), 0.0)
        # at most half a knot span at once, so a flat spot cannot scatter the foot points;
        # a smooth limiter (tanh), so that the fit stays a smooth function of its inputs
        step = max_step * jnp.tanh(step / max_step)
        return jnp.clip(t - step, 0.0, 1.0)

    for _ in range(steps):  # unrolled: XLA fuses the steps, elementwise in the samples, into one loop
        t = newton(t)
    return t.at[0].set(0.0).at[-1].set(1.0)


@_foot_points.defjvp
def _foot_points_jvp(spline, steps, primals, tangents):
    """The implicit derivative of the foot point, ``dt = −(∂f/∂Q·dQ + ∂f/∂P·dP) / ∂f/∂t``
    at ``f = 0``, per sample; zero for the held ends, a foot point clipped to 0 or 1, or
    ``∂f/∂t ≤ 0``. Exact for converged foot points (``f = 0``;
    `benchmarks/projection_residual.py` measures the fit's); the starting ``t`` has no
    influence.
    Its reverse pass costs one evaluation of ``f``, not the Newton steps unrolled."""
    t, points, ctrl = primals
    _, d_points, d_ctrl = tangents
    ts = _foot_points(spline, steps, t, points, ctrl)
    _, df, dfdt = jax.jvp(lambda q, c: _orthogonality(ts, q, c, spline), (points, ctrl),
                          (d_points, d_ctrl), has_aux=True)
    free = (ts > 0) & (ts < 1) & (dfdt > 0)
    free = free.at[0].set(False).at[-1].set(False)
    return ts, jnp.where(free, -df / jnp.where(free, dfdt, 1.0), 0.0)


FIT_RTOL = 1e-7
"""Convergence test of `_newton`: an undamped-enough (λ ≤ 1) Newton step that moves every
unknown of ``z`` by at most ``FIT_RTOL`` times the station's length and every ``t_k`` by at
most ``FIT_RTOL``. Newton converges quadratically there, so the unknowns are then within
about ``FIT_RTOL²`` (relative) of the minimiser."""


def _start(data: _Anchored, spline: SpanPolynomials, steps: int):
    """The start: ``z`` of the linear least squares (`_constrained_lsq`) on the parameters
    ``s``, and ``t`` the foot points of the samples on that curve (``steps`` Newton steps
    of Eq. 20 from ``s``, `_foot_points`)."""
    p = _constrained_lsq(data.s, data.points, data.d0, data.d1, spline)
    alpha = (p[1] - p[0]) @ data.d0 / (data.d0 @ data.d0)  # P_1 = Q_0 + α·d0
    gamma = (p[-1] - p[-2]) @ data.d1 / (data.d1 @ data.d1)  # P_{N−1} = Q_n − γ·d1
    t = _foot_points(spline, steps, data.s, data.points, p)
    return jnp.concatenate([jnp.stack([alpha, gamma]), p[2:-2].reshape(-1)]), t


def _initial_state(data: _Anchored, spline: SpanPolynomials, steps: int):
    """`_newton`'s state at `_start`: ``(z, t, E, blocks, λ, iterations, converged)``."""
    z, t = _start(data, spline, steps)
    e, blocks = _local(z, t, data, spline)
    return z, t, e, blocks, jnp.asarray(1e-6, z.dtype), jnp.asarray(0), jnp.asarray(False)


def _step(spline: SpanPolynomials, data: _Anchored, state):
    """One iteration of `_newton`: solve the damped system at the current point, evaluate
    E and the blocks at the trial point (`_local`), keep whichever is accepted."""
    z, t, e, blocks, lam, it, _ = state
    h_zz, zk, h_t, gn_t, g_z, g_t = blocks
    h_t = h_t + lam * gn_t
    chol = _schur_factor(h_zz + lam * jnp.diag(jnp.diagonal(h_zz)), zk, h_t)
    dz, dt = _schur_solve(chol, zk, h_t, -g_z, -g_t)
    z1, t1 = z + dz, t + dt
    e1, blocks1 = _local(z1, t1, data, spline)
    ok = jnp.isfinite(e1) & (e1 <= e * (1 + 1e-12))  # a rise at rounding level is no rise
    small = (jnp.max(jnp.abs(dz)) <= FIT_RTOL * data.length) & (jnp.max(jnp.abs(dt)) <= FIT_RTOL)
    z, t, e, blocks = jax.tree_util.tree_map(
        lambda x, y: jnp.where(ok, x, y), (z1, t1, e1, blocks1), (z, t, e, blocks))
    lam = jnp.where(ok, jnp.maximum(0.1 * lam, 1e-15), jnp.maximum(10.0 * lam, 1e-2))
    return z, t, e, blocks, lam, it + 1, small & (state[4] <= 1.0)


FIT_ALL_STEPS = 6
"""Newton systems every station of a batch runs before the stations still running are
gathered (`_newton`): about the median station's count and a half (4 on both presets)."""


def _late_group(n: int) -> int:
    """How many of a batch of ``n`` stations `_newton` runs together after `FIT_ALL_STEPS`:
    a quarter, rounded up."""
    return max(1, -(-n // 4))


def _newton(spline: SpanPolynomials, max_iter: int, steps: int, data: _Anchored):
    """Damped Newton (Levenberg–Marquardt) on the joint unknowns ``(z, t)`` of a batch of
    stations (leading axis of ``data``) from `_start`: ``(H + λD) δ = −½∇E`` with the exact
    Hessian H (`_local`) and D its Gauss–Newton diagonal, the ``t_k`` eliminated per sample
    (`_schur_factor`, `_schur_solve`). A step is taken when it does not raise E (beyond
    rounding), then λ ← λ/10; else, or when the system is not positive definite, the step
    is refused and λ ← max(10λ, 10⁻²). λ starts at 10⁻⁶. Each station stops on `FIT_RTOL`,
    or after ``max_iter`` systems. Returns ``z``, ``t``, whether each converged and the
    number of systems each solved.

    Every station runs the same iterations as alone; the batch only decides which run
    together. All stations take `FIT_ALL_STEPS` systems; then the stations still running
    are gathered, a quarter of the batch at a time, and run to their end, so that one slow
    station does not make the whole batch (and, under `jax.vmap`, every design of a sweep)
    run its iteration count."""
    state = jax.vmap(lambda d: _initial_state(d, spline, steps))(data)
    if max_iter == 0:
        return state[0], state[1], state[6], state[5], state[3]
    step = jax.vmap(lambda d, st: _step(spline, d, st))

    def running(st):
        return (~st[6]) & (st[5] < max_iter)

    def advance(d, st):  # one system for each running station; the others keep their state
        new, run = step(d, st), running(st)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(run.reshape(run.shape + (1,) * (a.ndim - 1)), a, b),
                                      new, st)  # fmt: skip

    def run(d, st, bound):  # until no station is running, or the running ones reach ``bound``
        def going(st):
            return jnp.any(running(st) & (st[5] < bound))

        return jax.lax.while_loop(going, lambda st: advance(d, st), st)

    state = run(data, state, min(FIT_ALL_STEPS, max_iter))
    group = _late_group(data.points.shape[0])

    def next_group(st):
        idx = jnp.argsort(~running(st), stable=True)[:group]  # the running stations first
        take = functools.partial(jax.tree_util.tree_map, lambda a: a[idx])
        done = run(take(data), take(st), max_iter)
        return jax.tree_util.tree_map(lambda a, b: a.at[idx].set(b), st, done)

    state = jax.lax.while_loop(lambda st: jnp.any(running(st)), next_group, state)
    return state[0], state[1], state[6], state[5], state[3]


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _anchored_fits(spline: SpanPolynomials, max_iter: int, steps: int, data: _Anchored):
    """The minimisers ``(z, t)`` of a batch of stations' anchored objectives (`_newton`),
    with the convergence flags and iteration counts as floats; differentiated implicitly
    (below)."""
    return _fits_and_blocks(spline, max_iter, steps, data)[0]


def _fits_and_blocks(spline: SpanPolynomials, max_iter: int, steps: int, data: _Anchored):
    """`_anchored_fits`' ``(z, t, info)`` and `_newton`'s Hessian blocks at ``(z, t)``."""
    z, t, done, it, blocks = _newton(spline, max_iter, steps, data)
    return (z, t, jnp.stack([done, it], -1).astype(z.dtype)), blocks


@_anchored_fits.defjvp
def _anchored_fits_jvp(spline, max_iter, steps, primals, tangents):
    """The implicit function theorem at each minimiser: ``½∇E(z, t; θ) = 0`` gives
    ``H (dz, dt) = −∂_θ(½∇E)·dθ`` for the data ``θ`` (samples, tangent directions, anchor
    parameters and weight); one forward-mode pass of `_gradient` in θ and one solve with
    the Schur factor of the exact Hessian at the minimiser. Exact where the fit has
    converged; no derivative passes through the iterations. Linear in ``dθ`` with fixed
    factors, so the reverse pass is the transposed solve."""
    (data,), (d_data,) = primals, tangents
    (z, t, info), (h_zz, zk, h_t, *_) = _fits_and_blocks(spline, max_iter, steps, data)

    def tangent(z, t, h_zz, zk, h_t, data, d_data):
        chol = _schur_factor(h_zz, zk, h_t)
        _, (dg_z, dg_t) = jax.jvp(lambda d: _gradient(z, t, d, spline), (data,), (d_data,))
        return _schur_solve(chol, zk, h_t, -dg_z, -dg_t)

    dz, dt = jax.vmap(tangent)(z, t, h_zz, zk, h_t, data, d_data)
    return (z, t, info), (dz, dt, jnp.zeros_like(info))


def _station_data(points, d0, d1, straight, anchor: float) -> _Anchored:
    """The anchored objective of one station (`fit_station`): anchors ``s`` centripetal
    (chord length if ``straight``), ``μ = (anchor·L)²`` with ``L`` the sample polygon's
    length."""
    s = jnp.where(straight, centripetal(points, exponent=1.0), centripetal(points))
    length = jnp.sum(jnp.sqrt(jnp.sum(jnp.diff(points, axis=0) ** 2, -1)))
    return _Anchored(points, d0, d1, s, (anchor * length) ** 2, length)


def fit_station(points, d0, d1, straight, spline: SpanPolynomials, options: DesignOptions):
    """One station: the minimiser of the anchored distance objective, then its foot points.

    The control points ``P(z)`` (end points and end tangent directions imposed, `_to_ctrl`)
    and the parameters ``t_k`` of the samples minimise

        E(z, t) = Σ_k |C(t_k; P(z)) − Q_k|² + (w·L)² Σ_k (t_k − s_k)²,

    ``w = options.fit_anchor``, ``L`` the length of the station's sample polygon and
    ``s_k`` its centripetal parameters (NURBS Book Eq. 9.6), where the parameter
    correction also starts. The first term alone (point-distance minimisation, the paper's
    project-and-refit) has a nearly flat valley along reparameterisations of the curve;
    the second makes the minimiser unique and reached in a few Newton steps (`_newton`, at
    most ``options.fit_iterations``). Derivatives by the implicit function theorem at the
    minimiser (`_anchored_fits`). The reported parameters and distances are then the true
    foot points on the fitted curve (``options.projection_steps`` Newton steps on Eq. 20
    from ``t``, `_project`), which the tolerance is checked on.

    A ``straight`` station (a stem line) is anchored to chord-length parameters: there
    the curve with evenly spaced control points on the line fits every sample exactly at
    ``t = s`` (linear precision), so that is the minimiser, and the start.

    Returns the control points, foot-point parameters, distances, a convergence flag and
    the number of Newton systems solved.
    """
    one = [jnp.asarray(a)[None] for a in (points, d0, d1, straight)]
    return [a[0] for a in _fit_batch(*one, spline, options)]


def _fit_batch(points, d0, d1, straight, spline: SpanPolynomials, options: DesignOptions):
    """`fit_station` of a batch of stations (leading axis), fitted together (`_newton`)."""
    data = jax.vmap(lambda *a: _station_data(*a, options.fit_anchor))(points, d0, d1, straight)
    z, t, info = _anchored_fits(spline, options.fit_iterations, options.projection_steps, data)

    def finish(z, t, points, d0, d1):
        ctrl = _to_ctrl(z, points[0], points[-1], d0, d1)
        t = _project(t, points, ctrl, spline, options.projection_steps)
        (c,) = spline.curve_components(ctrl, t)
        return ctrl, t, jnp.sqrt(sum((a - points[:, d]) ** 2 for d, a in enumerate(c)) + 1e-300)

    ctrl, t, dist = jax.vmap(finish)(z, t, points, d0, d1)
    info = jax.lax.stop_gradient(info)
    return ctrl, t, dist, info[:, 0] > 0, info[:, 1].astype(jnp.int32)

def fit_stations(stations: Stations, options: DesignOptions) -> StationFits:
    """Fit every station with the same degree, control-point count and knots (Sec. 3.4)."""
    degree, n_ctrl = options.fit_degree, options.n_ctrl
    knots = clamped_uniform_knots(n_ctrl, degree)
    spline = SpanPolynomials(knots, degree)
    ctrl2, t, dist, converged, iterations = _fit_batch(
        stations.points, stations.tangent_keel, stations.tangent_deck, stations.straight, spline, options
    )
    x = jnp.broadcast_to(stations.x[:, None, None], ctrl2.shape[:2] + (1,))
    ctrl = jnp.concatenate([x, ctrl2], axis=-1)
    return StationFits(
        control_points=ctrl,
        knots=jnp.asarray(knots),
        degree=degree,
        params=t,
        distances=dist,
        max_distance=jnp.max(dist, axis=-1),
        converged=converged,
        iterations=iterations,
        tolerance=float(options.tolerance),
    )


def station_curve_points(fits: StationFits, t) -> Float[Array, "n_st ... 3"]:
    """Evaluate every fitted station at parameters ``t``."""
    return jnp.einsum("...i,sik->s...k", basis(fits.knots, fits.degree, t), fits.control_points)

