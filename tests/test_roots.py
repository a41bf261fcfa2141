"""The bracketed Newton root finder shared by the stages (`diffhull._roots`)."""

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import brentq

from diffhull._hydrostatics import _monotone_root
from diffhull._roots import bracketed_newton


def _cubic(a):
    """f(x) = x³ + a·x − 0.3 on [0, 1]: increasing for a > 0, one root inside for a < 0.7."""
    return lambda x: (x**3 + a * x - 0.3, 3 * x**2 + a)


def test_roots_match_brentq_and_do_not_depend_on_the_batch():
    a = jnp.array([1e-3, 0.05, 0.3, 0.6])
    x = bracketed_newton(_cubic(a), jnp.full(4, 0.5), 50)
    for ai, xi in zip(np.asarray(a), np.asarray(x)):
        assert abs(xi - brentq(lambda t: t**3 + ai * t - 0.3, 0.0, 1.0, xtol=1e-15)) < 1e-14
    # an element stops on its own step, so it is the same alone as in any batch
    one = jax.jit(lambda a: bracketed_newton(_cubic(a), jnp.full_like(a, 0.5), 50))
    for i in range(4):
        assert one(a[i : i + 1])[0] == x[i]


def test_iteration_bound_is_kept():
    """A root that bisection must find first (from x0 = 0, where f' is tiny, Newton leaves
    the bracket) is still far off after 3 steps, and found with enough of them."""

    def fun(x):
        return jnp.tanh(50 * (x - 0.7)), 50 / jnp.cosh(50 * (x - 0.7)) ** 2 + 1e-300

    x3 = bracketed_newton(fun, jnp.zeros(()), 3)
    x60 = bracketed_newton(fun, jnp.zeros(()), 60)
    assert 0.0 <= float(x3) <= 1.0 and abs(float(x3) - 0.7) > 1e-3  # 3 steps are not enough
    assert abs(float(x60) - 0.7) < 1e-14


def test_reverse_mode_through_a_root_on_traced_knots():
    """`_monotone_root` on traced knots (the midship section's v): reverse mode goes through
    its final Newton step, not through the loop, and matches finite differences."""
    c = jnp.array([0.0, 0.2, 0.5, 0.9, 1.3])
    knots = jnp.array([0.0, 0.0, 0.0, 0.0, 0.4, 1.0, 1.0, 1.0, 1.0])

    def root(k, c, target):
        return _monotone_root(c, k, 3, target)

    g = jax.grad(root, argnums=(0, 1, 2))(knots, c, 0.7)
    root = jax.jit(root)  # the differences: one compiled root, not its loop traced per call
    h = 1e-6
    for arg, grad in zip(range(3), g):
        base = [knots, c, jnp.asarray(0.7)]
        flat = np.ravel(np.asarray(base[arg], float))
        for i in range(flat.size):
            if arg == 0 and i != 4:  # the clamped end knots are not free
                continue
            up, dn = flat.copy(), flat.copy()
            up[i] += h
            dn[i] -= h
            fd = (root(*[jnp.asarray(up.reshape(np.shape(base[arg]))) if j == arg else base[j] for j in range(3)])
                  - root(*[jnp.asarray(dn.reshape(np.shape(base[arg]))) if j == arg else base[j] for j in range(3)])) / (2 * h)
            assert abs(float(np.ravel(grad)[i]) - float(fd)) < 1e-8 * max(1.0, abs(float(fd)))
