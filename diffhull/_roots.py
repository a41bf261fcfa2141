"""Bracketed scalar root finding shared by the stages (never hangs: a bounded count)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

STEP_TOL = 1e-14
"""An element stops once its step moves it by at most this (roots lie in [0, 1])."""


def bracketed_newton(fun, x0: Float[Array, "..."], iterations: int) -> Float[Array, "..."]:
    """Root in [0, 1] of an increasing function, elementwise: ``fun(x) -> (f, f')``.

    Newton, with a bisection step whenever Newton would leave the bracket kept from the
    signs of f, for at most ``iterations`` steps; an element stops (keeps its value) once
    a step moves it by at most `STEP_TOL` or hits an exact root (f = 0), and the loop ends
    when every element has stopped, so an element's result does not depend on the others
    in its batch. The result is gradient-stopped, and so must be everything ``fun``
    closes over (the loop is a ``while_loop``, which reverse-mode AD cannot go through):
    callers take one Newton step from it with their differentiable function, which gives
    the implicit-function derivative.
    """

    def body(state):
        i, x, lo, hi, active = state
        f, d = fun(x)
        lo = jnp.where(f < 0, x, lo)
        hi = jnp.where(f > 0, x, hi)
        xn = x - f / jnp.where(d > 0, d, 1.0)
        ok = (d > 0) & (xn >= lo) & (xn <= hi)
        xn = jnp.where(f == 0, x, jnp.where(ok, xn, 0.5 * (lo + hi)))
        moving = active & (jnp.abs(xn - x) > STEP_TOL)
        return i + 1, jnp.where(active, xn, x), lo, hi, moving

    def cond(state):
        return (state[0] < iterations) & jnp.any(state[4])

    x0 = jax.lax.stop_gradient(x0)
    init = (0, x0, jnp.zeros_like(x0), jnp.ones_like(x0), jnp.ones(x0.shape, bool))
    _, x, _, _, _ = jax.lax.while_loop(cond, body, init)
    return jax.lax.stop_gradient(x)
