"""Sectional Area Curve (Sec. 3.1): a cubic B-spline with 5 control points."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._bspline import basis
from ._curves import area_and_moment, solve_realistic
from ._params import DesignOptions, HullParameters

SAC_DEGREE = 3
SAC_KNOTS = np.array([0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0])


class SAC(eqx.Module):
    """The solved SAC: ``control_points`` (5, 2) with columns (x [m], area [m²])."""

    control_points: Float[Array, "n 2"]
    residual: Float[Array, " 2"]
    """Non-dimensional residuals (area − Disp)/Disp and (moment − Disp·LCB)/(Disp·LWL)."""
    realistic: Array
    converged: Array
    jacobian_condition: Float[Array, ""]
    """Condition number of the 2×2 system's Jacobian at its root (``curves="paper"``); NaN
    for fair curves, which solve no nonlinear system."""
    knot_vector: tuple[float, ...] = eqx.field(static=True, default=tuple(SAC_KNOTS.tolist()))
    degree: int = eqx.field(static=True, default=SAC_DEGREE)

    @property
    def knots(self) -> np.ndarray:
        return np.asarray(self.knot_vector)

    def evaluate(self, t, deriv: int = 0) -> Float[Array, "... 2"]:
        return basis(self.knots, self.degree, t, deriv) @ self.control_points


def sac_control_points(unknowns: Float[Array, " 2"], p: HullParameters) -> Float[Array, "5 2"]:
    """Control polygon from the reduced unknowns (XP1, YP2) by Eqs. (2)–(5)."""
    xp1, yp2 = unknowns[0], unknowns[1]
    ta = jnp.tan(jnp.deg2rad(p.sac_angle_aft))
    tf = jnp.tan(jnp.deg2rad(p.sac_angle_fore))
    yp0, yp4, xp4 = p.sac_area_aft, p.sac_area_fore, p.lwl
    yp1 = yp0 + ta * xp1  # Eq. (4), XP0 = 0
    yp3 = yp1  # Eq. (3)
    xp3 = xp4 - (yp3 - yp4) / tf  # Eq. (5)
    xp2 = 2.0 * p.x_max - 0.5 * (xp1 + xp3)  # Eq. (2)
    x = jnp.stack([jnp.zeros_like(xp1), xp1, xp2, xp3, xp4])
    y = jnp.stack([yp0, yp1, yp2, yp3, yp4])
    return jnp.stack([x, y], axis=-1)


def sac_residual(unknowns: Float[Array, " 2"], p: HullParameters) -> Float[Array, " 2"]:
    """Non-dimensional residuals of the area (Eq. 6) and moment (Eq. 8) constraints."""
    return _residual_of(sac_control_points(unknowns, p), SAC_KNOTS, SAC_DEGREE, p)


def sac_starts(p: HullParameters) -> Float[Array, "k 2"]:
    """Starting points: the paper's XP1 = 0.25·LWL, YP2 = 0.5·LWL (SPEC trap 3) first,
    then XP1 ∈ {0.1, 0.25, 0.4}·LWL × YP2 ∈ {1, 1.5, 2.5}·Disp/LWL."""
    mean = p.displacement / p.lwl
    grid = [(0.25 * p.lwl, 0.5 * p.lwl)] + [
        (fx * p.lwl, fy * mean) for fx in (0.1, 0.25, 0.4) for fy in (1.0, 1.5, 2.5)
    ]
    return jnp.stack([jnp.stack(g) for g in grid])


def solve_sac(p: HullParameters, options: DesignOptions) -> SAC:
    """Solve the reduced 2×2 system of Sec. 3.1 (Eq. 10) for (XP1, YP2); with
    ``options.curves == "fair"``, the fairness-optimal SAC (``diffhull._fair``)."""
    if options.curves == "fair":
        return _fair_sac(p, options)
    y, r, converged, realistic, cond = solve_realistic(
        sac_residual, sac_control_points, sac_starts(p), p, p.lwl, options
    )
    return SAC(sac_control_points(y, p), r, realistic, converged, cond)


def _fair_sac(p: HullParameters, options: DesignOptions) -> SAC:
    from ._fair import fair_sac_ordinates

    return fair_sac(p, options, *fair_sac_ordinates(p, options))


def fair_sac(p: HullParameters, options: DesignOptions, c, ok, realistic) -> SAC:
    """The fair SAC of area ordinates ``c`` (``ok`` and ``realistic`` from its QP)."""
    from ._fair import FAIR_DEGREE, fair_curve

    cp, knots, r, converged = fair_curve(c, ok, p, options, _residual_of)
    return SAC(cp, r, realistic & converged, converged, jnp.asarray(jnp.nan), knots, FAIR_DEGREE)


def _residual_of(cp, knots, degree, p: HullParameters) -> Float[Array, " 2"]:
    area, moment = area_and_moment(cp, knots, degree)
    return jnp.stack(
        [
            (area - p.displacement) / p.displacement,
            (moment - p.displacement * p.lcb) / (p.displacement * p.lwl),
        ]
    )
