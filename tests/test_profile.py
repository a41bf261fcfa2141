import dataclasses

import jax
import numpy as np
import pytest

import diffhull as dh


def test_profile_reproduces_quadratics_exactly():
    x = np.array([0.0, 1.3, 4.0, 5.5, 9.0])
    f = lambda s: 0.3 - 0.2 * s + 0.05 * s**2  # noqa: E731
    prof = dh.Profile(x, f(x))
    s = np.linspace(0, 9, 101)
    np.testing.assert_allclose(np.asarray(prof(s)), f(s), atol=1e-12)
    np.testing.assert_allclose(np.asarray(prof(s, deriv=1)), -0.2 + 0.1 * s, atol=1e-12)


def test_profile_is_c1_and_constant_outside():
    prof = dh.Profile([0.0, 2.0, 3.0, 7.0], [1.0, 0.0, 2.0, -1.0])
    for xk in (2.0, 3.0):
        lo, hi = prof(np.array([xk - 1e-9, xk + 1e-9]), deriv=1)
        np.testing.assert_allclose(lo, hi, atol=1e-6)
    np.testing.assert_allclose(np.asarray(prof(np.array([-1.0, 8.0]))), [1.0, -1.0])
    assert float(dh.Profile([0.0], [4.0])(3.0)) == 4.0


def test_profile_gradient_in_values_matches_fd():
    x = np.array([0.0, 1.0, 3.0])
    v = np.array([0.5, 0.2, 0.9])
    g = jax.grad(lambda v: dh.Profile(x, v)(1.7))(v)
    h = 1e-6
    fd = [(float(dh.Profile(x, v + h * e)(1.7)) - float(dh.Profile(x, v - h * e)(1.7))) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(g, fd, rtol=1e-7)


@pytest.mark.parametrize("nodes", [[0.4], [0.0, 1.0], [0.0, 0.2, 0.7, 1.0], [0.1, 0.3, 0.35, 0.6, 0.9]])
def test_numpy_evaluation_of_the_checks_equals_the_profile(nodes):
    """The eager checks evaluate profiles with NumPy (no JAX program to compile): the same
    interpolant as `Profile.__call__`, inside and outside the nodes, values and slopes."""
    from diffhull._params import _hermite

    x = np.asarray(nodes)
    v = np.cos(7 * x) + x**3
    prof = dh.Profile(x, v)
    grid = np.linspace(-0.3, 1.3, 401)
    for deriv in (0, 1):
        got = _hermite(np, x, v, grid, deriv)
        assert isinstance(got, np.ndarray)
        np.testing.assert_allclose(got, np.asarray(prof(grid, deriv)), rtol=1e-14, atol=1e-14)


def _lowerings(build):
    """How many XLA programs JAX lowers while ``build()`` runs."""
    from jax._src.dispatch import JAXPR_TO_MLIR_MODULE_EVENT

    count = []

    def listen(event, duration, **kwargs):
        if event == JAXPR_TO_MLIR_MODULE_EVENT:
            count.append(event)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        out = build()
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    return out, len(count)


def test_concrete_values_become_float64_arrays_without_compiling():
    """Python and NumPy values are converted on the host (no XLA program per shape, which
    a repeated command would pay for each); traced values, also inside lists, as before."""
    import jax.numpy as jnp

    xs = list(np.linspace(0.0, 1.0, 17))  # a length no other test builds
    prof, n = _lowerings(lambda: dh.Profile(xs, np.arange(17)))
    assert n == 0
    for leaf, want in ((prof.x, xs), (prof.value, np.arange(17.0))):
        assert isinstance(leaf, jax.Array) and leaf.dtype == jnp.float64 and not leaf.weak_type
        np.testing.assert_array_equal(leaf, want)
    fields = {**{f.name: getattr(dh.presets.patrol_boat(), f.name) for f in dataclasses.fields(dh.HullParameters)},
              "lwl": np.float32(16.7), "draught": 1}
    p, n = _lowerings(lambda: dh.HullParameters(**fields))
    assert n == 0 and p.lwl.dtype == p.draught.dtype == jnp.float64 and float(p.draught) == 1.0
    assert float(p.lwl) == float(np.float32(16.7))

    @jax.jit
    def traced(a):
        return dh.Profile([0.0, 1.0], [a, 2 * a]).value

    np.testing.assert_array_equal(traced(1.5), [1.5, 3.0])
