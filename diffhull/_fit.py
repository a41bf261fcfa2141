"""Constrained least-squares B-spline fit of each station (Sec. 3.4)."""

from __future__ import annotations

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
    ``P_{N−1} = Q_n − γ·d1``. The unknowns (α, γ, P2 … P_{N−2}) solve the reduced
    linear least-squares problem by QR, never the normal equations (the paper notes
    they are ill-conditioned). The x and y rows share the interior basis matrix B and
    couple only through α and γ, so one QR of B (n_pts × (N−3)) eliminates the
    interior points: α, γ solve the 2-column problem projected onto B's orthogonal
    complement, then ``P_int = R⁻¹ Qᵀ (rhs − α·a₁d0 + γ·a_{N−1}d1)`` per coordinate.
    This equals the QR solution of the full (2·n_pts × (2N−4)) system (to rounding)
    at a tenth of its flops. If B is rank-deficient (no samples under some interior basis
    function) the triangular solves give inf/NaN control points; the station then fails
    its tolerance check (NaN ≤ tolerance is False), so the status says so.
    """
    a = basis(spline.knots, spline.degree, t)  # (n_pts, n_ctrl)
    n_ctrl = a.shape[-1]
    q0, qn = points[0], points[-1]
    rhs = points - (a[:, :2].sum(-1, keepdims=True) * q0) - (a[:, -2:].sum(-1, keepdims=True) * qn)
    q, r = jnp.linalg.qr(a[:, 2 : n_ctrl - 2])

    def perp(v):
        return v - q @ (q.T @ v)

    col_a, col_g = a[:, 1], -a[:, -2]
    m = jnp.stack(
        [(perp(col_a)[:, None] * d0).reshape(-1), (perp(col_g)[:, None] * d1).reshape(-1)], -1
    )
    qm, rm = jnp.linalg.qr(m)
    alpha, gamma = jax.scipy.linalg.solve_triangular(rm, qm.T @ perp(rhs).reshape(-1))
    rest = rhs - alpha * col_a[:, None] * d0 - gamma * col_g[:, None] * d1
    interior = jax.scipy.linalg.solve_triangular(r, q.T @ rest)
    return jnp.concatenate(
        [q0[None], (q0 + alpha * d0)[None], interior, (qn - gamma * d1)[None], qn[None]], axis=0
    )


def _project(t, points, ctrl, spline: SpanPolynomials, steps):
    """Newton on ``(C(t) − Q)·C'(t) = 0`` per sample (Eq. 20), end samples held at 0 and 1."""
    max_step = 0.5 / (ctrl.shape[0] - spline.degree)

    def newton(_, t):
        c, c1, c2 = spline.curve(ctrl, t, (0, 1, 2))
        r = c - points
        f = jnp.sum(r * c1, -1)
        df = jnp.sum(c1 * c1, -1) + jnp.sum(r * c2, -1)
        step = jnp.where(df > 0, f / jnp.where(df > 0, df, 1.0), 0.0)
        # at most half a knot span at once, so a flat spot cannot scatter the foot points;
        # a smooth limiter (tanh), so that the fit stays a smooth function of its inputs
        step = max_step * jnp.tanh(step / max_step)
        return jnp.clip(t - step, 0.0, 1.0)

    t = jax.lax.fori_loop(0, steps, newton, t)
    return t.at[0].set(0.0).at[-1].set(1.0)


def fit_station(points, d0, d1, straight, spline: SpanPolynomials, options: DesignOptions):
    """One station: centripetal start, then ``fit_iterations`` sweeps of project-and-refit.

    The sweeps run a fixed count (a ``fori_loop``), so the fit is a smooth function of
    the samples and reverse- and forward-mode AD differentiate it exactly as computed.
    The count defines the result: the sweeps settle only over thousands of iterations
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
    (r,) = spline.curve(ctrl, t)
    r = r - points
    dist = jnp.sqrt(jnp.sum(r**2, -1) + 1e-300)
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

