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
