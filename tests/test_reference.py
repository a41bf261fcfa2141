"""diffhull against an independent NumPy/SciPy implementation (benchmarks/reference).

The reference solves the SAC and waterline with MINPACK (``scipy.optimize.fsolve``),
fits the stations by a KKT system per station and lofts with ``scipy.linalg.solve``,
on its own Cox–de Boor basis; no JAX and no diffhull stage inside. Cheap: the cost is
the two session-scoped designs of conftest.py.
"""

import ast
import dataclasses

import numpy as np
import pytest
from conftest import ROOT, fuller_preset, perturbed, shallower_patrol_boat
from scipy.interpolate import BSpline

import diffhull as dh
from benchmarks.reference import reference_design
from benchmarks.reference.bspline import basis_matrices, curve_derivatives

REFERENCE_DIR = ROOT / "benchmarks" / "reference"


def test_reference_imports_no_jax_and_no_diffhull_stage():
    allowed = {"__future__", "dataclasses", "statistics", "time", "numpy", "scipy"}
    for path in sorted(REFERENCE_DIR.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level > 0:
                    continue  # the reference's own modules
                names = [node.module]
            else:
                continue
            for name in names:
                assert name.split(".")[0] in allowed, f"{path.name} imports {name}"


@pytest.mark.parametrize("degree", [1, 2, 3, 5])
def test_reference_basis_matches_scipy(degree):
    rng = np.random.default_rng(degree)
    knots = np.concatenate([np.zeros(degree + 1), np.sort(rng.random(5)), np.ones(degree + 1)])
    n = knots.size - degree - 1
    t = np.concatenate([np.linspace(0.0, 1.0, 201), knots])  # knots included: span convention
    ours = basis_matrices(knots, degree, t, min(2, degree))
    for k in range(min(2, degree) + 1):
        ref = np.stack([BSpline(knots, np.eye(n)[i], degree)(t, nu=k) for i in range(n)], -1)
        np.testing.assert_allclose(ours[k], ref, rtol=0, atol=1e-11 * max(1.0, np.abs(ref).max()))
    ctrl = rng.random((3, n, 2))
    tt = rng.random((3, 17))
    direct = np.einsum("ksji,sic->kcsj", basis_matrices(knots, degree, tt, 1), ctrl)
    np.testing.assert_allclose(curve_derivatives(knots, degree, tt, ctrl, 1), direct, atol=1e-12)


def test_reference_reproduces_spec_trap_3_roots():
    """Sailing ship, zero ends: the unique realistic roots quoted in SPEC trap 3."""
    ref = reference_design(dh.presets.sailing_ship())
    np.testing.assert_allclose(ref["sac"]["unknowns"], [1.96137, 8.24305], atol=5e-6)
    np.testing.assert_allclose(ref["waterline"]["unknowns"], [2.04958, 18.33152], atol=5e-6)
    assert ref["sac_realistic"] and ref["wl_realistic"]


# The issue asks for 1e-8 (curves) and 1e-6 m (fits, net); the two implementations agree to
# 2e-13 (measured), so a regression far below the asked bounds still fails here.
ATOL = 1e-10


def _compare(hull, params):
    ref = reference_design(params)
    assert int(hull.status) == 0
    assert ref["sac"]["converged"] and ref["waterline"]["converged"]
    assert ref["sac_realistic"] == bool(hull.sac.realistic)
    assert ref["wl_realistic"] == bool(hull.waterline.realistic)
    assert np.all(ref["stations"]["feasible"] == np.asarray(hull.stations.feasible))
    checks = [
        ("SAC control points", hull.sac.control_points, ref["sac_control_points"], ATOL),
        ("waterline control points", hull.waterline.control_points, ref["wl_control_points"], ATOL),
        ("station fit control points", hull.fits.control_points, ref["fit_control_points"], ATOL),
        ("station fit max distances", hull.fits.max_distance, ref["fit_max_distance"], ATOL),
        ("surface control net", hull.surface.control_points, ref["surface_control_points"], ATOL),
        ("station_v", hull.station_v, ref["station_v"], 1e-10),
        ("knots_v", hull.surface.knots_v, ref["surface"]["knots_v"], 1e-10),
    ]
    for what, ours, theirs, atol in checks:
        ours = np.asarray(ours)
        assert ours.shape == theirs.shape, what
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=atol, err_msg=what)


def test_reference_agrees_patrol_boat(patrol_hull):
    _compare(patrol_hull, dh.presets.patrol_boat())


def test_reference_agrees_sailing_ship(sailing_hull):
    _compare(sailing_hull, dh.presets.sailing_ship())


@pytest.mark.parametrize("preset,rel", [("sailing_ship", 0.05), ("patrol_boat", 0.002)])
def test_reference_agrees_on_perturbed_designs(preset, rel, patrol_hull, sailing_hull):
    """Perturbed Table 1 scalars (same shapes as the presets, so no new compile): the
    same realism verdicts and feasibility, and where both are realistic the same
    curves, fits and surfaces, and both converged."""
    rng = np.random.default_rng(7)
    base = getattr(dh.presets, preset)()
    compared = 0
    for _ in range(4):
        p = perturbed(base, rng, rel)
        hull = dh.design(p, throw=False)
        ref = reference_design(p)
        assert ref["sac_realistic"] == bool(hull.sac.realistic)
        assert ref["wl_realistic"] == bool(hull.waterline.realistic)
        if not (ref["sac_realistic"] and ref["wl_realistic"]):
            continue
        assert ref["sac"]["converged"] and ref["waterline"]["converged"]
        assert bool(hull.sac.converged) and bool(hull.waterline.converged)
        close = np.testing.assert_allclose
        close(hull.sac.control_points, ref["sac_control_points"], rtol=0, atol=ATOL)
        close(hull.waterline.control_points, ref["wl_control_points"], rtol=0, atol=ATOL)
        degenerate = np.asarray(hull.stations.degenerate)
        assert np.all(ref["stations"]["degenerate"] == degenerate)
        problem = np.asarray(hull.stations.problem)
        assert np.all(ref["stations"]["problem"] == problem)
        if not (ref["stations"]["feasible"].all() and problem.max() == 0):
            continue
        close(hull.fits.control_points, ref["fit_control_points"], rtol=0, atol=ATOL)
        close(hull.surface.control_points, ref["surface_control_points"], rtol=0, atol=ATOL)
        close(hull.station_v, ref["station_v"], rtol=0, atol=1e-10)
        compared += 1
    assert compared >= 1, "no perturbed design reached the full comparison"


def test_patrol_boat_near_fold_sac_converges(patrol_hull):
    p = dataclasses.replace(
        dh.presets.patrol_boat(), displacement=46.667234742739694, lcb=7.402505429383147,
        x_max=7.639022144641172, sac_angle_aft=17.011564205753416,
        sac_angle_fore=32.02747117269181,
    )
    ref = reference_design(p)
    assert ref["sac"]["converged"] and ref["sac_realistic"]
    assert np.max(np.abs(ref["sac"]["residual"])) < 1e-14
    hull = dh.design(p, throw=False)
    cp = np.asarray(hull.sac.control_points)
    np.testing.assert_allclose(cp, ref["sac_control_points"], rtol=0, atol=ATOL)
    assert np.max(np.abs(np.asarray(hull.sac.residual))) < 1e-14
    assert bool(hull.sac.converged), f"status {int(hull.status)}"


def test_closed_stem_is_feasible_whatever_the_rounding(sailing_hull):
    p = dataclasses.replace(
        dh.presets.sailing_ship(), awp=70.77549658607506, lcf=8.984843051075295,
        wl_angle_aft=67.64951839136809, wl_angle_fore=36.43479884943916,
    )
    ref = reference_design(p)
    assert ref["stations"]["halfbreadth"][-1] == 0.0 and ref["stations"]["problem"][-1] == 0
    hull = dh.design(p, throw=False)
    assert bool(hull.stations.degenerate[-1])
    assert int(hull.stations.problem[-1]) == 0, (
        f"stem half-breadth {float(hull.stations.halfbreadth[-1]):.3g} m, status {int(hull.status)}"
    )


FAIR = dh.DesignOptions(curves="fair")  # sections="auto": flat sections


@pytest.mark.parametrize("preset", [
    "patrol_boat", "sailing_ship", "fuller sailing_ship", "fuller patrol_boat", "shallower patrol_boat",
    pytest.param("eq17 patrol_boat", marks=pytest.mark.slow),  # a program of its own to compile
])
def test_reference_agrees_on_fair_curves(preset):
    """curves='fair': the reference's least-distance NNLS + active-set KKT and brentq station
    bounds give the same SAC and waterline, stations and fits; for `conftest.fuller_preset`'s
    variants also its SAC and waterline solved together (`benchmarks.reference.fair.fair_joint`);
    for `conftest.shallower_patrol_boat`, its flattened sections
    (`benchmarks.reference.sections`, the fair curves' default) too; with
    ``sections="eq17"`` (with --slow), the patrol boat with 5 % more displacement and less
    draught, whose curves are solved together to keep Eq. (17)'s stations buildable."""
    name = preset.split()[-1]
    options = FAIR
    if preset.startswith("shallower"):
        p = shallower_patrol_boat()
    elif preset.startswith("eq17"):
        base = dh.presets.patrol_boat()
        p = dataclasses.replace(base, displacement=1.05 * float(base.displacement), draught=0.95 * float(base.draught))
        options = dh.DesignOptions(curves="fair", sections="eq17")
    else:
        p = fuller_preset(name) if preset.startswith("fuller") else getattr(dh.presets, name)()
    hull = dh.design(p, options, throw=False)
    ref = reference_design(p, options)
    assert ref["sac"]["converged"] and ref["waterline"]["converged"]
    assert bool(hull.sac.converged) and bool(hull.waterline.converged)
    assert np.all(ref["stations"]["feasible"] == np.asarray(hull.stations.feasible))
    for what, ours, theirs in (
        ("SAC control points", hull.sac.control_points, ref["sac_control_points"]),
        ("waterline control points", hull.waterline.control_points, ref["wl_control_points"]),
        ("station fit control points", hull.fits.control_points, ref["fit_control_points"]),
    ):
        np.testing.assert_allclose(np.asarray(ours), theirs, rtol=0, atol=1e-8, err_msg=what)
    np.testing.assert_allclose(np.asarray(hull.stations.flattening), ref["stations"]["flattening"], atol=1e-9)


def test_feasibility_bound_admits_what_fair_curves_build_and_refuses_a_deck_too_narrow():
    """`benchmarks/feasibility_bound.py`'s linear programme (any SAC and waterline in the
    fair curves' space meeting Table 1 with every station buildable) is feasible for the
    presets, also with one widest point of the waterline (``one_widest``), and for
    `conftest.fuller_preset`'s variants, which fair curves build (tests/test_fair.py), and
    infeasible for the patrol boat with a deck 25 % narrower (fair curves refuse it at 15 %
    already, ``test_fair_waterline_stays_inside_the_deckline``: one widest point), with any
    section shape (``sections="rectangle"``) at 40 %. With 15 % less draught Eq. (17)'s
    stations leave no such pair of curves; ``sections="flat"``'s, which fair curves build
    at 10 % (`conftest.shallower_patrol_boat` in tests/test_fair.py), and sections filling
    their box would."""
    from benchmarks.feasibility_bound import buildable
    from benchmarks.reference.pipeline import as_numpy

    opts = dh.DesignOptions(curves="fair")
    args = (opts.curve_ctrl, *opts.station_q, opts.n_stations)
    for name in ("patrol_boat", "sailing_ship"):
        assert buildable(as_numpy(getattr(dh.presets, name)()), *args)
        assert buildable(as_numpy(getattr(dh.presets, name)()), *args, one_widest=True)
        assert buildable(as_numpy(fuller_preset(name)), *args)
    base = dh.presets.patrol_boat()
    deck = base.deckline_halfbreadth

    def narrow(scale):
        return as_numpy(dataclasses.replace(base, deckline_halfbreadth=dh.Profile(deck.x, scale * deck.value)))

    assert not buildable(narrow(0.85), *args, one_widest=True)
    assert not buildable(narrow(0.75), *args)
    assert buildable(narrow(0.75), *args, sections="rectangle")
    assert not buildable(narrow(0.6), *args, sections="rectangle")
    shallow = as_numpy(dataclasses.replace(base, draught=0.85 * float(base.draught)))
    assert not buildable(shallow, *args)
    assert buildable(shallow, *args, sections="flat") and buildable(shallow, *args, sections="rectangle")
    with pytest.raises(ValueError, match="sections='box'"):
        buildable(shallow, *args, sections="box")
