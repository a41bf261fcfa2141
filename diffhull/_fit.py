"""Constrained least-squares B-spline fit of each station (Sec. 3.4)."""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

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
    tolerance: float = eqx.field(static=True)

    @property
    def within_tolerance(self) -> Array:
        return self.max_distance <= self.tolerance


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
    normal equations can be ill-conditioned with many control points and uses SVD;
    ``cond(G_II) = cond(B)²`` for the interior columns B of A. On both presets' stations
    cond(B) ≤ 5.4 with the default 9 control points and ≤ 9.8 with 16, and the fitted
    control points agree with a QR solution of the same problem (what this function did
    before) to ≤ 4e-14 m after all sweeps with 6 to 16 control points (both presets;
    `benchmarks/fit_kernels.py` prints the default case). With 20
    the sailing ship has a station whose B is nearly rank deficient (cond 4e10): there the
    control points are undetermined along a null direction by any method (QR and this
    differ by 0.66 m with the same sample distances to 4e-15 m). If B is rank deficient
    (no samples under some interior basis function) the Cholesky factor is NaN, so are
    the control points, and the station fails its tolerance check (NaN ≤
    tolerance is False), so the status says so.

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
    ``∂f/∂t ≤ 0``. Exact for converged foot points, which the fit's are (the projection
    residual after each sweep's Newton steps is at rounding level from the second sweep
    on and ≤ 4e-9 in the first, on both presets); the starting ``t`` has no influence.
    Its reverse pass costs one evaluation of ``f``, not the Newton steps unrolled."""
    t, points, ctrl = primals
    _, d_points, d_ctrl = tangents
    ts = _foot_points(spline, steps, t, points, ctrl)
    _, df, dfdt = jax.jvp(lambda q, c: _orthogonality(ts, q, c, spline), (points, ctrl),
                          (d_points, d_ctrl), has_aux=True)
    free = (ts > 0) & (ts < 1) & (dfdt > 0)
    free = free.at[0].set(False).at[-1].set(False)
    return ts, jnp.where(free, -df / jnp.where(free, dfdt, 1.0), 0.0)


def fit_station(points, d0, d1, straight, spline: SpanPolynomials, options: DesignOptions):
    """One station: centripetal start, then ``fit_iterations`` sweeps of project-and-refit.

    The sweeps run a fixed count (a ``fori_loop``), so the fit is a smooth function of
    the samples, and AD differentiates through the sweeps, with each projection's foot
    points differentiated implicitly (`_foot_points`; exact, as they converge). The
    count defines the result: the sweeps settle only over thousands of iterations
    (the control points drift by centimetres along a nearly flat valley of the distance
    objective while the largest distance hardly changes; `benchmarks/fit_convergence.py`),
    so there is no practical converged fit to differentiate instead.

    A ``straight`` station (a stem line) keeps chord-length parameters and is not
    corrected: every parameterisation of a line fits it exactly, so correction would
    drift among them; chord length gives the unique evenly spaced control polygon.
    """
    t_chord = centripetal(points, exponent=1.0)
    t = jnp.where(straight, t_chord, centripetal(points))

    def sweep(_, t):
        ctrl = _constrained_lsq(t, points, d0, d1, spline)
        t = _project(t, points, ctrl, spline, options.projection_steps)
        return jnp.where(straight, t_chord, t)

    t = jax.lax.fori_loop(0, options.fit_iterations, sweep, t)
    ctrl = _constrained_lsq(t, points, d0, d1, spline)
    t = _project(t, points, ctrl, spline, options.projection_steps)
    (c,) = spline.curve_components(ctrl, t)
    dist = jnp.sqrt(sum((a - points[:, d]) ** 2 for d, a in enumerate(c)) + 1e-300)
    return ctrl, t, dist


def fit_stations(stations: Stations, options: DesignOptions) -> StationFits:
    """Fit every station with the same degree, control-point count and knots (Sec. 3.4)."""
    degree, n_ctrl = options.fit_degree, options.n_ctrl
    knots = clamped_uniform_knots(n_ctrl, degree)
    spline = SpanPolynomials(knots, degree)
    fit = jax.vmap(lambda q, a, b, s: fit_station(q, a, b, s, spline, options))
    ctrl2, t, dist = fit(
        stations.points, stations.tangent_keel, stations.tangent_deck, stations.straight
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
        tolerance=float(options.tolerance),
    )


def station_curve_points(fits: StationFits, t) -> Float[Array, "n_st ... 3"]:
    """Evaluate every fitted station at parameters ``t``."""
    return jnp.einsum("...i,sik->s...k", basis(fits.knots, fits.degree, t), fits.control_points)

