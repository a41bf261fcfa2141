"""Closure: make the final surface, not only the SAC and waterline, meet the targets."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, Float

from ._hydrostatics import hydrostatics
from ._params import DesignOptions, HullParameters

CLOSED_FIELDS = ("displacement", "lcb", "awp", "lcf")


def _with_targets(p: HullParameters, y: Float[Array, " 4"]) -> HullParameters:
    return dataclasses.replace(
        p,
        displacement=p.displacement * y[0],
        lcb=p.lcb + p.lwl * y[1],
        awp=p.awp * y[2],
        lcf=p.lcf + p.lwl * y[3],
    )


def surface_deviation(p: HullParameters, measured) -> Float[Array, " 4"]:
    """(V − Disp)/Disp, (LCB_s − LCB)/LWL, (AWP_s − AWP)/AWP, (LCF_s − LCF)/LWL."""
    return jnp.stack(
        [
            (measured.displacement - p.displacement) / p.displacement,
            (measured.lcb - p.lcb) / p.lwl,
            (measured.awp - p.awp) / p.awp,
            (measured.lcf - p.lcf) / p.lwl,
        ]
    )


def closed_curve_parameters(p: HullParameters, options: DesignOptions, design_fn):
    """Curve targets (Disp', LCB', AWP', LCF') whose surface meets (Disp, LCB, AWP, LCF).

    A fixed-point iteration ``y ← y − deviation(surface(y))`` in non-dimensional
    corrections: the surface deviates from the curves by a small, smooth amount, so the
    map is a strong contraction. ``optimistix.fixed_point`` with its default implicit
    adjoint gives exact derivatives of the closed design. Returns the corrected
    parameters and the final deviation.
    """

    def step(y, p):
        hull = design_fn(_with_targets(p, y), options)
        return y - surface_deviation(p, hydrostatics(hull, p.draught))

    y0 = jnp.array([1.0, 0.0, 1.0, 0.0])
    solver = optx.FixedPointIteration(rtol=options.closure_rtol, atol=options.closure_rtol)
    sol = optx.fixed_point(step, solver, y0, args=p, max_steps=options.closure_max_steps, throw=False)
    return _with_targets(p, sol.value), sol.result == optx.RESULTS.successful
