"""Waterline (Sec. 3.2): a cubic Bézier curve with 4 control points (half-breadths)."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._bspline import basis
from ._curves import area_and_moment, ordinate_at_x, solve_realistic
from ._params import DesignOptions, HullParameters

WL_DEGREE = 3
WL_KNOTS = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0])


class Waterline(eqx.Module):
    """The solved waterline: ``control_points`` (4, 2), columns (x [m], half-breadth [m])."""

    control_points: Float[Array, "n 2"]
    residual: Float[Array, " 2"]
    """(AWP(curve) − AWP)/AWP and (AWP·LCF(curve) − AWP·LCF)/(AWP·LWL), both sides."""
    realistic: Array
    converged: Array
    jacobian_condition: Float[Array, ""]
    """Condition number of the 2×2 system's Jacobian at its root (``curves="paper"``); NaN
    for fair curves, which solve no nonlinear system."""
    knot_vector: tuple[float, ...] = eqx.field(static=True, default=tuple(WL_KNOTS.tolist()))
    degree: int = eqx.field(static=True, default=WL_DEGREE)

    @property
    def knots(self) -> np.ndarray:
        return np.asarray(self.knot_vector)

    def evaluate(self, t, deriv: int = 0) -> Float[Array, "... 2"]:
        return basis(self.knots, self.degree, t, deriv) @ self.control_points


def wl_control_points(unknowns: Float[Array, " 2"], p: HullParameters) -> Float[Array, "4 2"]:
    """Control polygon from the unknowns (x1, x2) by Eqs. (12)–(13)."""
    x1, x2 = unknowns[0], unknowns[1]
    ta = jnp.tan(jnp.deg2rad(p.wl_angle_aft))
    tf = jnp.tan(jnp.deg2rad(p.wl_angle_fore))
    y0, y3 = p.wl_halfbreadth_aft, p.wl_halfbreadth_fore
    y1 = y0 + ta * x1
    y2 = y3 + tf * (p.lwl - x2)
    x = jnp.stack([jnp.zeros_like(x1), x1, x2, p.lwl])
    y = jnp.stack([y0, y1, y2, y3])
    return jnp.stack([x, y], axis=-1)


def wl_residual(unknowns: Float[Array, " 2"], p: HullParameters) -> Float[Array, " 2"]:
    """Residuals of AWP = 2∫y dx (Eq. 14) and AWP·LCF = 2∫x y dx (Eq. 15)."""
    return _residual_of(wl_control_points(unknowns, p), WL_KNOTS, WL_DEGREE, p)


def _residual_of(cp, knots, degree, p: HullParameters) -> Float[Array, " 2"]:
    area, moment = area_and_moment(cp, knots, degree)
    return jnp.stack(
        [(2 * area - p.awp) / p.awp, (2 * moment - p.awp * p.lcf) / (p.awp * p.lwl)]
    )


def wl_starts(p: HullParameters) -> Float[Array, "k 2"]:
    """Starting points: the paper's x1 = 0.25·LWL, x2 = 0.75·LWL first, then
    x1 ∈ {0.1, 0.25, 0.4}·LWL × x2 ∈ {0.6, 0.75, 0.9}·LWL."""
    grid = [(0.25, 0.75)] + [(a, b) for a in (0.1, 0.25, 0.4) for b in (0.6, 0.75, 0.9)]
    return p.lwl * jnp.asarray(grid)


def solve_waterline(p: HullParameters, options: DesignOptions, sac=None) -> Waterline:
    """Solve the reduced 2×2 system of Sec. 3.2 (Eq. 16) for (x1, x2); with
    ``options.curves == "fair"``, the fairness-optimal waterline (``diffhull._fair``),
    whose station bounds need the solved ``sac``."""
    if options.curves == "fair":
        if sac is None:
            raise ValueError("curves='fair' builds the waterline after the SAC: pass sac=")
        return _fair_waterline(p, sac, options)
    y, r, converged, realistic, cond = solve_realistic(
        wl_residual, wl_control_points, wl_starts(p), p, p.lwl, options
    )
    return Waterline(wl_control_points(y, p), r, realistic, converged, cond)


def _fair_waterline(p: HullParameters, sac, options: DesignOptions) -> Waterline:
    from ._fair import fair_waterline_ordinates

    return fair_waterline(p, options, *fair_waterline_ordinates(p, station_areas(p, sac, options), options))


def station_areas(p: HullParameters, sac, options: DesignOptions) -> Float[Array, " n"]:
    """The SAC's sectional areas at the interior stations."""
    from ._fair import _station_xi

    return ordinate_at_x(sac, p.lwl * jnp.asarray(_station_xi(options)))


def fair_waterline(p: HullParameters, options: DesignOptions, c, ok, realistic, possible) -> Waterline:
    """The fair waterline of half-breadth ordinates ``c`` (``ok`` and ``realistic`` from its
    QP; ``possible``: whether each station has a buildable half-breadth)."""
    from ._fair import FAIR_DEGREE, fair_curve

    cp, knots, r, converged = fair_curve(c, ok, p, options, _residual_of)
    return Waterline(cp, r, realistic & converged, converged & jnp.all(possible), jnp.asarray(jnp.nan), knots, FAIR_DEGREE)
