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
