import dataclasses
import logging

import jax
import numpy as np
import pytest

import diffhull as dh
from conftest import perturbed
from diffhull._closure import surface_deviation

OPTS = dh.DesignOptions(tolerance=1.0)


@pytest.mark.parametrize("preset", ["sailing_ship", "patrol_boat"])
def test_closure_makes_the_surface_meet_the_targets(preset):
    p = getattr(dh.presets, preset)()
    open_ = dh.hydrostatics(dh.design(p, OPTS))
    closed_hull = dh.design(p, dataclasses.replace(OPTS, closure=True))
    closed = dh.hydrostatics(closed_hull)
    before = np.abs(np.asarray(surface_deviation(p, open_)))
    after = np.abs(np.asarray(surface_deviation(p, closed)))
    assert np.all(after <= 1e-6)
    assert np.all(after < before)  # the open surface really is off; closure is not a no-op
    # the curves moved, the user's targets did not
    assert float(closed_hull.params.displacement) == float(p.displacement)
    assert float(closed_hull.curve_params.displacement) != float(p.displacement)


def test_closure_on_randomised_designs():
    base = dh.presets.sailing_ship()
    rng = np.random.default_rng(9)
    closed = 0
    for _ in range(5):
        p = perturbed(base, rng, 0.02)
        hull = dh.design(p, dataclasses.replace(OPTS, closure=True), throw=False)
        if int(hull.status) != dh.STATUS.successful:
            continue
        dev = np.asarray(surface_deviation(p, dh.hydrostatics(hull)))
        assert np.all(np.abs(dev) <= 1e-6)
        closed += 1
    assert closed >= 2


SMALL = dh.DesignOptions(n_stations=7, n_ctrl=6, n_samples_under=12, n_samples_above=6,
                         tolerance=1.0, closure=True)


@pytest.mark.parametrize("case", ["converges", "too_few_steps", "nan_input"])
def test_eager_closure_equals_the_traced_fixed_point(case):
    """`design` called eagerly iterates the closure from Python (`_design_on_host`); under
    jit it is optimistix's fixed point. Same steps, same stopping rule: same hull."""
    p = dh.presets.sailing_ship()
    opts = dataclasses.replace(SMALL, closure_max_steps=2 if case == "too_few_steps" else 20)
    if case == "nan_input":
        p = dataclasses.replace(p, awp=float("nan"))
    eager = dh.design(p, opts, throw=False)
    traced = jax.jit(lambda q: dh.design(q, opts, throw=False))(p)
    expected = {"converges": dh.STATUS.successful, "too_few_steps": dh.STATUS.closure_failed,
                "nan_input": dh.STATUS.invalid_input}[case]
    assert int(eager.status) == int(traced.status) == expected
    for a, b in zip(jax.tree_util.tree_leaves(eager), jax.tree_util.tree_leaves(traced)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-11, atol=1e-12)
    if case == "converges":
        dev = np.asarray(surface_deviation(p, dh.hydrostatics(eager)))
        assert np.all(np.abs(dev) <= 1e-9)


def test_open_and_closed_designs_share_one_compiled_design(caplog):
    """`_stages` does not read the closure's options, so an eager closed design after an
    open one of the same sizes compiles no second design program."""
    p = dh.presets.sailing_ship()
    opts = dataclasses.replace(SMALL, n_stations=8, closure_max_steps=20)  # sizes no other test compiles
    dh.design(p, dataclasses.replace(opts, closure=False), throw=False)
    caplog.set_level(logging.WARNING)
    with jax.log_compiles():
        hull = dh.design(p, opts, throw=False)
    compiled = [r.getMessage() for r in caplog.records if "XLA compilation of" in r.getMessage()]
    assert any("_surface_hydrostatics" in m for m in compiled)  # the log is captured
    assert not any("_stages" in m for m in compiled), compiled
    assert int(hull.status) == dh.STATUS.successful
