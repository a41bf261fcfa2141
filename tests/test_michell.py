"""Michell wave resistance: an independent Wigley quadrature, published coefficients,
derivatives, vmap/jit behaviour, errors, and a designed hull."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

import diffhull as dh
import diffhull.resistance._michell as michell_module
from test_hydrostatics import B, L, T, wigley_patch

G, RHO = 9.80665, 1025.0
michell = dh.resistance.michell


def speed(fn, length=L):
    return np.asarray(fn) * math.sqrt(G * length)


_high_curve = jax.jit(
    lambda surface, speeds, draught: dh.resistance.michell_curve(surface, speeds, draught=draught, accuracy="high"),
    compiler_options={"xla_backend_optimization_level": 2})


def high_resistance(surface, speeds, draught=None) -> np.ndarray:
    """R_w by `michell_curve` with ``accuracy="high"``, the reference quadrature of the tests
    below, compiled at XLA's usual optimisation level rather than at the suite's level 0
    (tests/conftest.py): its many nodes run about 3× faster so, and the patrol boat's nine
    speeds take 6–8 s to compile and run instead of 12 s."""
    return np.asarray(_high_curve(surface, jnp.asarray(speeds), draught).resistance)


# ---------------------------------------------------------------------------------------
# Independent reference: Y = (B/2)(1 − ξ²)(1 − ζ²/T²), ξ = 2x/L − 1, ζ ∈ [−T, 0].
# P + iQ = ∬ Y_x e^{k₀λ²ζ + ik₀λx} dx dζ factorises into closed forms:
#   x: ∫₀ᴸ −(2B/L) ξ e^{iqx} dx = −2iB e^{iqL/2} j₁(b),  b = qL/2, q = k₀λ,
#      j₁(b) = (sin b − b cos b)/b²;
#   ζ: ∫₋ᵀ⁰ (1 − ζ²/T²) e^{κζ} dζ = T·Z(κT),  Z(a) = ∫₋₁⁰ (1 − s²) e^{as} ds,  κ = k₀λ²,
# so |P + iQ|² = (2BT Z(a) j₁(b))². The λ integral is done by scipy.integrate.quad:
# λ = cosh s on [1, c] (no endpoint singularity), and on [c, ∞) the integrand split into
# F₀ + F₁ cos(k₀Lλ) + F₂ sin(k₀Lλ) with smooth F's, the oscillatory parts by QUADPACK's
# Fourier-integral rule (QAWF). Nothing here is shared with the implementation (no
# t-substitution, no Filon panels, no depth grading, no tail model).
# ---------------------------------------------------------------------------------------


def _z_int(a, t=1.0):
    if a < 1.0:  # Σ (−a)^k/k! · 2/((k+1)(k+3)): no cancellation at small a
        return sum((-a) ** k / math.factorial(k) * 2 / ((k + 1) * (k + 3)) for k in range(25))
    return 1 / a + 2 * (math.expm1(-a) + a * math.exp(-a)) / a**3


def wigley_rw_scipy(u, length=L, beam=B, draft=T, rho=RHO):
    k0 = G / u**2
    c = 3.0 * (1 + 4 / (k0 * length))

    def amp2(lam):
        a, b = k0 * lam**2 * draft, k0 * lam * length / 2
        return (2 * beam * draft * _z_int(a) * (math.sin(b) - b * math.cos(b)) / b**2) ** 2

    near, _ = quad(lambda s: amp2(math.cosh(s)) * math.cosh(s) ** 2, 0, math.acosh(c),
                   limit=1000, epsabs=0, epsrel=1e-12)

    def part(lam, i):  # j₁² = [(1 + b²)/2 + (b² − 1)/2 cos 2b − b sin 2b]/b⁴
        a, b = k0 * lam**2 * draft, k0 * lam * length / 2
        w = (2 * beam * draft * _z_int(a)) ** 2 / b**4 * lam**2 / math.sqrt(lam**2 - 1)
        return w * ((1 + b * b) / 2, (b * b - 1) / 2, -b)[i]

    tol = 1e-14 * near
    far = quad(part, c, np.inf, args=(0,), epsabs=tol, epsrel=1e-12, limit=200)[0]
    far += quad(part, c, np.inf, args=(1,), weight="cos", wvar=k0 * length, epsabs=tol)[0]
    far += quad(part, c, np.inf, args=(2,), weight="sin", wvar=k0 * length, epsabs=tol)[0]
    return 4 * rho * G**2 / (math.pi * u**2) * (near + far)


@pytest.fixture(scope="module")
def wigley():
    return wigley_patch()


def _batched(surface, draught, **kw):
    return jax.jit(jax.vmap(lambda u: michell(surface, u, draught=draught, **kw)))


@pytest.fixture(scope="module")
def wigley_scipy():
    fns = np.array([0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.8, 1.0])
    return fns, np.array([wigley_rw_scipy(speed(fn)) for fn in fns])


def test_wigley_matches_independent_closed_form_quadrature(wigley, wigley_scipy):
    fns, ref = wigley_scipy
    rel = high_resistance(wigley, speed(fns), T) / ref - 1
    # measured max |rel| 7.7e-9 (Fn 0.1-2.0); the residual is the lambda tail model
    assert np.max(np.abs(rel)) < 2e-8, dict(zip(fns, rel))


def test_wigley_default_accuracy_against_independent_quadrature(wigley, wigley_scipy):
    fns, ref = wigley_scipy
    ours = np.array([float(michell(wigley, u, draught=T)) for u in speed(fns)])
    rel = ours / ref - 1
    # measured max |rel| 8e-7 (Fn 0.15-1.0); the docstring promises 1e-4
    assert np.max(np.abs(rel)) < 5e-6, dict(zip(fns, rel))


def test_default_within_1e_5_of_high_on_the_wigley_curve(wigley):
    """The default quadrature's accuracy on the 21-speed Wigley curve of benchmarks/."""
    fns = np.linspace(0.2, 1.0, 21)
    high = high_resistance(wigley, speed(fns), T)
    default = dh.resistance.michell_curve(wigley, speed(fns), draught=T).resistance
    assert np.max(np.abs(np.asarray(default) / np.asarray(high) - 1)) < 1e-5  # measured 2.4e-6


def test_default_within_1e_4_of_high_on_the_presets(preset_hull):
    """The default quadrature's contract (Fn 0.15-1.0) on both presets."""
    cp = preset_hull.surface.control_points
    length = float(cp[0, -1, 0] - cp[0, 0, 0])
    us = speed(np.array([0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]), length)
    high = high_resistance(preset_hull, us)
    default = dh.resistance.michell_curve(preset_hull, us).resistance
    rel = np.asarray(default) / np.asarray(high) - 1
    assert np.max(np.abs(rel)) < 1e-4, rel  # measured 1.6e-5 (patrol boat), 5.8e-5 (sailing ship)


def test_curve_equals_single_speeds_and_its_gradient(wigley):
    us = speed(np.array([0.18, 0.35, 0.7, 1.1]))
    curve = dh.resistance.michell_curve(wigley, us, draught=T)
    single = np.array([float(michell(wigley, u, draught=T)) for u in us])
    np.testing.assert_allclose(np.asarray(curve.resistance), single, rtol=1e-12)
    area = float(dh.hydrostatics(wigley, T).wetted_area)
    assert float(curve.wetted_area) == pytest.approx(area, rel=1e-14)
    np.testing.assert_allclose(np.asarray(curve.cw), single / (0.5 * RHO * us**2 * area), rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(curve.speed), us)

    def total(cp):
        return jnp.sum(dh.resistance.michell_curve(_with_net(wigley, cp), us[:2], draught=T).resistance)

    grad = np.asarray(jax.grad(total)(wigley.control_points))
    one = jax.jit(jax.grad(lambda cp, u: michell(_with_net(wigley, cp), u, draught=T)))
    loop = sum(np.asarray(one(wigley.control_points, u)) for u in us[:2])
    np.testing.assert_allclose(grad, loop, rtol=1e-10, atol=1e-12 * np.max(np.abs(loop)))


def test_filon_weights_and_cis_against_scipy_and_numpy():
    """The Filon weights ∫ l_j(s) e^{ibs} ds on both sides of the series/recurrence
    switch, against a dense Gauss rule; the range-reduced cos/sin against NumPy."""
    for n in (4, 8, 12):
        sx = np.polynomial.legendre.leggauss(n)[0]
        bs = np.array([0.0, 1e-3, 0.7, 2.9, 3.3, 3.5, 4.8, 5.0, 9.0, 41.0, -2.0, -17.0])
        wr, wi = (np.asarray(a) for a in michell_module._filon_weights(jnp.asarray(bs), n))
        # oracle: a 160-node Gauss–Legendre rule, exact for l_j times the Taylor polynomial
        # of e^{ibs} to degree 307, whose remainder at |b| ≤ 41 is far below rounding
        s, w = np.polynomial.legendre.leggauss(160)
        lj = np.stack([np.prod((s[:, None] - np.delete(sx, j)) / (sx[j] - np.delete(sx, j)), -1)
                       for j in range(n)], -1)  # (160, n): l_j at the dense nodes
        re = np.einsum("k,kj,ik->ij", w, lj, np.cos(np.outer(bs, s)))
        im = np.einsum("k,kj,ik->ij", w, lj, np.sin(np.outer(bs, s)))
        np.testing.assert_allclose(wr, re, rtol=0, atol=1e-12)
        np.testing.assert_allclose(wi, im, rtol=0, atol=1e-12)
    x = np.concatenate([np.linspace(-20, 20, 20001), np.linspace(600, 1000, 4001)])
    c, s = (np.asarray(a) for a in michell_module._cis(jnp.asarray(x)))
    assert np.max(np.abs(c - np.cos(x))) < 2e-15 and np.max(np.abs(s - np.sin(x))) < 2e-15


# ---------------------------------------------------------------------------------------
# Published Michell (thin-ship) coefficients, Cw = R_w / (½ρU²S), S both sides.
# No printed Fn 0.2-1.0 table for the standard Wigley could be found in the searchable
# corpora; these are the two published values that were:
#
# 1. Doctors & Beck, "Numerical aspects of the Neumann-Kelvin problem", J. Ship Research
#    31(1) (1987) 1-13, Table 1 (doi:10.5957/jsr.1987.31.1.1): classical thin-ship
#    10³Cw = 1.2486 for the standard Wigley hull (B/L = 0.1, T/L = 0.0625) at Fn = 0.35.
#    Read in the validation test of risingtideresearch/michell
#    (crates/michell/tests/phase0_validation.rs), not from the paper itself; five printed
#    digits. Fn = 0.35 is a hollow of the Cw curve, so the value is sensitive to the
#    source's numerics and wetted-area convention: tolerance 0.1 % (we get −0.054 %).
# 2. weymouth/NeumannKelvin.jl, test/runtests.jl, "Compare thin-ship wigley to Tuck 2008":
#    Cw = 0.0088 − 0.0036 (ITTC Cf removed) = 0.0052 for the Wigley hull with B/L = 1/8,
#    T/L = 1/20 at Fn = 0.51, asserted there to rtol 2 %; two printed digits, likely read
#    from a figure: tolerance 2 % (we get +0.09 %).
# ---------------------------------------------------------------------------------------


def _cw(surface, draught, fn, length):
    u = speed(fn, length)
    area = float(dh.hydrostatics(surface, draught).wetted_area)
    return float(michell(surface, u, draught=draught)) / (0.5 * RHO * u**2 * area)


def test_wigley_published_thin_ship_coefficients(wigley):
    assert _cw(wigley, T, 0.35, L) == pytest.approx(1.2486e-3, rel=1e-3)
    wide = wigley_patch(L=1.0, B=0.125, T=0.05)
    assert _cw(wide, 0.05, 0.51, 1.0) == pytest.approx(0.0088 - 0.0036, rel=0.02)


def test_froude_scaling(wigley):
    """Geometric similarity: at equal Fn, R_w ∝ ρ g L³."""
    big = wigley_patch(L=2 * L, B=2 * B, T=2 * T)
    r1 = float(michell(wigley, speed(0.45), draught=T))
    r2 = float(michell(big, speed(0.45, 2 * L), draught=2 * T))
    assert r2 == pytest.approx(8 * r1, rel=1e-9)


# ---------------------------------------------------------------------------------------
# Derivatives: jvp against central finite differences
# ---------------------------------------------------------------------------------------


def _with_net(surface, cp):
    return eqx.tree_at(lambda s: s.control_points, surface, cp)


def test_jvp_matches_finite_differences():
    """Directional derivatives in (control points, speed, draught) at once."""
    # deck above the waterplane (T_hull = 1.25 T), so u* is an interior root: the hull
    # cut at its own deck would sit on the non-differentiable clip u* = 1
    surface = wigley_patch(L, B, 1.25 * T)
    cp0 = surface.control_points

    def f(cp, u, d):
        return michell(_with_net(surface, cp), u, draught=d)

    jvp = jax.jit(lambda p, t: jax.jvp(f, p, t)[1])
    rng = np.random.default_rng(0)
    directions = []
    for _ in range(3):
        dcp = rng.normal(size=cp0.shape)
        dcp[..., 0] = rng.normal(size=dcp.shape[1])[None]  # x: one value per column (planar)
        dcp[0, :, 1] = 0.0  # the keel stays on the centreplane
        directions.append((dcp, rng.normal(), 0.1 * rng.normal(), 1e-4))
    # a non-planar x direction (the aft end leans): first order in the model, so a step
    # within the planarity tolerance of 1e-6 L
    dcp = np.zeros(cp0.shape)
    dcp[1:, 0, 0] = [1.0, -0.5]
    dcp[1:, 2, 0] = [0.3, 0.2]
    directions.append((dcp, 0.0, 0.0, 2e-6))
    for fn in (0.3, 0.6):
        u = speed(fn)
        for dcp, du, dd, h in directions:
            tangent = float(jvp((cp0, u, T), (jnp.asarray(dcp), du, dd)))
            plus = f(cp0 + h * dcp, u + h * du, T + h * dd)
            minus = f(cp0 - h * dcp, u - h * du, T - h * dd)
            fd = float(plus - minus) / (2 * h)
            assert tangent == pytest.approx(fd, rel=1e-6), (fn, tangent, fd)


# ---------------------------------------------------------------------------------------
# vmap, jit, errors
# ---------------------------------------------------------------------------------------


def test_vmap_equals_loop(wigley):
    us = [speed(0.22), speed(0.5), speed(0.9)]
    batched = np.asarray(_batched(wigley, T)(jnp.asarray(us)))
    loop = np.array([float(michell(wigley, u, draught=T)) for u in us])
    np.testing.assert_allclose(batched, loop, rtol=1e-12)


def _net_rw(wigley):
    def rw(cp, u, **kw):
        return michell(_with_net(wigley, cp), u, draught=T, **kw)

    return rw


def test_vmap_over_speeds_is_the_batched_curve_with_its_gradient(wigley, monkeypatch):
    """`jax.vmap` of `michell` over speeds alone runs `michell_curve`'s batches of speeds
    (`_resistance_batch`, not a plain vmap of the single-speed program), and the gradient
    through it is the single calls' (the --slow test below: jvp, d/dU, other batches)."""
    calls = []
    inner = michell_module._resistance_batch
    monkeypatch.setattr(michell_module, "_resistance_batch", lambda *a: calls.append(1) or inner(*a))
    us = jnp.asarray(speed(np.array([0.2, 0.3, 0.45, 0.6, 0.8])))
    batched = _batched(wigley, T)(us)
    assert calls, "vmap over speeds did not take the batched rule"
    curve = dh.resistance.michell_curve(wigley, us, draught=T).resistance
    np.testing.assert_allclose(np.asarray(batched), np.asarray(curve), rtol=1e-14)
    rw, cp, us = _net_rw(wigley), wigley.control_points, us[1:4]
    grad = jax.grad(lambda c: jnp.sum(jax.vmap(lambda u: rw(c, u))(us)))(cp)
    loop = sum(jax.grad(rw)(cp, u) for u in us)
    np.testing.assert_allclose(grad, loop, rtol=1e-12, atol=1e-14 * np.max(np.abs(loop)))


@pytest.mark.slow
def test_vmap_over_speeds_keeps_jvp_and_other_batches(wigley):
    """Under the batching rule: the jvp over speeds and d/dU equal single calls; batches of
    water densities and of hulls (the plain vmap branches) equal loops."""
    rw, cp = _net_rw(wigley), wigley.control_points
    us = jnp.asarray(speed(np.array([0.3, 0.45, 0.6])))
    tangent = jnp.ones_like(cp)
    jvp = jax.jvp(lambda c: jax.vmap(lambda u: rw(c, u))(us), (cp,), (tangent,))[1]
    np.testing.assert_allclose(jvp, [jax.jvp(lambda c, u=u: rw(c, u), (cp,), (tangent,))[1] for u in us], rtol=1e-12)
    d_speed = jax.vmap(jax.grad(rw, argnums=1), in_axes=(None, 0))(cp, us)
    np.testing.assert_allclose(d_speed, [jax.grad(rw, argnums=1)(cp, u) for u in us], rtol=1e-12)
    rhos = jnp.array([1000.0, 1025.0])
    np.testing.assert_allclose(jax.vmap(lambda r: rw(cp, us[1], rho=r))(rhos),
                               [rw(cp, us[1], rho=r) for r in rhos], rtol=1e-13)
    scales = jnp.array([1.0, 1.02])
    np.testing.assert_allclose(jax.vmap(lambda k: rw(cp * k, us[1]))(scales),
                               [rw(cp * k, us[1]) for k in scales], rtol=1e-12)


def test_jit_does_not_retrace_across_speeds(wigley, monkeypatch):
    calls = []
    inner = michell_module._filon_weights

    def counting(*args):
        calls.append(1)
        return inner(*args)

    monkeypatch.setattr(michell_module, "_filon_weights", counting)
    michell(wigley, speed(0.3), draught=T)
    before = len(calls)
    michell(wigley, speed(0.31), draught=T)
    michell(wigley, jnp.asarray(speed(0.7)), draught=0.9 * T)
    assert len(calls) == before  # new values, no new trace

    @jax.jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def rw(u):
        return michell(wigley, u, draught=T)

    rw(1.0)
    rw(2.0)  # would raise on a retrace


def test_draught_required_for_bare_surface(wigley):
    with pytest.raises(ValueError, match="draught is required"):
        michell(wigley, 2.0)
    with pytest.raises(TypeError, match="Hull or a BSplineSurface"):
        michell(np.zeros((3, 3, 3)), 2.0, draught=T)
    with pytest.raises(ValueError, match="lambda_panels"):
        michell(wigley, 2.0, draught=T, lambda_panels=0)
    with pytest.raises(ValueError, match="n_kappa must be a non-negative int, got -1"):
        michell(wigley, 2.0, draught=T, n_kappa=-1)
    with pytest.raises(ValueError, match="accuracy must be one of 'default', 'high', got 'low'"):
        michell(wigley, 2.0, draught=T, accuracy="low")
    with pytest.raises(ValueError, match=r"speeds must be a non-empty 1-D array .* shape \(2, 2\)"):
        dh.resistance.michell_curve(wigley, np.ones((2, 2)), draught=T)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_non_positive_speed_raises(wigley, bad):
    with pytest.raises(RuntimeError, match="speed must be finite and positive"):
        michell(wigley, bad, draught=T)
    with pytest.raises(RuntimeError, match="michell_curve: speed must be finite and positive"):
        dh.resistance.michell_curve(wigley, np.array([2.0, bad]), draught=T)


def test_non_planar_stations_raise(wigley):
    cp = np.asarray(wigley.control_points).copy()
    cp[2, 1, 0] += 0.01 * L
    with pytest.raises(RuntimeError, match="not planar"):
        michell(_with_net(wigley, jnp.asarray(cp)), 2.0, draught=T)


# ---------------------------------------------------------------------------------------
# A designed hull (transom stern, 18 v spans)
# ---------------------------------------------------------------------------------------


def test_patrol_boat(patrol_hull):
    hull = patrol_hull
    surface, draught = hull.surface, hull.params.draught
    length = float(surface.control_points[0, -1, 0] - surface.control_points[0, 0, 0])
    us = [speed(fn, length) for fn in (0.2, 0.4, 0.8)]
    rw = np.array([float(michell(hull, u)) for u in us])  # draught from the hull
    assert np.all(np.isfinite(rw)) and np.all(rw > 0)
    assert float(michell(hull, us[1], draught=draught)) == rw[1]
    # a bare surface takes the traced-knot basis, a Hull its static fit knots
    assert float(michell(surface, us[1], draught=draught)) == pytest.approx(rw[1], rel=1e-13)

    def f(cp):
        return michell(_with_net(surface, cp), us[1], draught=draught)

    grad = np.asarray(jax.grad(f)(surface.control_points))
    assert np.all(np.isfinite(grad)) and np.any(grad != 0)
    # one planar direction (y and z of every control point) against finite differences
    d = np.random.default_rng(1).normal(size=grad.shape)
    d[..., 0] = 0.0
    d[0, :, 1] = 0.0
    h = 1e-5
    fd = float(f(surface.control_points + h * d) - f(surface.control_points - h * d)) / (2 * h)
    assert float(np.sum(grad * d)) == pytest.approx(fd, rel=1e-6)


# ---------------------------------------------------------------------------------------
# Independent reference 2: a multi-span bicubic hull cut inside a knot span.
# x = L·v and z = D·u exactly (control x and z at the Greville abscissae), so
# Y(x, z) = Σ_ij y_ij N_i(z/D) M_j(x/L) and the amplitude factorises per basis pair:
#   A(λ) = (1/L) Σ_ij y_ij Z_i(κ) X_j(q),  Z_i = ∫₀ᵀ N_i(z/D) e^{κ(z−T)} dz,
#   X_j = ∫₀ᴸ M_j'(x/L) e^{iqx} dx.
# The pieces are SciPy's PPoly of each basis function, integrated exactly per polynomial
# piece by repeated integration by parts (∫P e^{sx} = [e^{sx} Σ_k (−1)^k P⁽ᵏ⁾/s^{k+1}])
# where |s|·h > 1, and by 24-point Gauss–Legendre (exact to rounding) where it is small;
# the λ integral in λ = cosh s up to λ = 400 by composite Gauss–Legendre, 48 000 nodes
# (≥ 7 per oscillation; halving or doubling the panels changes it by < 1e-15; the
# integrand decays as λ⁻⁵, so the rest beyond 400 is ~1e-11 of the total). The waterline z = T cuts the second
# of three u-spans; v has six spans. Shares nothing with the implementation.
# ---------------------------------------------------------------------------------------

MS_L, MS_D, MS_T = 4.0, 0.40, 0.25


def _multispan_net():
    nu, nv, p = 6, 9, 3
    ku = np.concatenate([np.zeros(p + 1), np.linspace(0, 1, nu - p + 1)[1:-1], np.ones(p + 1)])
    kv = np.concatenate([np.zeros(p + 1), np.linspace(0, 1, nv - p + 1)[1:-1], np.ones(p + 1)])
    gu = np.array([ku[i + 1 : i + p + 1].mean() for i in range(nu)])
    gv = np.array([kv[j + 1 : j + p + 1].mean() for j in range(nv)])
    rng = np.random.default_rng(11)
    shape_v = np.sin(np.pi * gv) ** 0.8 * (1 + 0.15 * rng.uniform(-1, 1, nv))
    shape_u = (0.35 + 0.65 * np.sqrt(gu)) * (1 + 0.1 * rng.uniform(-1, 1, nu))
    y = 0.2 * shape_u[:, None] * shape_v[None, :]
    y[:, 0] = y[:, -1] = 0.0  # closed ends: no transom
    cp = np.stack(np.broadcast_arrays(MS_L * gv[None, :], y, MS_D * gu[:, None]), -1)
    return cp, ku, kv, p


def _piece_integral(c, a, b, s, ref):
    """∫ₐᵇ P(x) e^{s(x−ref)} dx for P = Σ c_k (x − a)^(p−k) (PPoly order), for an array of
    ``s``; with Re s·(x − ref) ≤ 0 on the piece nothing overflows."""
    poly = np.poly1d(c)
    h = b - a
    big = np.abs(s) * h > 1.0
    sb = np.where(big, s, 1.0)
    ibp, d = 0.0, poly
    for k in range(poly.order + 1):
        ibp = ibp + (-1) ** k / sb ** (k + 1) * (
            d(h) * np.exp(sb * (b - ref)) - d(0.0) * np.exp(sb * (a - ref))
        )
        d = d.deriv()
    xg, wg = np.polynomial.legendre.leggauss(24)
    xx = 0.5 * h * (xg + 1)
    ss = np.where(big, 0.0, s)[..., None]
    gauss = 0.5 * h * np.sum(wg * poly(xx) * np.exp(ss * (a + xx - ref)), -1)
    return np.where(big, ibp, gauss)


def _basis_pieces(knots, p, n, scale, deriv):
    from scipy.interpolate import BSpline as SciBSpline, PPoly

    out = []
    for i in range(n):
        spl = SciBSpline(knots * scale, np.eye(n)[i], p)
        out.append(PPoly.from_spline(spl.derivative(deriv) if deriv else spl))
    return out


def multispan_rw_scipy(u, rho=RHO, panels=3000):
    cp, ku, kv, p = _multispan_net()
    y = cp[..., 1]
    k0 = G / u**2

    def integral(pp, s, ref, upper):  # Σ over pieces of ∫ N(x) e^{s(x − ref)} dx
        tot = 0.0
        for j in range(len(pp.x) - 1):
            a, b = pp.x[j], min(pp.x[j + 1], upper)
            if b > a:
                tot = tot + _piece_integral(pp.c[:, j], a, b, s, ref)
        return tot

    # λ = cosh s on [0, acosh 400]: composite 16-point Gauss–Legendre, 3000 panels
    xg, wg = np.polynomial.legendre.leggauss(16)
    edges = np.linspace(0.0, math.acosh(400.0), panels + 1)
    half = 0.5 * np.diff(edges)
    sn = ((edges[:-1] + half)[:, None] + half[:, None] * xg).ravel()
    wn = (half[:, None] * wg).ravel()
    lam = np.cosh(sn)
    z = np.stack([integral(pp, k0 * lam**2, MS_T, MS_T) for pp in _basis_pieces(ku, p, 6, MS_D, 0)])
    x = np.stack([integral(pp, 1j * k0 * lam, 0.0, MS_L) for pp in _basis_pieces(kv, p, 9, MS_L, 1)])
    amp2 = np.abs(np.einsum("in,ij,jn->n", z, y, x)) ** 2  # M'(x/L)/L is the PPoly's derivative
    return 4 * rho * G**2 / (math.pi * u**2) * np.sum(wn * amp2 * lam**2)


def test_multispan_hull_cut_inside_a_span_matches_independent_quadrature():
    """Several Filon panels in x, a waterline cut inside a u-span, graded depth nodes:
    against the factorised SciPy quadrature above."""
    cp, ku, kv, p = _multispan_net()
    surface = dh.BSplineSurface(cp, ku, kv, p, p)
    fns = [0.25, 0.4, 0.7]
    us = speed(np.array(fns), MS_L)
    ref = np.array([multispan_rw_scipy(u) for u in us])
    high = high_resistance(surface, us, MS_T)
    rel = high / ref - 1
    # measured 2.5e-10, -2.1e-9, -6.5e-9: the residual is our λ tail model, as for Wigley
    assert np.max(np.abs(rel)) < 3e-8, dict(zip(fns, rel))
    default = np.asarray(dh.resistance.michell_curve(surface, us, draught=MS_T).resistance)
    rel = default / ref - 1
    assert np.max(np.abs(rel)) < 1e-4, dict(zip(fns, rel))
