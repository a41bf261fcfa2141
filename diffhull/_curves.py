"""Shared kernels of the SAC and waterline stages: exact area integrals, realism, x -> t."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._bspline import _basis_numpy, basis
from ._params import DesignOptions
from ._roots import bracketed_newton

# 5-point Gauss–Legendre is exact for polynomials of degree ≤ 9 on each knot span;
# the moment integrand X·Y·X' of a cubic is of degree 8.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(5)


def span_quadrature(knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on every non-empty span of ``knots`` (static)."""
    breaks = np.unique(np.asarray(knots, dtype=float))
    a, b = breaks[:-1, None], breaks[1:, None]
    nodes = 0.5 * (b - a) * _GL_NODES[None] + 0.5 * (a + b)
    weights = 0.5 * (b - a) * _GL_WEIGHTS[None]
    return nodes.ravel(), weights.ravel()


def area_and_moment(
    control_points: Float[Array, "n 2"], knots: np.ndarray, degree: int
) -> tuple[Float[Array, ""], Float[Array, ""]]:
    """``∫ Y dX = ∫₀¹ Y X' dt`` (Eq. 6) and ``∫ X Y dX = ∫₀¹ X Y X' dt`` (Eq. 8), exactly.

    NumPy ``control_points`` are integrated in NumPy (reports and plots: no JAX dispatch)."""
    t, w = span_quadrature(knots)
    if isinstance(control_points, np.ndarray):
        xp, b0, b1 = np, *(_basis_numpy(knots, degree, t, r) for r in (0, 1))
    else:
        xp, b0, b1 = jnp, jnp.asarray(basis(knots, degree, t)), jnp.asarray(basis(knots, degree, t, 1))
    x, y = b0 @ control_points[:, 0], b0 @ control_points[:, 1]
    dx = b1 @ control_points[:, 0]
    return xp.sum(w * y * dx), xp.sum(w * x * y * dx)


def realism(control_points: Float[Array, "n 2"], length: Float[Array, ""]) -> Array:
    """True where a root is a ship shape (SPEC trap 2).

    The x control points increase strictly inside [0, L] and the ordinates are ≥ 0;
    by the convex-hull property the curve is then ≥ 0 and X(t) is monotone.
    """
    x, y = control_points[:, 0], control_points[:, 1]
    scale = jnp.maximum(length, 1.0)
    increasing = jnp.all(jnp.diff(x) > 1e-9 * scale)
    inside = jnp.all((x >= -1e-12 * scale) & (x <= length * (1 + 1e-12)))
    positive = jnp.all(y >= -1e-12 * jnp.maximum(jnp.max(jnp.abs(y)), 1.0))
    finite = jnp.all(jnp.isfinite(control_points))
    return increasing & inside & positive & finite


def param_at_x(
    control_points: Float[Array, "n 2"],
    knots: np.ndarray,
    degree: int,
    x: Float[Array, "..."],
    iterations: int = 40,
) -> Float[Array, "..."]:
    """Solve ``X(t) = x`` on a curve whose X(t) increases from X(0) to X(1).

    Safeguarded Newton (a bisection step whenever Newton leaves the bracket) for a bounded
    number of iterations (`bracketed_newton`), so it never hangs; then one Newton step from
    the converged, gradient-stopped root, which gives the exact implicit-function derivative
    ``dt = -(∂X/∂θ dθ - dx) / X'(t)``.
    """
    cx = control_points[:, 0]
    x0, x1 = cx[0], cx[-1]
    xs = jax.lax.stop_gradient(jnp.clip(x, x0, x1))
    cxs = jax.lax.stop_gradient(cx)

    def xt(t, c):
        return basis(knots, degree, t) @ c

    def dxt(t, c):
        return basis(knots, degree, t, 1) @ c

    t0 = jnp.clip((xs - x0) / (x1 - x0), 0.0, 1.0)
    t = bracketed_newton(lambda t: (xt(t, cxs) - xs, dxt(t, cxs)), t0, iterations)
    # the ends exactly: near t = 1, X(1 − ulp) can round to X(1), a root that is not t = 1
    t = jnp.where(xs >= cxs[-1], 1.0, jnp.where(xs <= cxs[0], 0.0, jnp.clip(t, 0.0, 1.0)))
    t = jax.lax.stop_gradient(t)
    d = dxt(t, control_points[:, 0])
    # exact at the end points: keep t there, still differentiable in x through d
    return t - (xt(t, control_points[:, 0]) - jnp.clip(x, x0, x1)) / d


def ordinate_at_x(curve, x: Float[Array, "..."]) -> Float[Array, "..."]:
    """The ordinate (area or half-breadth) of a solved SAC or waterline at abscissa ``x``."""
    return curve.evaluate(param_at_x(curve.control_points, curve.knots, curve.degree, x))[..., 1]


def solve_root(residual, y0: Float[Array, " 2"], args, options: DesignOptions):
    """Newton on a non-dimensional 2×2 system, bounded steps, ``throw=False``.

    Gradients of the root come from ``optimistix``'s default ``ImplicitAdjoint``
    (implicit function theorem), not from the iterations. Returns the root, its
    residual, a convergence flag (every residual below 1e-9, whatever Newton's step
    test said) and the condition number of the Jacobian there.
    """
    import optimistix as optx  # imported when traced: a process running exported programs needs none

    solver = optx.Newton(rtol=options.solver_rtol, atol=options.solver_atol)
    sol = optx.root_find(residual, solver, y0, args=args, max_steps=options.max_steps, throw=False)
    y = sol.value
    r = residual(y, args)
    jac = jax.lax.stop_gradient(jax.jacfwd(residual)(y, args))
    s = jnp.linalg.svd(jac, compute_uv=False)
    cond = s[0] / jnp.where(s[-1] > 0, s[-1], jnp.inf)
    # converged = the constraints hold; Newton's own step test (rtol = atol = 1e-13) can
    # stall one ulp-scale step short near a fold (κ ≈ 500–700) with |r| ≈ 1e-16
    converged = jnp.all(jnp.isfinite(y)) & jnp.all(jnp.abs(r) < 1e-9)
    return y, r, converged, cond


def solve_realistic(residual, control_points, starts: Float[Array, "k 2"], args, length, options):
    """Solve from every start at once (vmapped), keep the realistic converged roots and
    pick the one nearest the first (the paper's) start; then polish it once more.

    The multi-start runs on gradient-stopped inputs, so derivatives flow only through
    the final solve from the chosen root, by the implicit function theorem.
    Returns ``(root, residual, converged, realistic, condition)``.
    """
    args_s = jax.lax.stop_gradient(args)

    def one(y0):
        y, _, conv, _ = solve_root(residual, y0, args_s, options)
        return y, conv & realism(control_points(y, args_s), length)

    roots, good = jax.vmap(one)(jax.lax.stop_gradient(starts))
    dist = jnp.sum(((roots - starts[0]) / length) ** 2, axis=-1)
    idx = jnp.argmin(jnp.where(good, dist, jnp.inf))
    chosen = jnp.where(jnp.any(good), roots[idx], starts[0])
    y, r, conv, cond = solve_root(residual, jax.lax.stop_gradient(chosen), args, options)
    return y, r, conv, realism(control_points(y, args), length), cond
