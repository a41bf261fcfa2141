"""Functions that a vmapped batch runs one design at a time.

Under `jax.vmap`, a `jax.lax.cond` with a batched predicate runs both branches for every
element, and a `jax.lax.while_loop` runs until its slowest element stops. A stage whose
costly work is conditional (the fair curves' candidate and joint QPs, which most designs
skip) is then much cheaper as a loop over the batch, in which each design takes only its
own branch, than as one vectorised program.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree


def _split(tree):
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    inexact = [jnp.issubdtype(jnp.result_type(leaf), jnp.inexact) for leaf in leaves]
    return leaves, treedef, inexact


def one_design_at_a_time(fun: Callable) -> Callable:
    """``fun`` (one pytree argument, a pytree result), run element by element where it is
    batched (`jax.custom_batching.sequential_vmap`: a `jax.lax.map` over the batch), so
    its conditional work is done only where taken. Differentiable in forward and reverse
    mode: the derivative is ``fun``'s Jacobian on its floating-point leaves (`jax.jacfwd`,
    one column per input float, computed in the same loop) applied to the tangent, a
    linear map that reverse mode transposes. The Jacobian is formed only under
    differentiation."""

    def flat(x):
        leaves, treedef, inexact = _split(x)
        xf, unravel = ravel_pytree([leaf for leaf, f in zip(leaves, inexact) if f])

        def rebuild(xf):
            it = iter(unravel(xf))
            return jax.tree_util.tree_unflatten(treedef, [next(it) if f else leaf for leaf, f in zip(leaves, inexact)])

        return xf, rebuild

    def with_jacobian(x):
        xf, rebuild = flat(x)

        def outputs(xf):
            out = fun(rebuild(xf))
            leaves, _, inexact = _split(out)
            return ravel_pytree([leaf for leaf, f in zip(leaves, inexact) if f])[0], out

        jac, out = jax.jacfwd(outputs, has_aux=True)(xf)
        return out, jac

    @jax.custom_jvp
    def run(x):
        return jax.custom_batching.sequential_vmap(fun)(x)

    @run.defjvp
    def run_jvp(primals, tangents):
        (x,), (dx,) = primals, tangents
        out, jac = jax.custom_batching.sequential_vmap(with_jacobian)(x)
        leaves, treedef, inexact = _split(out)
        dx_leaves, _, _ = _split(dx)
        dxf = ravel_pytree([t for t, f in zip(dx_leaves, _split(x)[2]) if f])[0]
        _, unravel = ravel_pytree([leaf for leaf, f in zip(leaves, inexact) if f])
        it = iter(unravel(jac @ dxf))
        d_out = [next(it) if f else np.zeros(np.shape(leaf), jax.dtypes.float0) for leaf, f in zip(leaves, inexact)]
        return out, jax.tree_util.tree_unflatten(treedef, d_out)

    return run
