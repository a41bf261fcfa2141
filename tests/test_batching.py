"""`diffhull._batching.one_design_at_a_time`: a vmapped batch runs each element's own branch,
and its derivatives in both modes equal the plain function's (against central differences
too)."""

import jax
import jax.numpy as jnp
import numpy as np

from diffhull._batching import one_design_at_a_time


def _calls():
    calls = []

    def fun(x):
        def costly():
            jax.debug.callback(lambda a: calls.append(np.size(a)), x["a"][0])
            return jnp.sin(x["a"]) * x["b"]

        y = jax.lax.cond(x["a"][0] > 0, costly, lambda: jnp.cos(x["a"]) * 2.0 * x["b"])
        return {"y": y, "taken": x["a"][0] > 0, "total": jnp.sum(y)}

    return fun, calls


_BATCH = {"a": jnp.array([[0.3, 0.5], [-0.2, 0.1], [-0.4, 0.7]]), "b": jnp.array([1.5, 2.0, 0.5])}


def test_vmap_runs_only_the_branch_each_element_takes():
    fun, calls = _calls()
    plain = jax.vmap(fun)(_BATCH)
    jax.effects_barrier()
    assert sum(calls) == 3  # plain vmap: the costly branch for every element
    calls.clear()
    got = jax.jit(jax.vmap(one_design_at_a_time(fun)))(_BATCH)
    jax.effects_barrier()
    assert sum(calls) == 1
    for key in plain:
        np.testing.assert_array_equal(np.asarray(got[key]), np.asarray(plain[key]))


def test_derivatives_in_both_modes_equal_the_plain_functions():
    fun, _ = _calls()
    wrapped = one_design_at_a_time(fun)

    def loss(f):
        return lambda x: f(x)["total"] + f(x)["y"][1] ** 2

    # each transform compiled once and called per element, not traced op by op per call
    pairs = [(jax.jit(transform(loss(wrapped))), jax.jit(transform(loss(fun))))
             for transform in (jax.grad, jax.jacfwd, jax.jacrev)]
    for i in range(3):
        x = jax.tree_util.tree_map(lambda v, i=i: v[i], _BATCH)
        for transformed, plain in pairs:
            got, want = transformed(x), plain(x)
            for key in want:
                np.testing.assert_allclose(np.asarray(got[key]), np.asarray(want[key]), rtol=1e-13, atol=1e-15)
        h = 1e-6
        fd = (loss(fun)({**x, "b": x["b"] + h}) - loss(fun)({**x, "b": x["b"] - h})) / (2 * h)
        np.testing.assert_allclose(float(pairs[0][0](x)["b"]), float(fd), rtol=1e-8)
    grads = jax.jit(jax.vmap(jax.grad(loss(wrapped))))(_BATCH)
    for i in range(3):
        x = jax.tree_util.tree_map(lambda v, i=i: v[i], _BATCH)
        np.testing.assert_allclose(np.asarray(grads["a"][i]), np.asarray(jax.grad(loss(fun))(x)["a"]), rtol=1e-13)
    tangent = jax.jvp(wrapped, (x,), (jax.tree_util.tree_map(jnp.ones_like, x),))[1]
    assert tangent["taken"].dtype == jax.dtypes.float0
