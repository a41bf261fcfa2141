"""Feasibility checks, conditioning warnings, sweeps over infeasible designs, and fuzzing."""

import dataclasses
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import conftest
import diffhull as dh
from diffhull._params import PROFILE_FIELDS, SCALAR_FIELDS

NAMES = SCALAR_FIELDS + PROFILE_FIELDS + ("options.n_ctrl",)


def _names_a_parameter(text: str) -> bool:
    return any(name in text for name in NAMES)


@pytest.mark.parametrize("preset", ["patrol_boat", "sailing_ship"])
def test_presets_pass_check(preset):
    assert dh.check(getattr(dh.presets, preset)()) == []


@pytest.mark.parametrize(
    "changes, names, needle",
    [
        (dict(lcb=20.0), ("lcb", "lwl"), "0 < lcb < lwl = 16.7"),
        (dict(x_max=-1.0), ("x_max", "lwl"), "x_max = -1"),
        (dict(awp=0.0), ("awp",), "> 0"),
        (dict(sac_angle_fore=90.0), ("sac_angle_fore",), "-90 < angle < 90"),
        (dict(wl_halfbreadth_aft=-0.1), ("wl_halfbreadth_aft",), ">= 0"),
        (dict(sac_area_fore=0.5), ("sac_area_fore", "wl_halfbreadth_fore"), "zero breadth"),
        (dict(displacement=80.0), ("displacement", "awp", "draught", "centreline"), "S < T_n * B"),
        (dict(awp=1000.0), ("awp", "lwl", "wl_angle_aft", "wl_angle_fore", "wl_halfbreadth_aft",
                           "wl_halfbreadth_fore"), "awp = 1000"),
        (dict(draught=2.5), ("deckline_height", "draught"), "deck above the waterline"),
        (dict(sac_area_aft=6.0), ("sac_area_aft", "wl_halfbreadth_aft", "draught", "deadrise_angle"),
         "a station needs S < 2b*T_n - k*b^2"),
        (dict(deadrise_angle=dh.Profile([0.0], [95.0])), ("deadrise_angle",), "in [0, 90) deg"),
        (dict(deck_angle=dh.Profile([0.0, 0.5, 0.4], [90.0, 90, 90])), ("deck_angle.x",), "strictly increasing"),
        (dict(displacement=jnp.inf), ("displacement",), "must be finite"),
        (dict(centreline=dh.Profile([0.0, 1.0], [0.0, jnp.nan])), ("centreline.value",), "finite"),
    ],
)
def test_check_names_each_rule(changes, names, needle):
    p = dataclasses.replace(dh.presets.patrol_boat(), **changes)
    problems = dh.check(p)
    assert problems, changes
    hit = [pr for pr in problems if pr.parameters == names]
    assert hit, [str(pr) for pr in problems]
    assert needle in hit[0].message, hit[0].message
    # and design refuses it too, with an error that names a parameter
    with pytest.raises(dh.DesignError) as info:
        dh.design(p)
    assert _names_a_parameter(str(info.value)), str(info.value)


def test_check_reports_every_problem_at_once():
    p = dataclasses.replace(dh.presets.patrol_boat(), lcb=-1.0, lcf=30.0, sac_area_aft=-2.0)
    named = {pr.parameters[0] for pr in dh.check(p)}
    assert {"lcb", "lcf", "sac_area_aft"} <= named


def test_check_reports_stage_failures_of_a_design_in_range():
    # in range, but each curve needs its own realistic root: both are reported
    p = dataclasses.replace(dh.presets.patrol_boat(), displacement=30.0, lcf=9.5)
    problems = dh.check(p)
    text = "\n".join(map(str, problems))
    assert "SAC" in text and "waterline" in text, text
    assert all(pr.parameters for pr in problems)


def test_check_lists_every_infeasible_station():
    p = dataclasses.replace(dh.presets.sailing_ship(), deadrise_angle=dh.Profile([0.0], [40.0]))
    problems = dh.check(p)
    assert len(problems) > 1 and all("station" in pr.message for pr in problems)
    assert all("deadrise_angle" in pr.parameters for pr in problems)


def test_conditioning_warning_near_the_fold():
    # SPEC trap 4: the patrol boat sits near the end of its realistic SAC branch; with
    # x_max 0.5 % larger the Jacobian's condition number passes the warning threshold
    base = dh.presets.patrol_boat()
    assert float(dh.design(base).sac.jacobian_condition) < dh._check.CONDITION_WARN  # no warning
    near = dataclasses.replace(base, x_max=float(base.x_max) * 1.005)
    with pytest.warns(dh.ConditioningWarning, match="SAC system's Jacobian has condition number"):
        hull = dh.design(near, throw=False)
    assert bool(hull.sac.realistic) and float(hull.sac.jacobian_condition) > dh._check.CONDITION_WARN


def test_vmap_sweep_survives_infeasible_designs():
    base = dh.presets.sailing_ship()
    opts = dh.DesignOptions()
    lcbs = jnp.array([9.47, 30.0, 9.50, jnp.nan, 9.44])
    batch = jax.vmap(lambda v: dataclasses.replace(base, lcb=v))(lcbs)
    hulls = jax.vmap(lambda p: dh.design(p, opts, throw=False))(batch)
    status = np.asarray(hulls.status)
    assert status[1] != dh.STATUS.successful and status[3] == dh.STATUS.invalid_input
    for i in (0, 2, 4):
        assert status[i] == dh.STATUS.successful
        one = dh.design(dataclasses.replace(base, lcb=float(lcbs[i])), opts)
        np.testing.assert_allclose(hulls.surface.control_points[i], one.surface.control_points, atol=1e-10)
        assert np.all(np.isfinite(hulls.surface.control_points[i]))
    with pytest.raises(Exception, match="SAC|parameter"):  # with throw=True the batch raises
        jax.vmap(lambda p: dh.design(p, opts))(batch).surface.control_points.block_until_ready()


# ---------------------------------------------------------------------------------------
# fuzzing: either a valid hull that meets its constraints, or a DesignError naming a parameter

def _residuals(hull):
    from diffhull._curves import area_and_moment
    from diffhull._sac import SAC_DEGREE, SAC_KNOTS
    from diffhull._waterline import WL_DEGREE, WL_KNOTS

    p = hull.params
    a_s, m_s = area_and_moment(hull.sac.control_points, SAC_KNOTS, SAC_DEGREE)
    a_w, m_w = area_and_moment(hull.waterline.control_points, WL_KNOTS, WL_DEGREE)
    return np.array([
        (a_s - p.displacement) / p.displacement,
        (m_s / a_s - p.lcb) / p.lwl,
        (hull.sac.evaluate(0.5)[0] - p.x_max) / p.lwl,
        (2 * a_w - p.awp) / p.awp,
        (m_w / a_w - p.lcf) / p.lwl,
    ], dtype=float)


_grad_cache = {}


def _gradient_is_finite(p, opts):
    key = jax.tree_util.tree_structure(p), tuple(np.shape(x) for x in jax.tree_util.tree_leaves(p))
    if key not in _grad_cache:
        _grad_cache[key] = jax.jit(jax.grad(
            lambda q: jnp.sum(dh.design(q, opts, throw=False).surface.control_points[..., 1])
        ))
    g = _grad_cache[key](p)
    return all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree_util.tree_leaves(g))


def _outcome(p, opts, with_gradient=True):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dh.ConditioningWarning)  # asserted elsewhere
        hull = dh.design(p, opts, throw=False)
    if int(hull.status) == dh.STATUS.successful:
        assert np.all(np.abs(_residuals(hull)) <= 1e-10), _residuals(hull)
        assert float(hull.max_fit_distance) <= opts.tolerance
        assert np.all(np.isfinite(np.asarray(hull.surface.control_points)))
        if with_gradient:
            assert _gradient_is_finite(p, opts)
        return "ok"
    with pytest.raises(dh.DesignError) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore", dh.ConditioningWarning)
        dh.design(p, opts)
    assert _names_a_parameter(str(info.value)), str(info.value)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dh.ConditioningWarning)
        problems = dh.check(p, opts)
    assert problems and all(_names_a_parameter(str(pr)) for pr in problems)
    return "error"


def _neighbourhood(preset, data, rel=0.3):
    """Every float parameter scaled by an independent factor in [1 - rel, 1 + rel]
    (profile nodes move by up to rel of the gap to their nearer neighbour)."""
    base = getattr(dh.presets, preset)()
    f = st.floats(1 - rel, 1 + rel)
    changes = {name: float(getattr(base, name)) * data.draw(f) for name in SCALAR_FIELDS}
    for name in PROFILE_FIELDS:
        prof = getattr(base, name)
        x, v = np.asarray(prof.x).copy(), np.asarray(prof.value)
        for i in range(1, x.size - 1):
            gap = min(x[i] - x[i - 1], x[i + 1] - x[i])
            x[i] += rel * gap * data.draw(st.floats(-1, 1))
        changes[name] = dh.Profile(x, v * np.array([data.draw(f) for _ in v]))
    return dataclasses.replace(base, **changes)


_FUZZ = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
# default: 2 x 120 + 100 draws; --slow: 2 x 4000 + 2000 = 10 000
N_NEAR, N_WIDE = (4000, 2000) if conftest.SLOW else (120, 100)


@pytest.mark.parametrize("preset", ["patrol_boat", "sailing_ship"])
@settings(max_examples=N_NEAR, **_FUZZ)
@given(data=st.data())
def test_fuzz_preset_neighbourhood(preset, data):
    _outcome(_neighbourhood(preset, data), dh.DesignOptions())


@settings(max_examples=N_WIDE, **_FUZZ)
@given(data=st.data())
def test_fuzz_wide_ranges(data):
    u = lambda lo, hi: data.draw(st.floats(lo, hi))  # noqa: E731
    lwl = u(2.0, 300.0)
    draught = lwl * u(0.01, 0.2)
    beam = lwl * u(0.05, 0.5)
    p = dh.HullParameters(
        displacement=lwl * beam * draught * u(0.05, 1.2),
        lcb=lwl * u(-0.1, 1.1),
        x_max=lwl * u(-0.1, 1.1),
        sac_angle_aft=u(-30.0, 89.0),
        sac_angle_fore=u(-30.0, 89.0),
        lwl=lwl,
        awp=lwl * beam * u(0.2, 1.2),
        lcf=lwl * u(-0.1, 1.1),
        wl_angle_aft=u(-30.0, 89.0),
        wl_angle_fore=u(-30.0, 89.0),
        draught=draught,
        sac_area_aft=data.draw(st.sampled_from([0.0, beam * draught * u(0.0, 1.0)])),
        sac_area_fore=0.0,
        wl_halfbreadth_aft=data.draw(st.sampled_from([0.0, beam / 2 * u(0.0, 1.0)])),
        wl_halfbreadth_fore=0.0,
        centreline=dh.Profile([0.0, 0.5, 1.0], [draught * u(0, 0.8), draught * u(-0.1, 0.5), draught * u(0, 0.8)]),
        deadrise_angle=dh.Profile([0.0, 1.0], [u(-5.0, 60.0), u(-5.0, 60.0)]),
        deckline_halfbreadth=dh.Profile([0.0, 0.5, 1.0], [beam / 2 * u(0, 1.2), beam / 2 * u(0.5, 1.3), beam / 2 * u(0, 0.5)]),
        deckline_height=dh.Profile([0.0, 1.0], [draught * u(0.8, 3.0), draught * u(0.8, 3.0)]),
        deck_angle=dh.Profile([0.0, 1.0], [u(30.0, 150.0), u(30.0, 150.0)]),
    )
    _outcome(p, dh.DesignOptions(), with_gradient=False)


def test_fuzz_success_path_is_exercised():
    # the ±30 % neighbourhood is almost all infeasible (README), so the success branch of
    # `_outcome` is exercised here, where about a third of the draws are feasible
    from conftest import perturbed

    rng = np.random.default_rng(7)
    outcomes = [_outcome(perturbed(dh.presets.patrol_boat(), rng, 0.003), dh.DesignOptions())
                for _ in range(30)]
    assert outcomes.count("ok") >= 5 and outcomes.count("error") >= 1, outcomes
