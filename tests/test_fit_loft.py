import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.optimize import minimize_scalar

import diffhull as dh
from diffhull._fit import fit_stations


def _curves(h):
    fits = h.fits
    k = np.asarray(fits.knots)
    return [BSpline(k, np.asarray(fits.control_points[i]), fits.degree) for i in range(fits.control_points.shape[0])]


def _jvp_and_vjp(f):
    """``(x, v, c) -> (f(x), J v, Jᵀc)`` for a function of the tuple ``x``, compiled as one
    program (its values f(x) serve the central differences): one compilation instead of one
    each for f, its jvp and its vjp (or, eager, one for every primitive)."""

    def both(x, v, c):
        y, jv = jax.jvp(f, x, v)
        return y, jv, jax.vjp(f, *x)[1](c)

    return jax.jit(both)


def test_fit_interpolates_ends_and_imposes_end_tangents(preset_hull):
    h = preset_hull
    st = h.stations
    for i, c in enumerate(_curves(h)):
        pts = np.asarray(st.points[i])
        x = float(st.x[i])
        np.testing.assert_allclose(c(0.0), [x, *pts[0]], atol=1e-12)
        np.testing.assert_allclose(c(1.0), [x, *pts[-1]], atol=1e-12)
        ends = [(0.0, st.tangent_keel[i])]
        if not bool(st.degenerate[i]):  # a stem with a zero-breadth deck is a straight segment
            ends.append((1.0, st.tangent_deck[i]))
        for t, d in ends:
            der = c.derivative()(t)[1:]
            assert np.dot(der, np.asarray(d)) > 0
            np.testing.assert_allclose(der / np.linalg.norm(der), np.asarray(d), atol=1e-10)
            assert abs(c.derivative()(t)[0]) < 1e-12  # stations stay planar


def test_reported_distances_match_brute_force(preset_hull):
    """Dense search then Brent polishing on scipy's B-spline: the true point-to-curve distance."""
    h = preset_hull
    u = np.linspace(0, 1, 4001)
    for i, c in enumerate(_curves(h)):
        dense = c(u)[:, 1:]
        pts = np.asarray(h.stations.points[i])
        near = np.argmin(np.linalg.norm(pts[:, None, :] - dense[None], axis=-1), axis=1)
        true = []
        for q, k in zip(pts, near):
            lo, hi = u[max(k - 1, 0)], u[min(k + 1, u.size - 1)]
            r = minimize_scalar(lambda t: np.sum((c(t)[1:] - q) ** 2), bounds=(lo, hi),
                                method="bounded", options={"xatol": 1e-14})
            true.append(min(np.sqrt(r.fun), np.linalg.norm(dense[k] - q)))
        np.testing.assert_allclose(np.asarray(h.fits.distances[i]), true, atol=1e-8)


def test_presets_fit_within_two_millimetres(preset_hull):
    h = preset_hull
    assert h.fits.control_points.shape[1] <= 9
    assert float(np.max(np.asarray(h.fits.max_distance))) <= 0.002
    assert np.all(np.asarray(h.fits.distances) <= 0.002)


def test_loft_reproduces_every_station(preset_hull):
    h = preset_hull
    u = np.linspace(0, 1, 57)
    for i, c in enumerate(_curves(h)):
        s = np.asarray(h.surface.evaluate(u, float(h.station_v[i])))
        np.testing.assert_allclose(s, c(u), atol=1e-10)
    assert h.surface.control_points.shape == (h.fits.control_points.shape[1], h.stations.x.shape[0], 3)


def test_choose_n_ctrl_finds_the_smallest():
    """At 5 stations and a 2 cm tolerance the search stops after two design programs
    (n_ctrl 4 and 5; every n_ctrl is a compilation): the n it returns meets the tolerance,
    n - 1 does not, and a search that ends before n raises FitError (the same programs).
    The presets at 2 mm and 21 stations are the --slow test below."""
    p = dh.presets.sailing_ship()
    opts = dh.DesignOptions(n_stations=5, tolerance=0.02)
    n = dh.choose_n_ctrl(p, opts, max_ctrl=9)
    assert n > 4, "the tolerance must need more than the fewest control points for n - 1 to be tested"
    ok = dh.design(p, dataclasses.replace(opts, n_ctrl=n), throw=False)
    assert int(ok.status) == dh.STATUS.successful
    assert float(jnp.max(ok.fits.max_distance)) <= opts.tolerance
    worse = dh.design(p, dataclasses.replace(opts, n_ctrl=n - 1), throw=False)
    assert int(worse.status) == dh.STATUS.fit_tolerance
    assert float(jnp.max(worse.fits.max_distance)) > opts.tolerance
    with pytest.raises(dh.FitError, match="tolerance"):
        dh.choose_n_ctrl(p, opts, max_ctrl=n - 1)


@pytest.mark.slow
def test_choose_n_ctrl_finds_the_smallest_at_2mm(sailing_hull):
    """The sailing ship at the default 21 stations and 2 mm: a design program for each n_ctrl
    from 4 up (about 60 s)."""
    p = dh.presets.sailing_ship()
    n = dh.choose_n_ctrl(p, dh.DesignOptions(tolerance=0.002), max_ctrl=9)
    ok = dh.design(p, dh.DesignOptions(n_ctrl=n), throw=False)
    assert int(ok.status) == dh.STATUS.successful
    if n > 4:
        worse = dh.design(p, dh.DesignOptions(n_ctrl=n - 1), throw=False)
        assert int(worse.status) == dh.STATUS.fit_tolerance
    with pytest.raises(dh.FitError, match="tolerance"):
        dh.choose_n_ctrl(p, dh.DesignOptions(tolerance=1e-7), max_ctrl=5)


@pytest.mark.parametrize("n_ctrl", [6, 9, 16])
def test_constrained_lsq_matches_full_system_lstsq(n_ctrl):
    """The Gram/Schur solve against NumPy's SVD least squares of the full constrained
    system (x and y stacked, unknowns α, γ and the interior points), basis from SciPy."""
    from diffhull._bspline import SpanPolynomials, clamped_uniform_knots
    from diffhull._fit import _constrained_lsq

    rng = np.random.default_rng(n_ctrl)
    knots = clamped_uniform_knots(n_ctrl, 3)
    t = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 58)]))
    pts = np.stack([np.cos(3 * t), t**2], -1) + 0.01 * rng.normal(size=(60, 2))
    d0, d1 = np.array([0.3, 1.0]), np.array([1.0, -0.2])
    a = BSpline(knots, np.eye(n_ctrl), 3)(t)
    q0, qn = pts[0], pts[-1]
    base = (a[:, :2].sum(1)[:, None] * q0) + (a[:, -2:].sum(1)[:, None] * qn)
    n_in = n_ctrl - 4
    m = np.zeros((120, 2 + 2 * n_in))
    m[:, 0] = (a[:, 1][:, None] * d0).T.ravel()  # rows: all x, then all y
    m[:, 1] = (-a[:, -2][:, None] * d1).T.ravel()
    m[:60, 2 : 2 + n_in] = a[:, 2:-2]
    m[60:, 2 + n_in :] = a[:, 2:-2]
    u = np.linalg.lstsq(m, (pts - base).T.ravel(), rcond=None)[0]
    want = np.concatenate(
        [[q0, q0 + u[0] * d0], np.stack([u[2 : 2 + n_in], u[2 + n_in :]], -1), [qn - u[1] * d1, qn]]
    )
    got = _constrained_lsq(jnp.asarray(t), jnp.asarray(pts), jnp.asarray(d0), jnp.asarray(d1),
                           SpanPolynomials(knots, 3))
    np.testing.assert_allclose(np.asarray(got), want, rtol=0, atol=1e-11)


def _lsq_case(seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 58)]))
    pts = np.stack([np.cos(3 * t), t**2], -1) + 0.01 * rng.normal(size=(60, 2))
    return [jnp.asarray(x) for x in (t, pts, [0.3, 1.0], [1.0, -0.2])]


@pytest.mark.parametrize("n_ctrl", [6, 9])
def test_constrained_lsq_derivative_matches_finite_differences(n_ctrl):
    """The least squares' own JVP (optimality conditions, `_fit._lsq`) against central
    differences of its values, in a random direction of (t, samples, d0, d1) at once; its
    transpose (reverse mode) against the JVP: ⟨c, J v⟩ = ⟨Jᵀc, v⟩."""
    from diffhull._bspline import SpanPolynomials, clamped_uniform_knots
    from diffhull._fit import _constrained_lsq

    spline = SpanPolynomials(clamped_uniform_knots(n_ctrl, 3), 3)
    x = _lsq_case()
    rng = np.random.default_rng(1)
    v = [jnp.asarray(rng.normal(size=a.shape)) for a in x]
    v[0] = v[0].at[jnp.array([0, -1])].set(0.0) * 1e-3  # t: interior only, keep the order

    def f(*a):
        return _constrained_lsq(*a, spline)

    c = jnp.asarray(rng.normal(size=jax.eval_shape(f, *x).shape))
    both = _jvp_and_vjp(f)
    h = 1e-5
    fd = (both(tuple(a + h * d for a, d in zip(x, v)), tuple(v), c)[0]
          - both(tuple(a - h * d for a, d in zip(x, v)), tuple(v), c)[0]) / (2 * h)
    y, jv, jt = both(tuple(x), tuple(v), c)
    scale = float(jnp.max(jnp.abs(fd)))
    assert scale > 1e-3
    np.testing.assert_allclose(np.asarray(jv), np.asarray(fd), rtol=0, atol=1e-7 * scale)
    lhs, rhs = float(jnp.sum(c * jv)), sum(float(jnp.sum(a * b)) for a, b in zip(jt, v))
    assert abs(lhs - rhs) <= 1e-12 * abs(lhs)


def test_constrained_lsq_forward_mode_on_a_large_batch_completes():
    """Forward-mode AD through ``cho_factor`` hung XLA:CPU (jax 0.10.2: idle CPU, the
    result never ready) with 2100 stations in a batch (100 sailing ships): four of four
    runs of this script (ten calls each) and both ``jvp`` runs of 100 full designs tried.
    The least squares' own JVP avoids it: ten of ten runs finished. In a subprocess with
    a timeout, so a hang fails the test."""
    script = """
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_enable_x64", True)
from diffhull._bspline import SpanPolynomials, clamped_uniform_knots
from diffhull._fit import _constrained_lsq
rng = np.random.default_rng(0)
t = np.sort(np.concatenate([np.zeros((2100, 1)), np.ones((2100, 1)), rng.uniform(0, 1, (2100, 58))], 1), 1)
pts = np.stack([np.cos(3 * t), t**2], -1) + 0.01 * rng.normal(size=t.shape + (2,))
d0, d1 = np.tile([0.3, 1.0], (2100, 1)), np.tile([1.0, -0.2], (2100, 1))
x = [jnp.asarray(a) for a in (t, pts, d0, d1)]
dt = 1e-3 * rng.normal(size=t.shape)
dt[:, [0, -1]] = 0.0
v = [jnp.asarray(dt), jnp.ones_like(x[1]), jnp.ones_like(x[2]), jnp.ones_like(x[3])]
sp = SpanPolynomials(clamped_uniform_knots(9, 3), 3)
f = jax.vmap(lambda *a: _constrained_lsq(*a, sp))
jvp = jax.jit(lambda x, v: jax.jvp(f, x, v)[1])
for _ in range(10):  # intermittent: one call hung in one run of three, ten in four of four
    jv = jax.block_until_ready(jvp(tuple(x), tuple(v)))
one = jax.jvp(lambda *a: _constrained_lsq(*a, sp), tuple(a[7] for a in x), tuple(a[7] for a in v))[1]
print(float(jnp.max(jnp.abs(jv[7] - one))))
"""
    import subprocess
    import sys

    try:
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    except subprocess.TimeoutExpired:
        pytest.fail("forward-mode AD of the least squares on 2100 stations hung (300 s)")
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout.split()[-1]) < 1e-12


def test_constrained_lsq_without_samples_under_a_basis_function_is_nan():
    """Rank deficiency shows as NaN control points (then the station fails its check)."""
    from diffhull._bspline import SpanPolynomials, clamped_uniform_knots
    from diffhull._fit import _constrained_lsq

    t = jnp.concatenate([jnp.linspace(0, 0.3, 59), jnp.ones(1)])
    pts = jnp.stack([jnp.sin(t), t], -1)
    got = _constrained_lsq(t, pts, jnp.array([0.0, 1.0]), jnp.array([1.0, 0.0]),
                           SpanPolynomials(clamped_uniform_knots(9, 3), 3))
    assert bool(jnp.all(jnp.isnan(got[1:-1]))) and bool(jnp.all(jnp.isfinite(got[jnp.array([0, -1])])))


def test_foot_point_derivative_matches_finite_differences_of_converged_projection():
    """The implicit derivative of the foot points (`_fit._foot_points`), forward and reverse,
    against central differences of a projection run to convergence (40 Newton steps), w.r.t.
    the control points and the samples; the held ends have zero derivative, and the start
    parameters none."""
    from diffhull._bspline import SpanPolynomials, clamped_uniform_knots
    from diffhull._fit import _project

    sp = SpanPolynomials(clamped_uniform_knots(7, 3), 3)
    s = np.linspace(0, 1, 7)
    ctrl = np.stack([np.sin(2 * s) + 0.1 * s**2, 1.5 * s - 0.2 * np.cos(3 * s)], -1)
    t_true = np.linspace(0, 1, 25) ** 1.2
    curve = np.asarray(sp.curve(jnp.asarray(ctrl), jnp.asarray(t_true))[0])
    normal = np.stack([-np.gradient(curve[:, 1]), np.gradient(curve[:, 0])], -1)
    rng = np.random.default_rng(0)
    pts = curve + 0.01 * rng.standard_normal((25, 1)) * normal / np.linalg.norm(normal, axis=-1, keepdims=True)
    t0 = np.clip(t_true + 0.002 * rng.standard_normal(25), 0, 1)

    def proj(c, q, steps=40):
        return _project(jnp.asarray(t0), q, c, sp, steps)

    # 3 steps (the default) from the same start: converged, so the same derivative; the
    # derivatives compiled whole (eager, every primitive of their rules compiles on its own;
    # the 40-step projection stays eager, its steps reuse its primitives' programs)
    fwd3 = jax.jit(lambda c, q, dc, dq: jax.jvp(lambda c, q: proj(c, q, 3), (c, q), (dc, dq)))
    rev3 = jax.jit(lambda c, q, w: jax.grad(lambda c, q: jnp.dot(w, proj(c, q, 3)), argnums=(0, 1))(c, q))
    base = np.asarray(proj(jnp.asarray(ctrl), jnp.asarray(pts)))
    for _ in range(2):
        dc, dq = rng.standard_normal(ctrl.shape), rng.standard_normal(pts.shape)
        h = 1e-6
        fd = (np.asarray(proj(jnp.asarray(ctrl + h * dc), jnp.asarray(pts + h * dq)))
              - np.asarray(proj(jnp.asarray(ctrl - h * dc), jnp.asarray(pts - h * dq)))) / (2 * h)
        three, fwd = fwd3(jnp.asarray(ctrl), jnp.asarray(pts), jnp.asarray(dc), jnp.asarray(dq))
        np.testing.assert_allclose(np.asarray(fwd), fd, rtol=0, atol=1e-7 * np.max(np.abs(fd)))
        assert fwd[0] == 0 and fwd[-1] == 0 and np.all(np.abs(fd[1:-1]) > 0)
        w = rng.standard_normal(25)
        gc, gq = rev3(jnp.asarray(ctrl), jnp.asarray(pts), jnp.asarray(w))
        np.testing.assert_allclose(float(jnp.sum(gc * dc) + jnp.sum(gq * dq)), np.dot(w, fd), rtol=1e-7)
    assert np.max(np.abs(np.asarray(three) - base)) < 1e-13
    # no influence of the start parameters
    gt = jax.jit(jax.grad(lambda t: jnp.sum(_project(t, jnp.asarray(pts), jnp.asarray(ctrl), sp, 3))))(
        jnp.asarray(t0))
    assert np.all(np.asarray(gt) == 0)


def _station_case(seed=0, m=40):
    """A noisy sampled curve with imposed end tangents, like a station's samples."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0, 1, m)
    pts = np.stack([1.2 * np.sin(2.2 * u) + 0.1 * u, 1.5 * u**1.5 - 0.3 * u], -1)
    pts[1:-1] += 0.004 * rng.standard_normal((m - 2, 2))
    d0 = np.array([np.cos(0.3), np.sin(0.3)])
    d1 = np.array([np.cos(-0.4), np.sin(-0.4)])
    return [jnp.asarray(x) for x in (pts, d0, d1)]


def _fit_one(pts, d0, d1, options):
    from diffhull._bspline import SpanPolynomials, clamped_uniform_knots
    from diffhull._fit import fit_station

    sp = SpanPolynomials(clamped_uniform_knots(options.n_ctrl, options.fit_degree), options.fit_degree)
    return fit_station(pts, d0, d1, jnp.asarray(False), sp, options)


def test_anchored_fit_is_the_minimiser_scipy_finds():
    """The fitted control points minimise E(P, t) = Σ|C(t_k) − Q_k|² + (w·L)² Σ(t_k − s_k)²:
    SciPy's Levenberg–Marquardt (MINPACK) on the joint unknowns, with SciPy's B-splines and
    its own finite-difference Jacobian, from the centripetal start, lands on the same curve;
    and at ours the gradient of E (SciPy B-spline derivatives) vanishes."""
    from scipy.optimize import least_squares

    from diffhull._bspline import SpanPolynomials
    from diffhull._fit import _Anchored, _anchored_fits, centripetal

    opts = dh.DesignOptions(n_ctrl=8)
    pts, d0, d1 = _station_case()
    # compiled whole, as inside the design (eager, each primitive compiles on its own)
    ctrl, _, _, converged, iterations = jax.jit(_fit_one, static_argnums=3)(pts, d0, d1, opts)
    assert bool(converged) and 2 <= int(iterations) <= opts.fit_iterations
    p, q0, qn, a0, a1 = (np.asarray(x) for x in (pts, pts[0], pts[-1], d0, d1))
    m, n = p.shape[0], opts.n_ctrl
    knots = np.concatenate([np.zeros(3), np.linspace(0, 1, n - 2), np.ones(3)])
    s = np.asarray(centripetal(pts))
    mu = (opts.fit_anchor * np.sum(np.linalg.norm(np.diff(p, axis=0), axis=-1))) ** 2

    def unpack(x):
        c = np.concatenate([[q0, q0 + x[0] * a0], x[2 : 2 * n - 6].reshape(-1, 2), [qn - x[1] * a1, qn]])
        return c, np.concatenate([[0.0], x[2 * n - 6 :], [1.0]])

    def residual(x):
        c, t = unpack(x)
        return np.concatenate([(BSpline(knots, c, 3)(t) - p).ravel(), np.sqrt(mu) * (t[1:-1] - s[1:-1])])

    c0 = np.asarray(ctrl)
    alpha, gamma = (c0[1] - q0) @ a0, (qn - c0[-2]) @ a1
    start = np.concatenate([[0.3, 0.3], np.linspace(q0, qn, n)[2:-2].ravel(), s[1:-1]])
    sol = least_squares(residual, start, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(unpack(sol.x)[0], c0, rtol=0, atol=1e-6)
    # gradient of E at our (z, t): E's derivatives by SciPy's B-spline (and derivative) evaluation
    data = _Anchored(*(jnp.asarray(a)[None] for a in (pts, d0, d1, s, mu, 1.0)))  # a batch of one station
    _, (t_ours,), _ = jax.jit(lambda d: _anchored_fits(SpanPolynomials(knots, 3), opts.fit_iterations,
                                                       opts.projection_steps, d))(data)
    x = np.concatenate([[alpha, gamma], c0[2:-2].ravel(), np.asarray(t_ours)[1:-1]])
    c, t = unpack(x)
    r = BSpline(knots, c, 3)(t) - p
    g_t = np.sum(BSpline(knots, c, 3).derivative()(t) * r, -1)[1:-1] + mu * (t - s)[1:-1]
    basis_rows = BSpline(knots, np.eye(n), 3)(t)  # (m, n)
    g_p = basis_rows.T @ r  # ∂(½E)/∂P
    g_z = np.concatenate([[g_p[1] @ a0, -g_p[-2] @ a1], g_p[2:-2].ravel()])
    assert np.max(np.abs(g_t)) < 1e-12 and np.max(np.abs(g_z)) < 1e-12
    assert sol.cost * 2 >= np.sum(residual(x) ** 2) * (1 - 1e-12)  # none lower than ours


@pytest.mark.parametrize("n_ctrl", [6, 9])
def test_anchored_fit_derivative_matches_finite_differences(n_ctrl):
    """The fit's derivative (implicit function theorem at the minimiser, `_fit._anchored_fits`,
    then the foot points' implicit derivative) against central differences of converged fits,
    in a random direction of (samples, d0, d1) at once, for the control points and the
    distances; the reverse mode against the forward: ⟨c, J v⟩ = ⟨Jᵀc, v⟩."""
    opts = dh.DesignOptions(n_ctrl=n_ctrl)
    x = _station_case(1)
    rng = np.random.default_rng(2)
    v = [jnp.asarray(rng.standard_normal(a.shape)) for a in x]

    def f(*a):
        ctrl, _, dist, *_ = _fit_one(*a, opts)
        return ctrl, dist

    c = tuple(jnp.asarray(rng.standard_normal(a.shape)) for a in jax.eval_shape(f, *x))
    both = _jvp_and_vjp(f)
    h = 1e-6
    plus = both(tuple(a + h * d for a, d in zip(x, v)), tuple(v), c)[0]
    minus = both(tuple(a - h * d for a, d in zip(x, v)), tuple(v), c)[0]
    y, jv, jt = both(tuple(x), tuple(v), c)
    for got, hi, lo in zip(jv, plus, minus):
        fd = (np.asarray(hi) - np.asarray(lo)) / (2 * h)
        scale = np.max(np.abs(fd))
        assert scale > 1e-4
        np.testing.assert_allclose(np.asarray(got), fd, rtol=0, atol=1e-6 * scale)
    lhs = sum(float(jnp.sum(a * b)) for a, b in zip(c, jv))
    rhs = sum(float(jnp.sum(a * b)) for a, b in zip(jt, v))
    assert abs(lhs - rhs) <= 1e-11 * abs(lhs)


_fit_stations = jax.jit(fit_stations, static_argnums=1)
"""`fit_stations` compiled whole, as inside the design (eager, each primitive compiles on its
own); both presets' stations have the same shapes: one program per options."""


def test_fit_is_well_defined_and_reports_non_convergence(preset_hull):
    """Every preset station converges within the default bound, and four times the bound
    changes no control point by 1 µm; a bound too small to converge is reported
    (`converged`, then `within_tolerance` fails and the design's status says so)."""
    st, o = preset_hull.stations, dh.DesignOptions()
    four = _fit_stations(st, dh.DesignOptions(fit_iterations=4 * o.fit_iterations))
    fits = preset_hull.fits
    assert bool(jnp.all(fits.converged)) and int(jnp.max(fits.iterations)) <= o.fit_iterations
    assert float(jnp.max(jnp.abs(four.control_points - fits.control_points))) < 1e-6
    short = _fit_stations(st, dh.DesignOptions(fit_iterations=1))
    curved = ~np.asarray(st.straight)
    assert not np.any(np.asarray(short.converged)[curved])
    assert not np.any(np.asarray(short.within_tolerance)[curved])
    assert np.all(np.asarray(short.iterations) <= 1)


def test_hydrostatics_derivative_wrt_station_samples_matches_finite_differences(sailing_hull):
    """Hydrostatics of the lofted fits as a function of every station's samples: the JVP
    (through the fit's implicit derivative and the foot points') and the reverse mode
    against central differences in a random direction (ends included)."""
    import equinox as eqx

    from diffhull._loft import loft

    h, o = sailing_hull, dh.DesignOptions()
    st = h.stations

    def f(points):
        fits = fit_stations(eqx.tree_at(lambda s: s.points, st, points), o)
        hy = dh.hydrostatics(loft(fits, o.loft_degree)[0], h.params.draught)
        return jnp.stack([hy.displacement, hy.lcb, hy.vcb, hy.awp, hy.lcf, hy.wetted_area, hy.kmt])

    x = st.points
    v = jnp.asarray(np.random.default_rng(4).standard_normal(x.shape)) * 0.01
    both = _jvp_and_vjp(f)
    step = 1e-5
    ones = jnp.ones(7)
    fd = (np.asarray(both((x + step * v,), (v,), ones)[0])
          - np.asarray(both((x - step * v,), (v,), ones)[0])) / (2 * step)
    y, jv, _ = both((x,), (v,), ones)
    scale = np.abs(np.asarray(y)) + 1e-3
    size = np.max(np.abs(fd / scale))
    assert size > 1e-4
    np.testing.assert_allclose(np.asarray(jv) / scale, fd / scale, rtol=0, atol=1e-6 * size)
    c = jnp.asarray(np.random.default_rng(5).standard_normal(y.shape)) / scale
    (g,) = both((x,), (v,), c)[2]
    assert abs(float(jnp.sum(g * v)) - float(jnp.sum(c * jv))) <= 1e-10 * float(jnp.sum(jnp.abs(c * jv)))
