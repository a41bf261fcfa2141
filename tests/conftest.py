import atexit
import dataclasses
import os
import shutil
import tempfile

import jax
import numpy as np
import pytest

import diffhull as dh

jax.config.update("jax_enable_x64", True)

# The CLI tests call `main()`, which turns on JAX's persistent compilation cache for the
# whole test process (and the CLI subprocesses inherit it): point it at a fresh folder
# per run, so that the tests neither write into the user's ~/.cache nor run faster or
# slower depending on what an earlier run left there.
if "DIFFHULL_CACHE_DIR" not in os.environ:
    _CACHE = tempfile.mkdtemp(prefix="diffhull-test-cache-")
    os.environ["DIFFHULL_CACHE_DIR"] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, True)


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False, help="run slow tests")


SLOW = False
"""True under --slow (read by the fuzz tests when they are collected)."""


def pytest_configure(config):
    global SLOW
    SLOW = bool(config.getoption("--slow"))


def pytest_collection_modifyitems(config, items):
    if config.getoption("--slow"):
        return
    skip = pytest.mark.skip(reason="slow test: run with --slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def patrol_hull():
    return dh.design(dh.presets.patrol_boat(), throw=False)


@pytest.fixture(scope="session")
def sailing_hull():
    return dh.design(dh.presets.sailing_ship(), throw=False)


@pytest.fixture(scope="session", params=["patrol_boat", "sailing_ship"])
def preset_hull(request, patrol_hull, sailing_hull):
    return {"patrol_boat": patrol_hull, "sailing_ship": sailing_hull}[request.param]


def perturbed(params: dh.HullParameters, rng: np.random.Generator, rel: float) -> dh.HullParameters:
    """Table 1 scalars scaled by independent factors in [1 - rel, 1 + rel]; ends kept at 0."""
    changes = {}
    for name in ("displacement", "lcb", "x_max", "sac_angle_aft", "sac_angle_fore", "awp",
                 "lcf", "wl_angle_aft", "wl_angle_fore"):
        changes[name] = float(getattr(params, name)) * (1 + rel * rng.uniform(-1, 1))
    return dataclasses.replace(params, **changes)
