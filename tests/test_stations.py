import numpy as np
import pytest
from conftest import steep_deck_patrol_boat
from scipy.integrate import quad
from scipy.interpolate import BSpline
from scipy.optimize import brentq

import diffhull as dh
from diffhull._sac import SAC_KNOTS
from diffhull._waterline import WL_KNOTS


def _at_x(cp, knots, x):
    X, Y = BSpline(knots, cp[:, 0], 3), BSpline(knots, cp[:, 1], 3)
    if x <= cp[0, 0]:
        return float(Y(0.0))
    if x >= cp[-1, 0]:
        return float(Y(1.0))
    t = brentq(lambda t: X(t) - x, 0.0, 1.0, xtol=1e-15)
    return float(Y(t))


def test_station_area_and_breadth_come_from_sac_and_waterline(preset_hull):
    h = preset_hull
    st = h.stations
    sac, wl = np.asarray(h.sac.control_points), np.asarray(h.waterline.control_points)
    for i, x in enumerate(np.asarray(st.x)):
        assert float(st.area[i]) == pytest.approx(_at_x(sac, SAC_KNOTS, x), abs=1e-10)
        assert float(st.halfbreadth[i]) == pytest.approx(_at_x(wl, WL_KNOTS, x), abs=1e-10)


def test_underwater_curve_meets_area_breadth_and_keel_angle(preset_hull):
    h = preset_hull
    st, p = h.stations, h.params
    T = float(p.draught)
    for i in np.nonzero(~np.asarray(st.degenerate))[0]:
        k, pp, q = float(st.k[i]), float(st.p[i]), float(st.q[i])
        b, tn, S = float(st.halfbreadth[i]), float(st.local_draught[i]), float(st.area[i])
        z = lambda y: k * y + pp * y**q  # noqa: E731  height above the keel, Eq. (17)
        half = quad(lambda y: tn - z(y), 0.0, b, epsabs=0, epsrel=1e-13)[0]
        assert half == pytest.approx(S / 2, rel=1e-10)
        assert float(st.keel_z[i]) + z(b) == pytest.approx(T, abs=1e-12)  # breadth B/2 at z = T
        beta = float(p.deadrise_angle(st.x[i] / p.lwl))
        assert np.degrees(np.arctan(k)) == pytest.approx(beta, abs=1e-10)
        pts = np.asarray(st.points[i])
        nu = 40
        np.testing.assert_allclose(pts[:nu, 1], float(st.keel_z[i]) + z(pts[:nu, 0]), atol=1e-12)


def test_above_water_bezier_is_tangent_continuous_and_meets_deck_angle(preset_hull):
    h = preset_hull
    st, p = h.stations, h.params
    T = float(p.draught)
    for i in range(st.x.shape[0]):
        c1 = np.array([float(st.halfbreadth[i]), T])
        mid, c2 = np.asarray(st.bezier_mid[i]), np.asarray(st.deck[i])
        assert c2[0] == pytest.approx(float(p.deckline_halfbreadth(st.x[i] / p.lwl)), abs=1e-14)
        assert c2[1] == pytest.approx(float(p.deckline_height(st.x[i] / p.lwl)), abs=1e-14)
        if bool(st.degenerate[i]):
            continue
        k, pp, q, b = float(st.k[i]), float(st.p[i]), float(st.q[i]), float(st.halfbreadth[i])
        slope = k + pp * q * b ** (q - 1)  # dz/dy of Eq. (17) at the waterline
        under = np.array([1.0, slope]) / np.hypot(1.0, slope)
        start = (mid - c1) / np.linalg.norm(mid - c1)
        np.testing.assert_allclose(start, under, atol=1e-10)  # G1 at C1
        end = (c2 - mid) / np.linalg.norm(c2 - mid)
        delta = np.radians(float(p.deck_angle(st.x[i] / p.lwl)))
        np.testing.assert_allclose(end, [np.cos(delta), np.sin(delta)], atol=1e-10)


def test_tangents_that_do_not_meet_give_a_g1_cubic_above_water():
    """A steep deck angle over a wide deck: the waterline tangent and the deck tangent do not
    meet between C1 and C2, so no quadratic joins them; the station is the cubic Bézier
    C1, C1 + (ℓ/3)·d₁, C2 − (ℓ/3)·d₂, C2 (G1 at both ends) and the design is a hull."""
    p = steep_deck_patrol_boat()
    h = dh.design(p, throw=False)
    assert int(h.status) in (dh.STATUS.successful, dh.STATUS.fit_tolerance)
    st = h.stations
    cubic = np.nonzero(np.asarray(st.cubic_above))[0]
    assert cubic.size >= 10 and bool(np.all(np.asarray(st.feasible)))
    nu, T = dh.DesignOptions().n_samples_under, float(p.draught)
    tau = np.linspace(0.0, 1.0, dh.DesignOptions().n_samples_above)[:, None]
    for i in cubic:
        k, pp, q, b = float(st.k[i]), float(st.p[i]), float(st.q[i]), float(st.halfbreadth[i])
        slope = k + pp * q * b ** (q - 1)  # dz/dy of Eq. (17) at the waterline
        d1 = np.array([1.0, slope]) / np.hypot(1.0, slope)
        delta = np.radians(float(p.deck_angle(st.x[i] / p.lwl)))
        d2 = np.array([np.cos(delta), np.sin(delta)])
        c1, c2 = np.array([b, T]), np.asarray(st.deck[i])
        # the quadratic's middle point would lie behind C1 or beyond C2 along the tangents
        sa, ra = np.linalg.solve(np.stack([d1, d2], 1), c2 - c1)
        assert not (sa > 0 and ra >= 0)
        third = np.linalg.norm(c2 - c1) / 3
        p1, p2 = c1 + third * d1, c2 - third * d2
        bez = ((1 - tau) ** 3 * c1 + 3 * tau * (1 - tau) ** 2 * p1 + 3 * tau**2 * (1 - tau) * p2
               + tau**3 * c2)
        np.testing.assert_allclose(np.asarray(st.points[i, nu:]), bez, atol=1e-10)
        np.testing.assert_allclose(np.asarray(st.tangent_deck[i]), d2, atol=1e-12)


def test_closed_ends_are_stems(sailing_hull):
    st = sailing_hull.stations
    assert bool(st.degenerate[0]) and bool(st.degenerate[-1])
    for i in (0, -1):
        np.testing.assert_allclose(np.asarray(st.points[i, :, 0]), 0.0, atol=1e-12)
    assert np.all(np.asarray(st.feasible))


def test_infeasible_station_raises_naming_the_parameter():
    import dataclasses

    p = dh.presets.sailing_ship()
    bad = dataclasses.replace(p, deadrise_angle=dh.Profile([0.0], [60.0]))
    with pytest.raises(dh.StationError, match="deadrise_angle"):
        dh.design(bad)


def _flat_stations(hull, q_max):
    """The stations of ``hull``'s curves with Eq. (17) and with ``sections="flat"`` at
    ``q_max``, both eager (no program to compile)."""
    from diffhull._stations import build_stations

    opts = dh.DesignOptions(sections="flat", station_q=(1.0, q_max))
    return (build_stations(hull.params, hull.sac, hull.waterline, dh.DesignOptions()),
            build_stations(hull.params, hull.sac, hull.waterline, opts))


def test_flat_sections_meet_area_breadth_keel_angle_and_reduce_to_eq17(preset_hull):
    """``sections="flat"`` with q_max = 3, below most stations' Eq. (17) q: those stations
    keep q = 3 (or exceed it only at full flattening, a = 1) and flatten their bottom, z − z_k
    = k·b·w(s) + p·y^q with w(s) = (1 − a)·s + a·(1 − (1 − s)^(M+1))/(M+1). Each meets its area
    (SciPy quad of the formula), its breadth at z = T, the deadrise angle at the keel, and G1
    with the above-water Bézier; the samples lie on it. Stations with q ≤ 3 are Eq. (17)'s,
    bitwise, and so are stations without deadrise (the sailing ship's), which flattening
    would not change."""
    from diffhull._stations import FLAT_POWER as M

    h = preset_hull
    st, flat = _flat_stations(h, 3.0)
    T = float(h.params.draught)
    a_all = np.asarray(flat.flattening)
    k_all = np.asarray(flat.k)
    assert np.all((a_all >= 0) & (a_all <= 1)) and np.sum(a_all > 0) >= (3 if np.any(k_all > 0) else 0)
    assert np.all(a_all[k_all == 0] == 0)  # without deadrise flattening changes nothing
    assert np.array_equal(np.asarray(flat.feasible), np.asarray(st.feasible))
    for i in np.nonzero(~np.asarray(flat.degenerate))[0]:
        k, pp, q, a = (float(v[i]) for v in (flat.k, flat.p, flat.q, flat.flattening))
        b, tn, S = float(flat.halfbreadth[i]), float(flat.local_draught[i]), float(flat.area[i])
        if a == 0:
            assert float(st.q[i]) <= 3.0 or k == 0
            np.testing.assert_array_equal(np.asarray(flat.points[i]), np.asarray(st.points[i]))
            continue
        assert q == pytest.approx(3.0, rel=1e-14) if a < 1 else q >= 3.0

        def z(y, k=k, pp=pp, q=q, a=a, b=b):
            s = y / b
            return k * b * ((1 - a) * s + a * (1 - (1 - s) ** (M + 1)) / (M + 1)) + pp * y**q

        half = quad(lambda y, tn=tn, z=z: tn - z(y), 0.0, b, epsabs=0, epsrel=1e-13)[0]
        assert half == pytest.approx(S / 2, rel=1e-10)
        assert float(flat.keel_z[i]) + z(b) == pytest.approx(T, abs=1e-12)
        keel_slope = (z(1e-7 * b) - z(0.0)) / (1e-7 * b)
        assert keel_slope == pytest.approx(k, rel=1e-5)
        pts = np.asarray(flat.points[i])
        np.testing.assert_allclose(pts[:40, 1], float(flat.keel_z[i]) + z(pts[:40, 0]), atol=1e-12)
        slope = k * (1 - a) + pp * q * b ** (q - 1)  # dz/dy at the waterline: w'(1) = 1 − a
        start = np.asarray(flat.bezier_mid[i]) - np.array([b, T])
        np.testing.assert_allclose(start / np.linalg.norm(start), np.array([1.0, slope]) / np.hypot(1.0, slope),
                                   atol=1e-10)


def test_flat_section_is_continuous_and_its_derivatives_match_differences():
    """`flat_section`'s (q, a) along growing areas: a leaves 0 where Eq. (17)'s q reaches
    q_max and reaches 1 where q leaves q_max, both continuously; forward and reverse
    derivatives match central differences in each regime."""
    import jax
    import jax.numpy as jnp

    from diffhull._stations import flat_section

    b, k, tn, q_max = 2.0, 0.35, 1.1, 10.0
    full = 2 * tn * b - k * b**2  # Eq. (17)'s q → ∞
    areas = np.linspace(0.5 * full, 1.3 * full, 4001)
    q, a, ok = (np.asarray(v) for v in flat_section(jnp.asarray(areas), b, k, tn, q_max))
    assert ok.all() and np.all(np.diff(a) >= 0) and np.all(np.diff(q) >= -1e-12)
    assert a[0] == 0 and a[-1] == 1 and np.any((a > 0) & (a < 1))
    assert np.max(np.abs(np.diff(a))) < 1e-2 and np.max(np.abs(np.diff(q))) < 0.5
    f = jax.jit(lambda v: jnp.stack(flat_section(v[0], v[1], v[2], v[3], q_max)[:2]))
    for S in (1.1 * full, 1.28 * full):  # flattening at q_max, then fully flat
        v = jnp.array([S, b, k, tn])
        jac_f, jac_r = np.asarray(jax.jacfwd(f)(v)), np.asarray(jax.jacrev(f)(v))
        fd = np.stack([(np.asarray(f(v + e)) - np.asarray(f(v - e))) / 2e-6 for e in 1e-6 * np.eye(4)], -1)
        np.testing.assert_allclose(jac_f, fd, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(jac_r, jac_f, rtol=1e-12, atol=1e-14)


def test_sections_option_is_checked():
    with pytest.raises(ValueError, match="options.sections='round'"):
        dh.DesignOptions(sections="round")
    with pytest.raises(ValueError, match="q_max >= 2 with flat sections"):
        dh.DesignOptions(sections="flat", station_q=(1.0, 1.5))
