"""Loft (Sec. 3.5): interpolate the stations' control points along the length."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._bspline import BSplineSurface, averaged_knots, basis
from ._fit import StationFits


def loft_parameters(ctrl: Float[Array, "n_st n_ctrl 3"]) -> Float[Array, " n_st"]:
    """Centripetal v of the stations, averaged over the control-point rows (P&T Eq. 10.8)."""
    d = jnp.linalg.norm(jnp.diff(ctrl, axis=0), axis=-1)  # (n_st-1, n_ctrl)
    step = jnp.sqrt(d)
    c = jnp.concatenate([jnp.zeros((1, ctrl.shape[1]), ctrl.dtype), jnp.cumsum(step, 0)], 0)
    return jnp.mean(c / c[-1], axis=-1)


def loft_degree(degree_v: int, n_stations: int) -> int:
    """The surface's degree in v: ``degree_v``, lowered to ``n_stations − 1`` if needed."""
    return min(degree_v, n_stations - 1)


def loft(fits: StationFits, degree_v: int = 3) -> tuple[BSplineSurface, Float[Array, " n_st"]]:
    """Skin the fitted stations into one surface interpolating each at its ``v_d``.

    Solves ``Σ_j W_ij M_j(v_d) = V_id`` (Eq. 23) with M + 1 = q stations, knots by
    averaging (P&T Eq. 9.8). Returns the surface and the station parameters ``v_d``.
    """
    import lineax as lx  # imported when traced: a process running exported programs needs none

    ctrl = fits.control_points
    n_st = ctrl.shape[0]
    degree_v = loft_degree(degree_v, n_st)
    v = loft_parameters(ctrl)
    knots_v = averaged_knots(v, degree_v)
    mat = basis(knots_v, degree_v, v)  # (n_st, n_st)
    op = lx.MatrixLinearOperator(mat)
    rhs = ctrl.reshape(n_st, -1)
    solve = jax.vmap(lambda b: lx.linear_solve(op, b, lx.LU(), throw=False).value, in_axes=1, out_axes=1)
    w = solve(rhs).reshape(ctrl.shape)  # (n_st = n_v, n_ctrl = n_u, 3)
    surface = BSplineSurface(
        control_points=jnp.swapaxes(w, 0, 1),
        knots_u=fits.knots,
        knots_v=knots_v,
        degree_u=fits.degree,
        degree_v=degree_v,
    )
    return surface, v
