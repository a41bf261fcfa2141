import equinox as eqx
import jax
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import BSpline

import diffhull as dh
from conftest import perturbed
from diffhull._curves import span_quadrature
from diffhull._sac import SAC_KNOTS, solve_sac
from diffhull._waterline import WL_KNOTS, solve_waterline

OPTS = dh.DesignOptions()
solve_sac = eqx.filter_jit(solve_sac)
solve_waterline = eqx.filter_jit(solve_waterline)


def _integrals(cp, knots):
    """Area ∫Y dX and moment ∫X Y dX by adaptive quadrature of scipy B-splines."""
    X, Y = BSpline(knots, cp[:, 0], 3), BSpline(knots, cp[:, 1], 3)
    dX = X.derivative()
    brk = sorted(set(knots))
    area = sum(quad(lambda t: Y(t) * dX(t), a, b, epsabs=0, epsrel=1e-12)[0] for a, b in zip(brk, brk[1:]))
    mom = sum(quad(lambda t: X(t) * Y(t) * dX(t), a, b, epsabs=0, epsrel=1e-12)[0] for a, b in zip(brk, brk[1:]))
    return area, mom


def test_phi_first_row_is_not_the_printed_one():
    """SPEC trap 1: Φ_ij = ∫B_i B'_j has first row −1/2, 31/80, 1/10, 1/80, 0."""
    t, w = span_quadrature(SAC_KNOTS)
    b0 = np.asarray(dh.basis(SAC_KNOTS, 3, t))
    b1 = np.asarray(dh.basis(SAC_KNOTS, 3, t, 1))
    phi = np.einsum("q,qi,qj->ij", w, b0, b1)
    np.testing.assert_allclose(phi[0], [-1 / 2, 31 / 80, 1 / 10, 1 / 80, 0.0], atol=1e-14)
    # and by scipy's adaptive quadrature, independent of our basis and our nodes
    B = [BSpline(SAC_KNOTS, np.eye(5)[i], 3) for i in range(5)]
    row = [sum(quad(lambda t: B[0](t) * B[j].derivative()(t), a, b)[0] for a, b in [(0, 0.5), (0.5, 1)]) for j in range(5)]
    np.testing.assert_allclose(row, [-1 / 2, 31 / 80, 1 / 10, 1 / 80, 0.0], atol=1e-12)
    assert abs(phi[0, 1] - 247 / 2688) > 0.2  # the matrix printed under Eq. (7) is a different one


def _check_sac(p, sac):
    cp = np.asarray(sac.control_points)
    area, mom = _integrals(cp, SAC_KNOTS)
    d, lwl = float(p.displacement), float(p.lwl)
    assert abs(area - d) / d <= 1e-10
    assert abs(mom / d - float(p.lcb)) / lwl <= 1e-10
    X, Y = BSpline(SAC_KNOTS, cp[:, 0], 3), BSpline(SAC_KNOTS, cp[:, 1], 3)
    assert abs(X(0.5) - float(p.x_max)) / lwl <= 1e-10
    assert abs(Y.derivative()(0.5)) <= 1e-10 * d  # XMAX is the maximum
    ta, tf = np.tan(np.radians([float(p.sac_angle_aft), float(p.sac_angle_fore)]))
    np.testing.assert_allclose(Y.derivative()(0.0) / X.derivative()(0.0), ta, rtol=1e-10)
    np.testing.assert_allclose(-Y.derivative()(1.0) / X.derivative()(1.0), tf, rtol=1e-10)
    assert cp[0, 0] == 0 and cp[-1, 0] == pytest.approx(lwl, abs=1e-14)
    assert np.all(np.diff(cp[:, 0]) > 0) and np.all(cp[:, 1] >= 0)


def _check_wl(p, wl):
    cp = np.asarray(wl.control_points)
    area, mom = _integrals(cp, WL_KNOTS)
    awp, lwl = float(p.awp), float(p.lwl)
    assert abs(2 * area - awp) / awp <= 1e-10
    assert abs(mom / area - float(p.lcf)) / lwl <= 1e-10
    X, Y = BSpline(WL_KNOTS, cp[:, 0], 3), BSpline(WL_KNOTS, cp[:, 1], 3)
    ta, tf = np.tan(np.radians([float(p.wl_angle_aft), float(p.wl_angle_fore)]))
    np.testing.assert_allclose(Y.derivative()(0.0) / X.derivative()(0.0), ta, rtol=1e-10)
    np.testing.assert_allclose(-Y.derivative()(1.0) / X.derivative()(1.0), tf, rtol=1e-10)
    assert np.all(np.diff(cp[:, 0]) > 0) and np.all(cp[:, 1] >= 0)


@pytest.mark.parametrize("preset", ["patrol_boat", "sailing_ship"])
def test_presets_meet_sac_and_waterline_constraints(preset):
    p = getattr(dh.presets, preset)()
    sac, wl = solve_sac(p, OPTS), solve_waterline(p, OPTS)
    assert bool(sac.realistic) and bool(sac.converged)
    assert bool(wl.realistic) and bool(wl.converged)
    _check_sac(p, sac)
    _check_wl(p, wl)


def test_sailing_ship_roots_match_spec_trap_3():
    p = dh.presets.sailing_ship()
    sac, wl = solve_sac(p, OPTS), solve_waterline(p, OPTS)
    np.testing.assert_allclose(
        np.asarray(sac.control_points),
        [[0, 0], [1.96137, 0.56242], [9.13021, 8.24305], [16.29821, 0.56242], [20.3, 0]],
        atol=1e-3,
    )
    np.testing.assert_allclose(np.asarray(wl.control_points[1:3, 0]), [2.04958, 18.33152], atol=1e-3)


def test_patrol_boat_roots_match_spec_trap_4():
    p = dh.presets.patrol_boat()
    sac, wl = solve_sac(p, OPTS), solve_waterline(p, OPTS)
    assert float(sac.control_points[1, 0]) == pytest.approx(3.07, abs=0.01)
    np.testing.assert_allclose(np.asarray(wl.control_points[1:3, 0]), [4.67, 15.07], atol=0.01)
    assert float(sac.jacobian_condition) > 100  # near the fold of SPEC trap 4


@pytest.mark.parametrize("preset,rel", [("sailing_ship", 0.05), ("patrol_boat", 0.002)])
def test_randomised_nearby_designs_meet_constraints(preset, rel):
    base = getattr(dh.presets, preset)()
    rng = np.random.default_rng(42)
    solved = 0
    for _ in range(12):
        p = perturbed(base, rng, rel)
        sac, wl = solve_sac(p, OPTS), solve_waterline(p, OPTS)
        if bool(sac.converged) and bool(sac.realistic):
            _check_sac(p, sac)
            solved += 1
        if bool(wl.converged) and bool(wl.realistic):
            _check_wl(p, wl)
            solved += 1
    # the patrol boat sits near a fold (SPEC trap 4): only small perturbations keep a realistic SAC
    assert solved >= 18


def test_sac_solve_is_vmappable_and_equals_loop():
    base = dh.presets.sailing_ship()
    rng = np.random.default_rng(3)
    ps = [perturbed(base, rng, 0.03) for _ in range(4)]
    batch = jax.tree_util.tree_map(lambda *xs: np.stack(xs), *ps)
    out = jax.vmap(lambda p: solve_sac(p, OPTS).control_points)(batch)
    for i, p in enumerate(ps):
        np.testing.assert_allclose(np.asarray(out[i]), np.asarray(solve_sac(p, OPTS).control_points), atol=1e-12)
