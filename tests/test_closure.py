import dataclasses
import functools
import logging

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffhull as dh
from conftest import perturbed
from diffhull._closure import surface_deviation

OPTS = dh.DesignOptions()
"""The presets' closure at the default sizes: the session fixtures' compiled design (closure's
options do not enter it) and hydrostatics."""

SMALL = dh.DesignOptions(n_stations=8, n_ctrl=6, n_samples_under=12, n_samples_above=6,
                         tolerance=1.0, closure=True, closure_max_steps=20)
"""Small sizes that no other test compiles: one compiled design and hydrostatics for every
eager design below; each test that designs at these sizes uses `closed_small` first."""


class _Messages(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


@pytest.fixture(scope="module")
def closed_small():
    """The eager closed sailing ship at `SMALL` sizes, and the XLA compilations logged while
    it was designed, after an open design of the same sizes (before any other closed design
    at these sizes: the tests that use them take this fixture)."""
    p = dh.presets.sailing_ship()
    dh.design(p, dataclasses.replace(SMALL, closure=False), throw=False)
    log, logger = _Messages(), logging.getLogger("jax")
    logger.addHandler(log)
    try:
        with jax.log_compiles():
            hull = dh.design(p, SMALL, throw=False)
    finally:
        logger.removeHandler(log)
    return hull, [m for m in log.messages if "XLA compilation of" in m]


@functools.lru_cache(maxsize=None)
def _traced(opts):
    """One jitted design per options (the nan case reuses the converged case's program)."""
    return jax.jit(lambda q: dh.design(q, opts, throw=False))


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


def test_closure_on_randomised_designs(closed_small):
    base = dh.presets.sailing_ship()
    rng = np.random.default_rng(9)
    closed = 0
    for _ in range(5):
        p = perturbed(base, rng, 0.02)
        hull = dh.design(p, SMALL, throw=False)
        if int(hull.status) != dh.STATUS.successful:
            continue
        dev = np.asarray(surface_deviation(p, dh.hydrostatics(hull)))
        assert np.all(np.abs(dev) <= 1e-6)
        closed += 1
    assert closed >= 2


@pytest.mark.parametrize("case", ["converges", pytest.param("too_few_steps", marks=pytest.mark.slow), "nan_input"])
def test_eager_closure_equals_the_traced_fixed_point(case, closed_small):
    """`design` called eagerly iterates the closure from Python (`_design_on_host`); under
    jit it is optimistix's fixed point. Same steps, same stopping rule: same hull. The case
    that runs out of steps has a fixed-point program of its own (`closure_max_steps` is
    static), so it is --slow; the eager run-out case is checked by the test below."""
    p = dh.presets.sailing_ship()
    opts = dataclasses.replace(SMALL, closure_max_steps=2) if case == "too_few_steps" else SMALL
    if case == "nan_input":
        p = dataclasses.replace(p, awp=jnp.full_like(p.awp, np.nan))
    eager = closed_small[0] if case == "converges" else dh.design(p, opts, throw=False)
    traced = _traced(opts)(p)
    expected = {"converges": dh.STATUS.successful, "too_few_steps": dh.STATUS.closure_failed,
                "nan_input": dh.STATUS.invalid_input}[case]
    assert int(eager.status) == int(traced.status) == expected
    for a, b in zip(jax.tree_util.tree_leaves(eager), jax.tree_util.tree_leaves(traced)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-11, atol=1e-12)
    if case == "converges":
        dev = np.asarray(surface_deviation(p, dh.hydrostatics(eager)))
        assert np.all(np.abs(dev) <= 1e-9)


def test_closure_that_runs_out_of_steps_is_named(closed_small):
    """Two fixed-point steps do not close the sailing ship: the eager design (the shared
    programs of `closed_small`'s sizes) has status closure_failed, and with ``throw`` its
    error names the closure and its option."""
    p = dh.presets.sailing_ship()
    opts = dataclasses.replace(SMALL, closure_max_steps=2)
    assert int(dh.design(p, opts, throw=False).status) == dh.STATUS.closure_failed
    with pytest.raises(dh.DesignError, match="closure did not converge.*closure_max_steps"):
        dh.design(p, opts)


def test_open_and_closed_designs_share_one_compiled_design(closed_small):
    """`_stages` does not read the closure's options, so an eager closed design after an
    open one of the same sizes compiles no second design program."""
    hull, compiled = closed_small
    assert any("_surface_hydrostatics" in m for m in compiled)  # the log is captured
    assert not any("_stages" in m for m in compiled), compiled
    assert int(hull.status) == dh.STATUS.successful
