import os

# The tests check values, not speed, and most of their time is XLA compiling programs that
# run once: compile them at LLVM optimisation level 0 (a whole-pipeline gradient test: 40 s
# -> 25 s) and with XLA:CPU's older kernel emitters, which emit the many small kernels of
# these programs faster (the whole suite in place, one run each: 927 s -> 550 s). Set before
# JAX starts its CPU backend; a flag given in XLA_FLAGS is kept.
TEST_XLA_FLAGS = {"xla_backend_optimization_level": "0", "xla_cpu_use_fusion_emitters": "false"}
for _flag, _value in TEST_XLA_FLAGS.items():
    if _flag not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + f" --{_flag}={_value}").strip()

import atexit
import dataclasses
import gc
import shutil
import sys
import tempfile
from pathlib import Path

import jax
import numpy as np
import pytest

import diffhull as dh

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # benchmarks/ (the reference implementation) is not installed
    sys.path.insert(0, str(ROOT))

# One persistent compilation cache for the whole run, shared by the pytest-xdist workers:
# a program one worker compiled (a preset's design, its hydrostatics) is read, not compiled
# again, by the other worker and by a worker whose in-memory caches the teardown below
# emptied. A size limit turns on JAX's file lock around every read and write (filelock), so
# no worker reads another's half-written entry. A fresh folder per run, so that the tests
# neither write into the user's ~/.cache nor run faster or slower depending on what an
# earlier run left there; the CLI tests' `main()` and their subprocesses use it too.
if "DIFFHULL_CACHE_DIR" not in os.environ:
    _CACHE = tempfile.mkdtemp(prefix="diffhull-test-cache-")
    os.environ["DIFFHULL_CACHE_DIR"] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, True)
if os.environ["DIFFHULL_CACHE_DIR"].lower() != "off":  # the CLI's way to turn it off
    jax.config.update("jax_compilation_cache_dir", os.environ["DIFFHULL_CACHE_DIR"])
    jax.config.update("jax_compilation_cache_max_size", 8 << 30)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def _mapped_regions() -> int:
    try:
        with open("/proc/self/maps") as fh:
            return sum(1 for _ in fh)
    except OSError:  # not Linux
        return 0


def _map_limit() -> int:
    try:
        with open("/proc/sys/vm/max_map_count") as fh:
            return int(fh.read())
    except (OSError, ValueError):
        return 65530


MAP_BUDGET = _map_limit() // 2
"""Every program XLA:CPU compiles keeps a few memory mappings of its machine code for as
long as JAX's caches hold it; the whole suite in one process compiles enough of them to
pass the kernel's ``vm.max_map_count`` (65530 by default), where the next compilation
crashes the process. Past half of it, a test's teardown empties JAX's caches."""


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):
    if _mapped_regions() > MAP_BUDGET:
        jax.clear_caches()
        gc.collect()


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False, help="run slow tests")


SLOW = False
"""True under --slow (read by the fuzz tests when they are collected)."""


def pytest_configure(config):
    global SLOW
    SLOW = bool(config.getoption("--slow"))


WORKER_GROUPS = {"test_reference.py": "test_fair.py"}
"""Modules that run on one pytest-xdist worker, after the module they are mapped to:
tests/test_reference.py designs the fair hulls whose programs tests/test_fair.py compiled."""

HEAVIEST_FIRST = ("test_fair.py", "test_michell.py", "test_sweep.py", "test_fit_loft.py",
                  "test_robustness.py", "test_hydrostatics.py", "test_hydro_gradients.py",
                  "test_design.py", "test_closure.py")
"""The worker groups that take longest (``--durations``), sent to the workers first, so
that the short ones at the end even out the two workers' loads; the rest follow in
collection order."""


def pytest_collection_modifyitems(config, items):
    # --dist loadgroup (pyproject.toml): one worker per group, the groups in this order
    def group(item):
        return WORKER_GROUPS.get(item.path.name, item.path.name)

    for item in items:
        item.add_marker(pytest.mark.xdist_group(group(item)))
    rank = {name: i for i, name in enumerate(HEAVIEST_FIRST)}
    items.sort(key=lambda item: rank.get(group(item), len(rank)))  # stable: modules keep their order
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


def fuller_preset(name: str) -> dh.HullParameters:
    """A fuller preset: the patrol boat with 20 % more displacement, the sailing ship with
    10 % more and 5 % less draught. Under curves='fair' the waterline for the SAC alone
    leaves a station unbuildable, and the SAC and waterline are solved together (the patrol
    boat's stations flattening)."""
    p = getattr(dh.presets, name)()
    more, less = (1.1, 0.95) if name == "sailing_ship" else (1.2, 1.0)
    return dataclasses.replace(p, displacement=more * float(p.displacement), draught=less * float(p.draught))


def shallower_patrol_boat() -> dh.HullParameters:
    """The patrol boat with 10 % less draught: under curves='fair' no waterline keeps every
    station of Eq. (17) buildable; with sections='flat' the fuller stations flatten."""
    p = dh.presets.patrol_boat()
    return dataclasses.replace(p, draught=0.9 * float(p.draught))


def steep_deck_patrol_boat() -> dh.HullParameters:
    """The patrol boat with a 75° deck angle over a deckline 1.3× wider: the waterline and
    deck tangents of many stations do not meet between C1 and C2. The preset's profile
    nodes are kept, so its programs (same structure) are reused."""
    p = dh.presets.patrol_boat()
    deck, angle = p.deckline_halfbreadth, p.deck_angle
    return dataclasses.replace(
        p,
        deck_angle=dh.Profile(np.asarray(angle.x), np.full(np.shape(angle.value), 75.0)),
        deckline_halfbreadth=dh.Profile(np.asarray(deck.x), 1.3 * np.asarray(deck.value)),
    )
