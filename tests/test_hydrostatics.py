"""Hydrostatics against closed forms of analytic hulls, independent of the design pipeline."""

import jax
import numpy as np
import pytest
from scipy.integrate import dblquad, quad

import diffhull as dh

L, B, T = 10.0, 1.0, 0.625  # Wigley L/B = 10, B/T = 1.6
BEZ2 = [0, 0, 0, 1, 1, 1.0]


def wigley_patch(L=L, B=B, T=T):
    """y = (B/2)(1 − (2x/L − 1)²)(1 − ((T − z)/T)²), x = L·v, z = T·u: one biquadratic
    Bézier patch. In Bernstein form 1 − (2v − 1)² = 2·B₁(v) → (0, 2, 0), and
    1 − (1 − u)² = B₁(u) + B₂(u) → (0, 1, 1); x and z are linear → (0, ½, 1)."""
    cu, cv = np.array([0.0, 1.0, 1.0]), np.array([0.0, 2.0, 0.0])
    cp = np.zeros((3, 3, 3))
    for i in range(3):
        for j in range(3):
            cp[i, j] = [L * j / 2, B / 2 * cu[i] * cv[j], T * i / 2]
    return dh.BSplineSurface(cp, BEZ2, BEZ2, 2, 2)


def test_wigley_closed_forms():
    h = dh.hydrostatics(wigley_patch(), T)
    V = 4 / 9 * L * B * T  # ∫(1−ξ²)dx = 2L/3, ∫(1−ζ²/T²)dζ = 2T/3
    closed = {
        "displacement": V,
        "lcb": L / 2,
        "lcf": L / 2,
        "vcb": 5 * T / 8,  # mean depth 3T/8
        "awp": 2 / 3 * L * B,
        "bmt": 3 * B**2 / (35 * T),  # I_T = 4LB³/105
        "bml": 3 * L**2 / (40 * T),  # I_L = BL³/30
        "kmt": 5 * T / 8 + 3 * B**2 / (35 * T),
        "kml": 5 * T / 8 + 3 * L**2 / (40 * T),
        "midship_area": 2 / 3 * B * T,
        "lwl": L,
        "bwl": B,
        "cb": 4 / 9,
        "cp": 2 / 3,
        "cm": 2 / 3,
        "cwp": 2 / 3,
    }
    for name, value in closed.items():
        assert float(getattr(h, name)) == pytest.approx(value, rel=1e-10), name


def test_wigley_wetted_area_against_scipy_dblquad():
    def dA(z, x):
        xi, zeta = 2 * x / L - 1, (T - z) / T
        y_x = (B / 2) * (-4 * xi / L) * (1 - zeta**2)
        y_z = (B / 2) * (1 - xi**2) * (2 * zeta / T)
        return np.sqrt(1 + y_x**2 + y_z**2)

    ref = 2 * dblquad(dA, 0, L, 0, T, epsabs=0, epsrel=1e-11)[0]
    h = dh.hydrostatics(wigley_patch(), T, n_v=24, n_u=16)
    assert float(h.wetted_area) == pytest.approx(ref, rel=1e-8)


def box_barge(L=12.0, B=4.0, D=3.0):
    """Flat bottom and vertical side: degree 1 in u with a chine at u = 1/2."""
    knots_u = [0, 0, 0.5, 1, 1]
    cp = np.zeros((3, 2, 3))
    for j, x in enumerate([0.0, L]):
        cp[:, j] = [[x, 0.0, 0.0], [x, B / 2, 0.0], [x, B / 2, D]]
    return dh.BSplineSurface(cp, knots_u, [0, 0, 1, 1], 1, 1)


@pytest.mark.parametrize("d", [0.5, 1.7])
def test_box_barge(d):
    Lb, Bb = 12.0, 4.0
    h = dh.hydrostatics(box_barge(), d)
    expect = dict(displacement=Lb * Bb * d, lcb=Lb / 2, vcb=d / 2, awp=Lb * Bb, lcf=Lb / 2,
                  bmt=Bb**2 / (12 * d), bml=Lb**2 / (12 * d), wetted_area=2 * Lb * d + Lb * Bb,
                  midship_area=Bb * d, lwl=Lb, bwl=Bb, cb=1.0, cp=1.0, cm=1.0, cwp=1.0)
    for name, value in expect.items():
        assert float(getattr(h, name)) == pytest.approx(value, rel=1e-12), name


def test_v_prism():
    """Triangular sections y = (B/2)·z/D (a wedge), flat ends: closed forms at draught d."""
    Lw, Bw, D, d = 8.0, 2.0, 2.0, 1.2
    cp = np.zeros((2, 2, 3))
    for j, x in enumerate([0.0, Lw]):
        cp[:, j] = [[x, 0.0, 0.0], [x, Bw / 2, D]]
    s = dh.BSplineSurface(cp, [0, 0, 1, 1], [0, 0, 1, 1], 1, 1)
    h = dh.hydrostatics(s, d)
    b = Bw / 2 * d / D  # half-breadth at the waterline
    V = Lw * b * d
    assert float(h.displacement) == pytest.approx(V, rel=1e-12)
    assert float(h.vcb) == pytest.approx(2 * d / 3, rel=1e-12)
    assert float(h.bmt) == pytest.approx(Lw * (2 * b) ** 3 / 12 / V, rel=1e-12)
    assert float(h.wetted_area) == pytest.approx(2 * Lw * np.hypot(b, d), rel=1e-12)
    assert float(h.cm) == pytest.approx(0.5, rel=1e-12)


def test_volume_is_integral_of_waterplane_area_over_draught():
    s = wigley_patch()
    awp = jax.jit(lambda d: dh.hydrostatics(s, d).awp)
    vol = jax.jit(lambda d: dh.hydrostatics(s, d).displacement)
    for d in (0.2, 0.45, 0.6):
        integral = quad(lambda z: float(awp(z)), 0.0, d, epsabs=0, epsrel=1e-12)[0]
        assert float(vol(d)) == pytest.approx(integral, rel=1e-10)


def test_preset_draught_sweep_and_dict(patrol_hull):
    hull = patrol_hull
    T0 = float(hull.params.draught)
    awp = jax.jit(lambda d: dh.hydrostatics(hull, d).awp)
    vol = jax.jit(lambda d: dh.hydrostatics(hull, d).displacement)
    # below the lowest keel point nothing is immersed; integrate AWP from there
    z0 = float(np.min(np.asarray(hull.surface.control_points[0, :, 2])))
    d1 = 0.8 * T0
    # composite Gauss–Legendre, 96 panels × 6 nodes: AWP(d) has kinks where the
    # waterplane meets the rising keel, so no single high-order rule fits it
    g, w = np.polynomial.legendre.leggauss(6)
    edges = np.linspace(z0, d1, 97)
    a, b = edges[:-1, None], edges[1:, None]
    nodes = (0.5 * (b - a) * g + 0.5 * (a + b)).ravel()
    weights = (0.5 * (b - a) * w).ravel()
    integral = float(np.sum(weights * np.asarray(jax.vmap(awp)(nodes))))
    assert float(vol(d1)) == pytest.approx(integral, rel=1e-6)
    h = dh.hydrostatics(hull)
    d = h.as_dict()
    assert set(d) >= {"displacement", "lcb", "vcb", "awp", "lcf", "bmt", "bml", "kmt", "kml",
                      "wetted_area", "lwl", "bwl", "cb", "cp", "cm", "cwp", "midship_area"}
    assert all(isinstance(v, float) and np.isfinite(v) for v in d.values())
    assert "m^3" in str(h) and "displacement" in str(h)


def test_bare_surface_needs_draught():
    with pytest.raises(ValueError, match="draught is required"):
        dh.hydrostatics(wigley_patch())


def test_hull_path_with_static_u_knots_equals_bare_surface(patrol_hull):
    """A `Hull` is integrated with its u knots as constants (the fit's clamped uniform
    knots); the bare surface with traced knots must give the same numbers, eagerly and
    under jit, and a Hull whose u knots are something else falls back to them."""
    import equinox as eqx
    import jax.numpy as jnp

    from diffhull._hydrostatics import _fit_u_knots

    d = patrol_hull.params.draught
    for fn in (dh.hydrostatics, jax.jit(dh.hydrostatics)):
        a, b = fn(patrol_hull).as_dict(), dh.hydrostatics(patrol_hull.surface, d).as_dict()
        for k in a:
            assert a[k] == pytest.approx(b[k], rel=1e-13, abs=1e-13), k
    assert _fit_u_knots(patrol_hull.surface) is not None
    ku = np.asarray(patrol_hull.surface.knots_u).copy()
    ku[patrol_hull.surface.degree_u + 1] *= 0.9  # a non-uniform first interior knot
    other = eqx.tree_at(lambda h: h.surface.knots_u, patrol_hull, jnp.asarray(ku))
    assert _fit_u_knots(other.surface) is None
    a, b = dh.hydrostatics(other).as_dict(), dh.hydrostatics(other.surface, d).as_dict()
    assert a == b


@pytest.mark.parametrize("jac", [jax.jacrev, pytest.param(jax.jacfwd, marks=pytest.mark.slow)],
                         ids=["rev", "fwd"])
def test_explicit_jacobian_of_the_hull_path_equals_autodiff_of_the_bare_surface(patrol_hull, jac):
    """With static u knots (a `Hull`) the immersed integrals are differentiated by their
    explicit per-iso-v-curve Jacobian (`_iso_v_static`); the bare surface's path is plain
    autodiff of the same quadrature. Every field, with respect to the control points and
    the draught, agrees to rounding. Reverse mode transposes the same JVP rule that
    forward mode runs, so forward mode (a second pair of programs) is under ``--slow``."""
    import equinox as eqx
    import jax.numpy as jnp

    from diffhull._hydrostatics import _FIELDS, N_U, N_V, _fit_u_knots, _surface_hydrostatics

    names = [f[0] for f in _FIELDS if f[0] != "draught"]
    s = patrol_hull.surface
    static = _fit_u_knots(s)

    def fields(cp, d, u_knots):
        h = _surface_hydrostatics(eqx.tree_at(lambda q: q.control_points, s, cp), d, N_V, N_U, u_knots)
        return jnp.stack([getattr(h, n) for n in names])

    args = (s.control_points, jnp.asarray(patrol_hull.params.draught, float))
    ours = jax.jit(jac(lambda c, d: fields(c, d, static), (0, 1)))(*args)
    plain = jax.jit(jac(lambda c, d: fields(c, d, None), (0, 1)))(*args)
    for a, b in zip(ours, plain):
        a, b = np.asarray(a).reshape(len(names), -1), np.asarray(b).reshape(len(names), -1)
        tol = 1e-12 * (np.abs(b).max(axis=1, keepdims=True) + 1.0)  # lwl's d-derivative is 0
        assert np.all(np.abs(a - b) <= tol), names[int(np.argmax(np.abs(a - b).max(1) / tol[:, 0]))]


def test_warm_up_compiles_what_a_hull_of_the_options_needs():
    """`warm_up(options)` (what the command line runs beside the design) leaves nothing for
    `hydrostatics(hull)` to compile: its surface shapes and static u knots are those of a
    hull designed with the options. Sizes used by no other test, so nothing else compiled
    them first."""
    from jax import monitoring

    from diffhull._hydrostatics import warm_up

    opts = dh.DesignOptions(n_stations=14, n_ctrl=8)
    warm_up(opts)
    hull = dh.design(dh.presets.patrol_boat(), opts, throw=False)
    compiles = []

    def listen(event, duration, **kw):
        if event == "/jax/core/compile/backend_compile_duration":
            compiles.append(duration)

    monitoring.register_event_duration_secs_listener(listen)
    try:
        h = dh.hydrostatics(hull)
    finally:
        monitoring.unregister_event_duration_listener(listen)
    assert compiles == []
    assert np.isfinite(float(h.displacement))
    with pytest.raises(TypeError, match="DesignOptions"):
        warm_up({"n_ctrl": 8})
