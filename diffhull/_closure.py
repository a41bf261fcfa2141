"""Closure: make the final surface, not only the SAC and waterline, meet the targets."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._hydrostatics import hydrostatics
from ._params import DesignOptions, HullParameters, _as_float

CLOSED_FIELDS = ("displacement", "lcb", "awp", "lcf")


def _targets(p, y) -> dict:
    """The corrected (Disp', LCB', AWP', LCF') of ``p`` for corrections ``y``; ``p`` may
    hold arrays (traced) or floats (`_on_host`)."""
    return dict(
        displacement=p.displacement * y[0],
        lcb=p.lcb + p.lwl * y[1],
        awp=p.awp * y[2],
        lcf=p.lcf + p.lwl * y[3],
    )


def _deviations(p, measured) -> tuple:
    """(V − Disp)/Disp, (LCB_s − LCB)/LWL, (AWP_s − AWP)/AWP, (LCF_s − LCF)/LWL, as for `_targets`."""
    return (
        (measured.displacement - p.displacement) / p.displacement,
        (measured.lcb - p.lcb) / p.lwl,
        (measured.awp - p.awp) / p.awp,
        (measured.lcf - p.lcf) / p.lwl,
    )


def _with_targets(p: HullParameters, y: Float[Array, " 4"]) -> HullParameters:
    return dataclasses.replace(p, **_targets(p, y))


def _on_host(tree) -> SimpleNamespace:
    """The closed fields and ``lwl`` of parameters or hydrostatics as Python floats."""
    return SimpleNamespace(**{name: float(getattr(tree, name)) for name in CLOSED_FIELDS + ("lwl",)})


def _with_targets_on_host(p: HullParameters, host: SimpleNamespace, y: np.ndarray) -> HullParameters:
    """`_with_targets` in NumPy from ``host = _on_host(p)``, for concrete parameters (no XLA
    program to compile)."""
    new = _targets(host, y)
    values = tuple(_as_float(v) for v in new.values())  # tree_at runs no field converter
    return eqx.tree_at(lambda q: tuple(getattr(q, n) for n in new), p, values)


def surface_deviation(p: HullParameters, measured) -> Float[Array, " 4"]:
    """(V − Disp)/Disp, (LCB_s − LCB)/LWL, (AWP_s − AWP)/AWP, (LCF_s − LCF)/LWL."""
    return jnp.stack(_deviations(p, measured))


def closed_curve_parameters(p: HullParameters, options: DesignOptions, design_fn):
    """Curve targets (Disp', LCB', AWP', LCF') whose surface meets (Disp, LCB, AWP, LCF).

    A fixed-point iteration ``y ← y − deviation(surface(y))`` in non-dimensional
    corrections: the surface deviates from the curves by a small, smooth amount, so the
    map is a strong contraction. ``optimistix.fixed_point`` with its default implicit
    adjoint gives exact derivatives of the closed design. Returns the corrected
    parameters and the final deviation.
    """
    import optimistix as optx  # imported when traced: a process running exported programs needs none

    def step(y, p):
        hull = design_fn(_with_targets(p, y), options)
        return y - surface_deviation(p, hydrostatics(hull, p.draught))

    y0 = jnp.array([1.0, 0.0, 1.0, 0.0])
    solver = optx.FixedPointIteration(rtol=options.closure_rtol, atol=options.closure_rtol)
    sol = optx.fixed_point(step, solver, y0, args=p, max_steps=options.closure_max_steps, throw=False)
    return _with_targets(p, sol.value), sol.result == optx.RESULTS.successful


def closed_curve_parameters_on_host(p: HullParameters, options: DesignOptions, design_fn):
    """`closed_curve_parameters` for concrete parameters, iterated from Python.

    The same steps and stopping rule as `optimistix.FixedPointIteration` inside
    `optimistix.fixed_point`: ``y ← step(y)`` until ``max|Δy| / (atol + rtol·|y_new|) < 1``,
    failing on a non-finite iterate or after ``closure_max_steps`` steps. Each step runs
    the compiled ``design_fn`` and `hydrostatics` programs that the final hull and the
    caller's own `hydrostatics` use, so an eager design with closure compiles one design
    program instead of a larger one holding the design twice (inside the fixed point's
    loop and after it); the results agree with the traced path to rounding (tested).
    Not differentiable: traced parameters take `closed_curve_parameters`.
    """
    tol = options.closure_rtol
    target = _on_host(p)
    y, ok = np.array([1.0, 0.0, 1.0, 0.0]), False
    for _ in range(options.closure_max_steps):
        measured = hydrostatics(design_fn(_with_targets_on_host(p, target, y), options), p.draught)
        new_y = y - np.array(_deviations(target, _on_host(measured)))
        error = np.max(np.abs(y - new_y) / (tol + tol * np.abs(new_y)))
        finite = bool(np.all(np.isfinite(y)))
        y = new_y
        if not finite or error < 1:
            ok = finite
            break
    return _with_targets_on_host(p, target, y), ok
