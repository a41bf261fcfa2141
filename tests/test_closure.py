import dataclasses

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
