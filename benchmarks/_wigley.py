"""Michell's wave resistance of the standard Wigley hull, as benchmark cases for any
version of the package (`compare_versions.py`, `run.py`)."""

from __future__ import annotations

import importlib

import jax
import jax.numpy as jnp


def wigley_cases(dh) -> dict:
    """Michell's R_w of the standard Wigley hull (L = 10 m, B/L = 0.1, T/L = 0.0625, one
    biquadratic patch) at the default quadrature: the 21-speed curve Fn 0.2–1.0
    (`michell_curve` where the version has it, else `jax.vmap` of `michell`), one speed
    (Fn 0.35), its `jax.grad` w.r.t. the control net, and `jax.vmap` of `michell` over the
    21 speeds (to set per speed beside the one-speed call)."""
    res = importlib.import_module(dh.__name__ + ".resistance")
    length, beam, draught = 10.0, 1.0, 0.625
    cu, cv = (0.0, 1.0, 1.0), (0.0, 2.0, 0.0)
    cp = jnp.asarray([[[length * j / 2, beam / 2 * cu[i] * cv[j], draught * i / 2] for j in range(3)]
                      for i in range(3)])  # fmt: skip
    knots = jnp.asarray([0.0, 0, 0, 1, 1, 1])

    def rw(c, u):
        return res.michell(dh.BSplineSurface(c, knots, knots, 2, 2), u, draught=draught)

    speeds = jnp.linspace(0.2, 1.0, 21) * (9.80665 * length) ** 0.5
    if hasattr(res, "michell_curve"):

        def curve(c):
            return res.michell_curve(
                dh.BSplineSurface(c, knots, knots, 2, 2), speeds, draught=draught
            ).resistance
    else:

        def curve(c):
            return jax.vmap(lambda u: rw(c, u))(speeds)

    one = 0.35 * (9.80665 * length) ** 0.5
    return {
        "Wigley curve, 21 speeds": (jax.jit(curve), (cp,)),
        "Wigley, vmap of michell over 21 speeds": (jax.jit(jax.vmap(lambda u: rw(cp, u))), (speeds,)),
        "Wigley, one speed": (jax.jit(lambda c: rw(c, one)), (cp,)),
        "Wigley, grad of one speed": (jax.jit(jax.grad(lambda c: rw(c, one))), (cp,)),
    }
