import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import BSpline

import diffhull as dh
from diffhull._bspline import SpanPolynomials, averaged_knots, clamped_uniform_knots, span_basis


def _random_knots(rng, n_ctrl, degree):
    inner = np.sort(rng.uniform(0, 1, n_ctrl - degree - 1))
    return np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])


@pytest.mark.parametrize("degree", [1, 2, 3, 5])
def test_basis_matches_scipy_and_sums_to_one(degree):
    rng = np.random.default_rng(degree)
    n = degree + 6
    knots = _random_knots(rng, n, degree)
    t = np.concatenate([rng.uniform(0, 1, 50), [0.0, 1.0], knots[degree + 1 : -degree - 1]])
    for d in range(degree + 1):
        ours = np.asarray(dh.basis(knots, degree, t, d))
        ref = np.stack([BSpline(knots, np.eye(n)[i], degree)(t, nu=d) for i in range(n)], -1)
        scale = max(1.0, np.abs(ref).max())
        np.testing.assert_allclose(ours, ref, atol=1e-11 * scale, rtol=0)
    np.testing.assert_allclose(np.asarray(dh.basis(knots, degree, t)).sum(-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.asarray(dh.basis(knots, degree, t, 1)).sum(-1), 0.0, atol=1e-10)


@pytest.mark.parametrize("degree", [1, 2, 3, 5])
def test_span_basis_matches_scipy_values_slopes_and_knot_derivatives(degree):
    """The span-local basis (A2.2 on each span's own knots) equals SciPy's functions
    N_{s−p} … N_s and their slopes inside each span, its derivative with respect to the
    knots matches finite differences of SciPy's, and an empty span gives zeros."""
    rng = np.random.default_rng(10 + degree)
    n = degree + 6
    knots = _random_knots(rng, n, degree)
    span = np.repeat(np.arange(degree, n), 3)
    a, b = knots[span], knots[span + 1]
    t = a + (b - a) * np.tile([0.1, 0.5, 0.9], n - degree)
    vals, slopes = span_basis(jnp.asarray(knots), degree, span, jnp.asarray(t))
    cols = span[:, None] - degree + np.arange(degree + 1)

    def ref(k, nu):
        full = np.stack([BSpline(k, np.eye(n)[i], degree)(t, nu=nu) for i in range(n)], -1)
        return np.take_along_axis(full, cols, 1)

    np.testing.assert_allclose(np.asarray(vals), ref(knots, 0), atol=1e-13, rtol=0)
    np.testing.assert_allclose(np.asarray(slopes), ref(knots, 1), atol=1e-10 * np.abs(ref(knots, 1)).max(), rtol=0)
    jac = jax.jacfwd(lambda k: span_basis(k, degree, span, jnp.asarray(t))[0])(jnp.asarray(knots))
    for j in range(degree + 1, n):  # every interior knot
        h, shifted = 1e-5, []
        for step in (2, 1, -1, -2):
            k = knots.copy()
            k[j] += step * h
            shifted.append(ref(k, 0))
        fd = (-shifted[0] + 8 * shifted[1] - 8 * shifted[2] + shifted[3]) / (12 * h)
        np.testing.assert_allclose(np.asarray(jac[..., j]), fd, atol=1e-8 * max(1.0, np.abs(fd).max()), rtol=0)
    empty = np.array([0, 0, 0, 0.5, 0.5, 1, 1, 1.0])
    v, s = span_basis(jnp.asarray(empty), 2, np.array([3]), jnp.asarray([0.5]))
    assert np.all(np.asarray(v) == 0) and np.all(np.asarray(s) == 0)


def test_repeated_interior_knot_and_right_end():
    knots = np.array([0, 0, 0, 0, 0.5, 0.5, 1, 1, 1, 1.0])
    t = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    ref = np.stack([BSpline(knots, np.eye(6)[i], 3)(t) for i in range(6)], -1)
    np.testing.assert_allclose(np.asarray(dh.basis(knots, 3, t)), ref, atol=1e-14)


def test_surface_matches_scipy_tensor_product_and_derivatives():
    rng = np.random.default_rng(7)
    nu, nv, pu, pv = 6, 5, 3, 2
    ku, kv = _random_knots(rng, nu, pu), _random_knots(rng, nv, pv)
    cp = rng.normal(size=(nu, nv, 3))
    surf = dh.BSplineSurface(cp, ku, kv, pu, pv)
    u, v = rng.uniform(0, 1, 30), rng.uniform(0, 1, 30)
    for du, dv in [(0, 0), (1, 0), (0, 1), (1, 1), (2, 0)]:
        bu = np.stack([BSpline(ku, np.eye(nu)[i], pu)(u, nu=du) for i in range(nu)], -1)
        bv = np.stack([BSpline(kv, np.eye(nv)[j], pv)(v, nu=dv) for j in range(nv)], -1)
        ref = np.einsum("ni,nj,ijk->nk", bu, bv, cp)
        np.testing.assert_allclose(np.asarray(surf.evaluate(u, v, du, dv)), ref, atol=1e-10)
    # broadcasting: a grid from a column and a row
    grid = surf.evaluate(u[:4, None], v[None, :3])
    assert grid.shape == (4, 3, 3)
    np.testing.assert_allclose(np.asarray(grid[2, 1]), np.asarray(surf.evaluate(u[2], v[1])), atol=1e-15)


def test_surface_shape_errors_name_the_problem():
    with pytest.raises(ValueError, match="control_points must have shape"):
        dh.BSplineSurface(np.zeros((4, 4)), clamped_uniform_knots(4, 3), clamped_uniform_knots(4, 3), 3, 3)
    with pytest.raises(ValueError, match="knots_v must have"):
        dh.BSplineSurface(np.zeros((4, 4, 3)), clamped_uniform_knots(4, 3), clamped_uniform_knots(5, 3), 3, 3)


def test_averaged_knots_nurbs_book_example():
    # NURBS Book Ex. 9.1 style: parameters 0, 5/17, 9/17, 14/17, 1 with p = 3
    t = jnp.array([0.0, 5 / 17, 9 / 17, 14 / 17, 1.0])
    k = np.asarray(averaged_knots(t, 3))
    np.testing.assert_allclose(k, [0, 0, 0, 0, 28 / 51, 1, 1, 1, 1], atol=1e-15)


@pytest.mark.parametrize("static", [True, False])
def test_basis_derivatives_in_t_match_scipy_forward_reverse_and_second_order(static):
    """Static knots take the custom JVP (the next basis derivative), traced knots the
    recursion; both against SciPy's BSpline derivatives, by jvp, grad and jacfwd∘grad,
    at span interiors, a knot and the ends (the ends and knots use the span of A2.1)."""
    knots = np.array([0, 0, 0, 0, 0.25, 0.5, 0.5, 0.75, 1, 1, 1, 1.0])  # a double knot
    cp = np.random.default_rng(1).normal(size=8)
    ref = BSpline(knots, cp, 3)
    k = knots if static else jnp.asarray(knots)
    f = lambda t: dh.basis(k, 3, t) @ cp  # noqa: E731
    # each transform one compiled program (the points as arguments), not op by op
    grad, second = jax.jit(jax.grad(f)), jax.jit(jax.jacfwd(jax.grad(f)))
    tangent = jax.jit(lambda t: jax.jvp(f, (t,), (1.0,))[1])
    for t0 in (0.0, 0.13, 0.25, 0.61, 0.9, 1.0):
        side = 1.0 if t0 < 1 else -1.0  # SciPy's derivative from the same side as A2.1
        want1 = ref(t0 + side * 1e-15 if t0 in (0.0, 0.25, 1.0) else t0, nu=1)
        np.testing.assert_allclose(grad(t0), want1, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(tangent(t0), want1, rtol=1e-11, atol=1e-12)
        want2 = ref(t0 + side * 1e-15 if t0 in (0.0, 0.25, 1.0) else t0, nu=2)
        np.testing.assert_allclose(second(t0), want2, rtol=1e-9, atol=1e-9)
    t = jnp.linspace(0.05, 0.95, 7)
    np.testing.assert_allclose(jax.jit(jax.vmap(jax.grad(f)))(t), ref(np.asarray(t), nu=1), rtol=1e-11)


@pytest.mark.parametrize(
    "knots, degree",
    [
        (clamped_uniform_knots(9, 3), 3),
        (np.array([0, 0, 0, 0.2, 0.2, 0.5, 1, 1, 1.0]), 2),  # a double interior knot
        (clamped_uniform_knots(12, 5), 5),
    ],
)
def test_span_polynomials_match_scipy_curve_and_derivatives(knots, degree):
    """`SpanPolynomials.curve` (the fit's projection kernel) against SciPy's BSpline,
    value and first two derivatives, at knots, span interiors and both ends."""
    sp = SpanPolynomials(knots, degree)
    n = len(knots) - degree - 1
    cp = np.random.default_rng(3).normal(size=(n, 2))
    t = np.unique(np.concatenate([np.linspace(0, 1, 401), knots]))
    ref = BSpline(knots, cp, degree)
    got = sp.curve(jnp.asarray(cp), jnp.asarray(t), (0, 1, 2))
    for r in range(3):
        want = ref(t, nu=r) if r <= degree else np.zeros_like(got[r])
        scale = max(1.0, np.max(np.abs(want)))
        np.testing.assert_allclose(np.asarray(got[r]), want, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize(
    "knots, degree",
    [
        (clamped_uniform_knots(9, 3), 3),
        (np.array([0, 0, 0, 0.2, 0.2, 0.5, 1, 1, 1.0]), 2),  # a double interior knot: an empty span
    ],
)
def test_local_tables_are_each_spans_nonzero_functions(knots, degree):
    """`SpanPolynomials.local_tables` (the hydrostatics' cut span) against SciPy: on each
    non-empty span s, the polynomials in w = (u − u_s)/h are N_{s−p} … N_s; zeros on an
    empty span."""
    tables, inv_h = SpanPolynomials(knots, degree).local_tables()
    n = len(knots) - degree - 1
    assert tables.shape == (n - degree, degree + 1, degree + 1)
    for s in range(degree, n):
        if knots[s + 1] == knots[s]:
            assert not tables[s - degree].any() and inv_h[s - degree] == 0
            continue
        u = np.linspace(knots[s], knots[s + 1], 7)
        w = (u - knots[s]) * inv_h[s - degree]
        got = np.polynomial.polynomial.polyval(w, tables[s - degree].T)  # (p + 1, 7)
        want = [BSpline(knots, np.eye(n)[i], degree)(u) for i in range(s - degree, s + 1)]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


def test_surface_points_equals_evaluate_with_derivatives_and_ends():
    """The eager NumPy evaluator used by exports and plots against the jnp surface."""
    from diffhull._bspline import surface_points

    rng = np.random.default_rng(5)
    ku = np.array([0, 0, 0, 0, 0.4, 1, 1, 1, 1.0])
    kv = np.array([0, 0, 0, 0.3, 0.3, 0.7, 1, 1, 1.0])  # a double interior knot
    s = dh.BSplineSurface(rng.normal(size=(5, 6, 3)), ku, kv, 3, 2)
    u = np.concatenate([[0.0, 0.4, 1.0], rng.uniform(0, 1, 20)])
    v = np.concatenate([[0.0, 0.3, 1.0], rng.uniform(0, 1, 20)])
    for du, dv in [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1)]:
        got = surface_points(s, u[:, None], v[None, :], du, dv)  # the grid path
        want = np.asarray(s.evaluate(u[:, None], v[None, :], du, dv))
        assert got.shape == (23, 23, 3)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * max(1.0, np.abs(want).max()))
        paired = surface_points(s, u, v[::-1], du, dv)  # the pointwise path
        want = np.asarray(s.evaluate(u, v[::-1], du, dv))
        assert paired.shape == (23, 3)
        np.testing.assert_allclose(paired, want, rtol=0, atol=1e-11 * max(1.0, np.abs(want).max()))
        transposed = surface_points(s, v[None, :], u[:, None], du, dv)  # broadcast, not a grid
        want = np.asarray(s.evaluate(v[None, :], u[:, None], du, dv))
        np.testing.assert_allclose(transposed, want, rtol=0, atol=1e-11 * max(1.0, np.abs(want).max()))


def test_curve_points_and_eager_area_moment_match_scipy():
    """The NumPy curve evaluator and the NumPy path of `area_and_moment` (reports, plots)
    against SciPy's BSpline and adaptive quadrature; the jnp path gives the same."""
    from scipy.integrate import quad

    from diffhull._bspline import curve_points
    from diffhull._curves import area_and_moment
    from diffhull._sac import SAC_DEGREE, SAC_KNOTS

    cp = np.array([[0.0, 0.5], [12.0, 9.0], [40.0, 20.0], [70.0, 20.0], [95.0, 6.0], [100.0, 0.2]])
    knots = np.array([0, 0, 0, 0, 0.3, 0.6, 1, 1, 1, 1.0])
    ref = BSpline(knots, cp, 3)
    t = np.linspace(0, 1, 37)
    for d in (0, 1, 2):
        np.testing.assert_allclose(curve_points(knots, 3, cp, t, d), ref(t, nu=d), rtol=0, atol=1e-11)
    assert curve_points(knots, 3, cp, 0.3).shape == (2,)
    d1 = ref.derivative()
    area = quad(lambda s: ref(s)[1] * d1(s)[0], 0, 1, points=[0.3, 0.6], epsabs=1e-13)[0]
    moment = quad(lambda s: ref(s)[0] * ref(s)[1] * d1(s)[0], 0, 1, points=[0.3, 0.6], epsabs=1e-13)[0]
    for pts in (cp, jnp.asarray(cp)):
        a, m = area_and_moment(pts, knots, 3)
        np.testing.assert_allclose([float(a), float(m)], [area, moment], rtol=1e-12)
    assert isinstance(area_and_moment(cp, knots, 3)[0], np.floating)  # NumPy in, NumPy out
    sac = np.array([[0, 1.0], [20, 60], [50, 60], [80, 60], [100, 2.0]])
    a_np = area_and_moment(sac, SAC_KNOTS, SAC_DEGREE)
    a_j = area_and_moment(jnp.asarray(sac), SAC_KNOTS, SAC_DEGREE)
    np.testing.assert_allclose(np.array(a_np), np.array(a_j), rtol=1e-14)
