"""Fair curves (``DesignOptions(curves="fair")``): the fairness-optimal SAC and waterline."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import fuller_preset, shallower_patrol_boat, steep_deck_patrol_boat
from scipy.integrate import quad
from scipy.interpolate import BSpline
from scipy.optimize import LinearConstraint, minimize, nnls

import diffhull as dh
from benchmarks.feasibility import sample
from benchmarks.reference import fair_sequential
from diffhull import _fair, _qp
from diffhull._design import solve_curves
from diffhull._sac import solve_sac

FAIR = dh.DesignOptions(curves="fair")  # sections="auto": flat sections
_SLOW = pytest.mark.slow


def _hull(p: dh.HullParameters, options: dh.DesignOptions = FAIR) -> dh.Hull:
    """The fair design of ``p``: its curves and stations come from the one compiled design
    program per parameter structure, which the other fair tests (and tests/test_reference.py)
    share, rather than from programs of the stages alone."""
    return dh.design(p, options, throw=False)


def _explicit(curve, lwl):
    """The curve as SciPy's y(x): knots scaled by LWL, the control ordinates."""
    return BSpline(np.asarray(curve.knots) * lwl, np.asarray(curve.control_points[:, 1]), 3)


@pytest.fixture(scope="module", params=["patrol_boat", "sailing_ship", "fuller patrol_boat", "fuller sailing_ship",
                                        "shallower patrol_boat"])
def preset_curves(request):
    """The presets' fair curves, those of `conftest.fuller_preset`'s variants (the SAC and
    waterline solved together), and of `conftest.shallower_patrol_boat` (flattened
    bottoms, the fair curves' default sections: no hull has Eq. (17)'s stations there)."""
    p = _preset(request.param)
    return p, _hull(p)


def _preset(label: str) -> dh.HullParameters:
    """A preset by name, `conftest.fuller_preset`'s variant of it ("fuller <name>") or
    `conftest.shallower_patrol_boat` ("shallower patrol_boat")."""
    name = label.split()[-1]
    if label.startswith("shallower"):
        return shallower_patrol_boat()
    return fuller_preset(name) if label.startswith("fuller") else getattr(dh.presets, name)()


@pytest.mark.parametrize("n", [8, 20, 40])
def test_fair_knots_are_graded_towards_the_ends_and_keep_x_linear(n):
    """The fair curves' knots: clamped, symmetric, spans growing from each end to the middle
    (the first under half the uniform span), and the Greville abscissae reproduce x = t
    (SciPy), so y(x) stays explicit."""
    knots = np.asarray(_fair.fair_knots(n))
    assert knots.size == n + 4 and np.all(knots[:4] == 0.0) and np.all(knots[-4:] == 1.0)
    spans = np.diff(knots[3:-3])
    np.testing.assert_allclose(spans, spans[::-1], atol=1e-15)
    half = spans[: (spans.size + 1) // 2]
    assert np.all(np.diff(half) > 0) and spans[0] < 0.5 / spans.size
    greville = np.asarray(_fair._static(n)[1])
    t = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(BSpline(knots, greville, 3)(t), t, atol=1e-14)


def test_fair_curves_meet_table1_to_1e10(preset_curves):
    """Area, moment, end values, end slopes and the SAC's zero slope at XMAX, checked by
    SciPy's adaptive quadrature and derivatives of the explicit spline y(x)."""
    p, hull = preset_curves
    sac, wl = hull.sac, hull.waterline
    L = float(p.lwl)
    assert bool(sac.converged) and bool(sac.realistic)
    assert bool(wl.converged) and bool(wl.realistic)
    # the x control points are the Greville abscissae: X(t) = L·t exactly
    t = np.linspace(0, 1, 11)
    np.testing.assert_allclose(np.asarray(sac.evaluate(t)[:, 0]), L * t, atol=1e-12)
    y = _explicit(sac, L)
    brk = sorted(set(np.asarray(sac.knots) * L))
    area = sum(quad(y, a, b, epsabs=0, epsrel=1e-13)[0] for a, b in zip(brk, brk[1:]))
    mom = sum(quad(lambda x: x * y(x), a, b, epsabs=0, epsrel=1e-13)[0] for a, b in zip(brk, brk[1:]))
    disp = float(p.displacement)
    assert abs(area - disp) < 1e-10 * disp
    assert abs(mom / area - float(p.lcb)) < 1e-10 * L
    assert y(0.0) == float(p.sac_area_aft) and y(L) == float(p.sac_area_fore)
    dy = y.derivative()
    assert abs(dy(0.0) - np.tan(np.radians(float(p.sac_angle_aft)))) < 1e-10
    assert abs(dy(L) + np.tan(np.radians(float(p.sac_angle_fore)))) < 1e-10
    assert abs(dy(float(p.x_max))) < 1e-10 * disp / L
    xs = np.linspace(0, L, 2001)
    assert np.argmax(y(xs)) == pytest.approx(np.searchsorted(xs, float(p.x_max)), abs=1)

    w = _explicit(wl, L)
    area = sum(quad(w, a, b, epsabs=0, epsrel=1e-13)[0] for a, b in zip(brk, brk[1:]))
    mom = sum(quad(lambda x: x * w(x), a, b, epsabs=0, epsrel=1e-13)[0] for a, b in zip(brk, brk[1:]))
    awp = float(p.awp)
    assert abs(2 * area - awp) < 1e-10 * awp
    assert abs(mom / area - float(p.lcf)) < 1e-10 * L
    dw = w.derivative()
    assert abs(dw(0.0) - np.tan(np.radians(float(p.wl_angle_aft)))) < 1e-10
    assert abs(dw(L) + np.tan(np.radians(float(p.wl_angle_fore)))) < 1e-10
    assert np.all(w(xs) >= -1e-9)


def test_fair_report_shows_the_curve_constraints_met(preset_curves):
    """``report.json``'s SAC/waterline residuals of a fair design are the QP's (rounding),
    XMAX included: the report finds the fair SAC's maximum as the root of its slope, not
    only on a grid (whose spacing, 0.8 mm on the patrol boat, it once reported as 3.5e-5)."""
    from diffhull._output import report

    _, hull = preset_curves
    constraints = report(hull, FAIR, dh.hydrostatics(hull))["curve_constraints"]
    for name, v in constraints.items():
        if name != "note":
            assert abs(v["residual"]) <= 1e-12 * abs(v["target"]), name


def test_fair_stations_are_buildable(preset_curves, request):
    """The station conditions of Sec. 3.3 hold at every station: q within `station_q`, and
    a flattening in [0, 1] (q = q_max where it is positive; flat sections, the fair curves'
    default)."""
    _, hull = preset_curves
    stations = hull.stations
    assert np.all(np.asarray(stations.problem) == 0)
    q, a = np.asarray(stations.q)[1:-1], np.asarray(stations.flattening)[1:-1]
    lo, hi = FAIR.station_q
    assert np.all(q >= lo * (1 - 1e-9)) and np.all(q <= hi * (1 + 1e-9))
    assert np.all((a >= 0) & (a <= 1 + 1e-9))
    np.testing.assert_allclose(q[a > 0], hi, rtol=1e-9)
    if request.node.callspec.params["preset_curves"].startswith("shallower"):
        assert np.sum(a > 0) >= 2


def _random_qp(rng, n=6, ne=2, ni=12):
    m = rng.normal(size=(n, n))
    H = m @ m.T + 0.1 * np.eye(n)
    A = rng.normal(size=(ne, n))
    G = rng.normal(size=(ni, n))
    c = rng.normal(size=n)  # feasible by construction, with slack: some rows end up active
    return H, A, A @ c, G, G @ c + rng.uniform(0.0, 0.5, ni), c


def _scipy_qp(H, A, b, G, h, start):
    """SciPy's trust-region interior point (``trust-constr``) as the oracle."""
    r = minimize(
        lambda c: 0.5 * c @ H @ c, start, jac=lambda c: H @ c, hess=lambda c: H, method="trust-constr",
        constraints=[LinearConstraint(A, b, b), LinearConstraint(G, -np.inf, h)],
        options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 5000},
    )
    assert r.constr_violation < 1e-9
    return r.x


@jax.jit
def _qp_solve(H, A, b, G, h):
    c, ok, *_ = _qp.solve_qp(_qp.QP(H, A, b, G, h))
    return c, ok


@jax.jit
def _qp_jvp(H, A, b, G, h, db, dh_):
    return jax.jvp(lambda b, h: _qp_solve(H, A, b, G, h)[0], (b, h), (db, dh_))[1]


@jax.jit
def _qp_grad(H, A, b, G, h, w):
    return jax.grad(lambda b, h: _qp_solve(H, A, b, G, h)[0] @ w, argnums=(0, 1))(b, h)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_qp_matches_scipy_and_its_derivative_matches_differences(seed):
    """The QP's solution against SciPy and by its optimality conditions; its forward and
    reverse derivatives against central differences (one compiled program per mode,
    shared by the seeds)."""
    rng = np.random.default_rng(seed)
    H, A, b, G, h, start = _random_qp(rng)
    c, ok = _qp_solve(H, A, b, G, h)
    assert bool(ok)
    c = np.asarray(c)
    np.testing.assert_allclose(c, _scipy_qp(H, A, b, G, h, start), atol=1e-5)  # the oracle's accuracy
    np.testing.assert_allclose(A @ c, b, atol=1e-12)
    assert np.all(G @ c <= h + 1e-12)
    # optimality to rounding: H c + Aᵀμ + G_aᵀλ = 0 with λ ≥ 0 on the active rows (SciPy's NNLS
    # for λ, μ split into its signs)
    act = G @ c > h - 1e-9
    m = np.concatenate([A.T, -A.T, G[act].T], axis=1)
    _, res = nnls(m, -H @ c)
    assert res < 1e-10 * np.linalg.norm(H @ c)
    # forward and reverse derivatives equal central differences (the active set stays)
    db, dh_ = rng.normal(size=b.shape), rng.normal(size=h.shape)
    eps = 1e-6
    fd = (np.asarray(_qp_solve(H, A, b + eps * db, G, h + eps * dh_)[0])
          - np.asarray(_qp_solve(H, A, b - eps * db, G, h - eps * dh_)[0])) / (2 * eps)
    jvp = np.asarray(_qp_jvp(H, A, b, G, h, db, dh_))
    np.testing.assert_allclose(jvp, fd, rtol=1e-6, atol=1e-8)
    w = rng.normal(size=c.shape)
    gb, gh = _qp_grad(H, A, b, G, h, w)
    assert float(gb @ db + gh @ dh_) == pytest.approx(float(w @ jvp), rel=1e-10)



def test_qp_drops_a_row_taken_as_active_that_is_not(monkeypatch):
    """A degenerate SAC QP (32 control points on uniform knots, ``_GRADING = 0``, and 80
    slope samples a side, the 75th ±10 % patrol-boat draw of ``benchmarks/feasibility.py``:
    a plateau of equal ordinates), solved to the same optimum, by its optimality
    conditions, by `solve_qp`'s dual active-set steps and by its interior point alone
    (``ACTIVE_STEPS = 0``). The converged interior point takes a row as active that is not:
    the KKT solution of that set has a negative multiplier and is rejected (``DROPS = 0``);
    dropping the row gives the optimum, and SciPy reaches the same fairness energy."""
    rng = np.random.default_rng(0)
    p = [sample(dh.presets.patrol_boat(), rng, 0.1) for _ in range(75)][-1]
    options = dh.DesignOptions(curves="fair", sections="flat", curve_ctrl=32)

    def clear_knot_caches():
        _fair.fair_knots.cache_clear()
        _fair._static.cache_clear()

    # the uniform knots' cached entries are dropped before the graded ones come back, so no
    # later test sees them
    with monkeypatch.context() as uniform:
        uniform.setattr(_fair, "_GRADING", 0.0)
        clear_knot_caches()
        try:
            knots, *_, gram = _fair._static(options.curve_ctrl)
            A, b = _fair.unit_rows(*_fair._sac_equalities(p, options)[:2])
        finally:
            clear_knot_caches()
    G = _fair._shape_rows(knots, p.x_max / p.lwl, 80)
    G, h = _fair.unit_rows(G, jnp.zeros(G.shape[0]))
    H, A, b, G, h = (np.asarray(m) for m in (gram / np.max(np.abs(gram)), A, b, G, h))

    def solve():
        return jax.jit(lambda *m: _qp.solve_qp(_qp.QP(*m))[:2])(H, A, b, G, h)

    def optimal(c, ok):
        assert bool(ok)
        c = np.asarray(c)
        np.testing.assert_allclose(A @ c, b, atol=1e-12)
        assert np.all(G @ c <= h + 1e-12)
        act = G @ c > h - 1e-9
        _, res = nnls(np.concatenate([A.T, -A.T, G[act].T], axis=1), -H @ c)
        assert res < 1e-10 * np.linalg.norm(H @ c)
        return c

    c = optimal(*solve())  # by the dual active-set steps
    monkeypatch.setattr(_qp, "ACTIVE_STEPS", 0)  # the interior point alone
    np.testing.assert_allclose(optimal(*solve()), c, atol=1e-10)
    monkeypatch.setattr(_qp, "DROPS", 0)
    c_kept, ok = solve()
    assert not bool(ok)
    # SciPy's SLSQP from the rejected point reaches the same fairness energy (trust-constr is
    # not accurate on this degenerate QP: a plateau of equal ordinates)
    r = minimize(lambda x: 0.5 * x @ H @ x, np.asarray(c_kept), jac=lambda x: H @ x, method="SLSQP",
                 constraints=[{"type": "eq", "fun": lambda x: A @ x - b, "jac": lambda x: A},
                              {"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G}],
                 options={"ftol": 1e-16, "maxiter": 1000})
    assert np.max(np.abs(A @ r.x - b)) < 1e-9 and np.all(G @ r.x <= h + 1e-9)
    assert 0.5 * c @ H @ c == pytest.approx(r.fun, rel=1e-9)

SCALARS = ("displacement", "lcb", "x_max", "sac_angle_aft", "sac_angle_fore", "lwl", "awp", "lcf",
           "wl_angle_aft", "wl_angle_fore", "draught")


def _with(p, values):
    return dataclasses.replace(p, **dict(zip(SCALARS, values)))


def _ordinates(sac, wl):
    return jnp.concatenate([sac.control_points[:, 1], wl.control_points[:, 1]])


def _design_ordinates(p, values):
    hull = _hull(_with(p, values))
    return np.asarray(_ordinates(hull.sac, hull.waterline))


def _curves_and_jacobian(p, v):
    """``(d ordinates/d v, (SAC control points, waterline control points))`` of the fair
    curves of ``p`` with the `SCALARS` set to ``v``, by one jacfwd."""
    def ordinates(w):
        sac, wl = solve_curves(_with(p, w), FAIR)
        return _ordinates(sac, wl), (sac.control_points, wl.control_points)

    return jax.jacfwd(ordinates, has_aux=True)(v)


_batched_curves_and_jacobians = jax.jit(jax.vmap(_curves_and_jacobian))
"""Module level: one compiled program per preset's parameter structure."""


@pytest.mark.parametrize("name", ["patrol_boat", pytest.param("sailing_ship", marks=_SLOW)])
def test_fair_vmap_equals_loop_and_its_derivatives_match_central_differences(name):
    """One program, a vmap over a preset and its fuller variant of the fair curves and their
    forward-mode Jacobian, where the SAC and waterline are solved in turn (the preset) and
    together (its variant, under lax.cond):
    - jaxlib's batched LAPACK kernels can deadlock XLA:CPU's thread pool, so the program,
      which solves one design at a time, calls LAPACK only unbatched;
    - the curves equal each design's own (vmap equals a loop);
    - d(SAC and waterline ordinates)/d(every Table 1 scalar) matches central differences of
      the designs, 1e-6 relative to the derivative's size. One jacfwd: the fair curves'
      derivative rule (`one_design_at_a_time`) forms their whole Jacobian for any tangent.
    The default suite takes the patrol boat, whose deadrise enters the station bounds (the
    sailing ship has none); the sailing ship, with programs of its own to compile, runs
    with --slow."""
    designs = [_preset(name), _preset(f"fuller {name}")]
    values = jnp.stack([jnp.asarray([float(getattr(p, n)) for n in SCALARS]) for p in designs])
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *designs)
    lowered = _batched_curves_and_jacobians.lower(batch, values)
    calls = [line for line in lowered.as_text().splitlines() if "custom_call" in line]
    assert calls and all("lapack" in line and 'num_batch_dims = "0"' in line for line in calls)
    jacobians, (sac_b, wl_b) = _batched_curves_and_jacobians(batch, values)
    for i, p in enumerate(designs):
        hull = _hull(p)
        np.testing.assert_allclose(np.asarray(sac_b[i]), np.asarray(hull.sac.control_points), atol=1e-12)
        np.testing.assert_allclose(np.asarray(wl_b[i]), np.asarray(hull.waterline.control_points), atol=1e-12)
        jac, v0 = np.asarray(jacobians[i]), values[i]
        for j, scalar in enumerate(SCALARS):
            h = 1e-6 * max(1.0, abs(float(v0[j])))
            e = jnp.zeros_like(v0).at[j].set(h)
            fd = (_design_ordinates(p, v0 + e) - _design_ordinates(p, v0 - e)) / (2 * h)
            scale = max(np.max(np.abs(fd)), 1e-3)
            assert np.max(np.abs(jac[:, j] - fd)) < 1e-6 * scale + 1e-7, (i, scalar)


def test_fair_widens_the_design_space():
    """A displacement 8 % above the patrol boat's has no ship-like paper SAC, but a fair one."""
    p = dataclasses.replace(dh.presets.patrol_boat(), displacement=46.6 * 1.08)
    assert not bool(eqx.filter_jit(solve_sac)(p, dh.DesignOptions()).realistic)
    sac = _hull(p).sac
    assert bool(sac.realistic) and bool(sac.converged)


def test_fair_conflict_is_a_named_design_error():
    """An LCB no SAC with one maximum at XMAX can reach: SACError naming the allowed range."""
    p = dataclasses.replace(dh.presets.sailing_ship(), lcb=4.0)
    with pytest.raises(dh.SACError, match=r"cannot reach lcb=4 m .* lcb is allowed in \["):
        dh.design(p, FAIR)
    hull = dh.design(p, FAIR, throw=False)
    assert int(hull.status) == dh.STATUS.sac_infeasible


def test_fair_waterline_conflict_is_a_named_design_error():
    """16 % less draught on the patrol boat: no waterline keeps every station buildable, even
    with flattened bottoms, for the SAC alone nor with both curves solved together; the
    error names the stations with no buildable half-breadth for the SAC's area there. (At
    10 % less, `conftest.shallower_patrol_boat`, the hull exists: `preset_curves`.)"""
    base = dh.presets.patrol_boat()
    p = dataclasses.replace(base, draught=0.84 * float(base.draught))
    with pytest.raises(dh.WaterlineError, match=r"no waterline half-breadth makes these stations buildable "
                       r"\(q >= 1.0, sections fuller than q = [0-9.]+ flattened .*: x=[0-9.]+ m "
                       r"\(S=[0-9.]+ m\^2\).*solved together"):
        dh.design(p, FAIR)


def test_fair_options_are_checked():
    with pytest.raises(ValueError, match="options.curves='smooth'"):
        dh.DesignOptions(curves="smooth")
    with pytest.raises(ValueError, match="options.curve_ctrl=6"):
        dh.DesignOptions(curve_ctrl=6)
    with pytest.raises(ValueError, match="options.station_q"):
        dh.DesignOptions(station_q=(3.0, 2.0))


def test_fair_waterline_is_not_bound_by_the_paper_bezier_awp_rule():
    """AWP < 2·lwl·max y_i holds for the paper's Bézier waterline only: with waterline
    angles of 3° the sailing ship is refused for paper curves and builds under fair ones
    (only the 2 mm fit tolerance is missed)."""
    q = dataclasses.replace(dh.presets.sailing_ship(), wl_angle_aft=3.0, wl_angle_fore=3.0)
    assert any(pr.parameters[0] == "awp" and "awp = 72.5" in pr.message for pr in dh.check(q))
    problems = dh.check(q, FAIR)
    assert problems and all(pr.parameters == ("options.n_ctrl", "options.tolerance") for pr in problems), problems
    text = dh.params_toml(q, FAIR)
    assert dh.parse_params(text)[1].curves == "fair"  # a parameter file with these angles reads
    with pytest.raises(dh.ParameterError, match="awp = 72.5"):
        dh.parse_params(dh.params_toml(q, dh.DesignOptions()))


@pytest.mark.parametrize("preset", ["patrol_boat", "sailing_ship"])
def test_fair_presets_keep_quadratic_stations_with_legs_and_meet_the_fit_tolerance(preset):
    """The fair waterline first keeps every station's above-water tangents meeting with
    both legs of the quadratic Bézier at least their share of the chord (0.35 from the
    waterline, 0.15 from the deck; measured here on the stations' own control points), so
    no station turns sharply at the waterline and both presets' fits meet 2 mm with
    n_ctrl = 9, as their paper-curve fits do."""
    p = getattr(dh.presets, preset)()
    hull = _hull(p)
    st = hull.stations
    assert not bool(np.any(np.asarray(st.cubic_above)))
    inner = slice(1, -1)
    c1 = np.stack([np.asarray(st.halfbreadth), np.full(st.x.shape, float(p.draught))], -1)[inner]
    mid, c2 = np.asarray(st.bezier_mid)[inner], np.asarray(st.deck)[inner]
    chord = np.linalg.norm(c2 - c1, axis=-1)
    assert np.min(np.linalg.norm(mid - c1, axis=-1) / chord) >= 0.35 - 1e-9
    assert np.min(np.linalg.norm(c2 - mid, axis=-1) / chord) >= 0.15 - 1e-9
    assert FAIR.n_ctrl == 9 and int(hull.status) == dh.STATUS.successful, float(np.max(hull.fits.max_distance))


@pytest.mark.parametrize("preset", ["patrol_boat", "sailing_ship"])
def test_fair_curves_together_where_the_sac_alone_leaves_no_waterline(preset):
    """With more displacement (`conftest.fuller_preset`) no waterline for
    the SAC alone keeps every station buildable (the reference's SAC, then its waterline: `benchmarks.reference.fair_sequential`);
    the curves solved together do, and give a hull (their constraints and stations are
    checked by the tests over ``preset_curves``; that they are the reference's joint
    curves, by tests/test_reference.py)."""
    p = fuller_preset(preset)
    sac, sac_ok, _, wl_ok = fair_sequential(p, FAIR)
    assert sac_ok and not wl_ok
    hull = _hull(p)
    assert bool(hull.sac.realistic) and bool(hull.waterline.realistic) and bool(hull.waterline.converged)
    assert np.max(np.abs(np.asarray(hull.sac.control_points) - sac)) > 1e-3
    assert int(hull.status) in (dh.STATUS.successful, dh.STATUS.fit_tolerance)


def test_fair_waterline_drops_the_tangent_bound_where_no_waterline_meets_it():
    """A steep deck angle over a wide deck: no fair waterline keeps the above-water tangents
    meeting, so that bound is dropped and those stations are cubic above water (stations
    only: a whole design on cubic stations is tests/test_stations.py's)."""
    p = steep_deck_patrol_boat()
    hull = _hull(p)
    sac, wl, st = hull.sac, hull.waterline, hull.stations
    assert int(np.sum(np.asarray(st.cubic_above))) >= 5
    assert np.max(np.abs(np.asarray(wl.residual))) < 1e-10
    assert np.max(np.abs(np.asarray(sac.residual))) < 1e-10
    assert bool(np.all(np.asarray(st.feasible)))


def test_fair_waterline_stays_inside_the_deckline():
    """A patrol boat with a 10 % narrower deck: the fair waterline for the SAC alone would
    pass outside the deckline at the fore stations; the station bounds hold every interior
    station's half-breadth inside it, and the curves still meet Table 1. At 15 % narrower
    no waterline fits inside, and the design is refused with a named error."""
    base = dh.presets.patrol_boat()
    deck = base.deckline_halfbreadth

    def narrower(scale):
        return dataclasses.replace(base, deckline_halfbreadth=dh.Profile(deck.x, deck.value * scale))

    p = narrower(0.9)
    hull = _hull(p)
    wl, st = hull.waterline, hull.stations
    assert bool(wl.realistic) and bool(wl.converged)
    assert np.max(np.abs(np.asarray(wl.residual))) < 1e-10
    over = np.asarray(st.halfbreadth - st.deck[:, 0])[1:-1]
    assert np.max(over) <= 1e-9 and np.max(over) > -1e-6  # the bound is active
    hull = _hull(narrower(0.85))
    assert int(hull.status) == dh.STATUS.waterline_infeasible
