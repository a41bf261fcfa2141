"""Sweeps: chunked, sharded, failures masked; designs of experiments."""

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffhull as dh

LCB_LIMIT = 9.49
CHUNK = 2  # one chunk size for every sweep below: one compilation of each program


def _strict(hull, h):
    """An objective that refuses bad input (eqx.error_if, as the resistance functions do):
    a non-finite or tiny displacement, or an LCB beyond ``LCB_LIMIT``, the range it is
    valid for (so that a successful design can trip it too). The wetted area."""
    import equinox as eqx

    bad = ~jnp.isfinite(h.displacement) | (h.displacement < 1.0) | (hull.params.lcb > LCB_LIMIT)
    return eqx.error_if(h.wetted_area, bad, "strict objective: bad hull")


def test_sweep_equals_a_loop_and_masks_failures():
    base = dh.presets.sailing_ship()
    lcbs = [9.47, 30.0, 9.50, float("nan"), 9.44]
    res = dh.sweep(dh.batch(base, lcb=lcbs), chunk_size=CHUNK, progress=False)  # 3 chunks, the last padded
    assert res.status.shape == (5,)
    assert res.status[1] != 0 and res.status[3] == dh.STATUS.invalid_input
    for i in (1, 3):
        assert np.isnan(res.hydrostatics.displacement[i]) and np.isnan(res.max_fit_distance[i])
    for i in (0, 2, 4):
        assert res.status[i] == 0
        one = dh.hydrostatics(dh.design(dataclasses.replace(base, lcb=lcbs[i])))
        for name in ("displacement", "lcb", "kmt", "wetted_area"):
            assert getattr(res.hydrostatics, name)[i] == pytest.approx(float(getattr(one, name)), rel=1e-12)
    cols = res.to_dict()
    assert {"status", "displacement", "kmt", "max_fit_distance"} <= set(cols)
    assert all(np.shape(v) == (5,) for v in cols.values())


def test_sweep_objective_with_checks_survives_failed_designs():
    """An objective that refuses bad input is not tripped by the failed designs of a batch,
    nor by a chunk of failures only; its real errors still raise."""
    import equinox as eqx

    base = dh.presets.sailing_ship()
    # chunks of two: [ok, failed] mixed, [failed, failed] failures only, [ok, padding]
    lcbs = [9.47, 30.0, float("nan"), 30.0, 9.44]
    res = dh.sweep(dh.batch(base, lcb=lcbs), objective=_strict, chunk_size=CHUNK, progress=False)
    assert res.status[1] != 0 and res.status[3] != 0 and res.status[2] == dh.STATUS.invalid_input
    assert res.status[0] == 0 and res.status[4] == 0
    assert np.all(np.isnan(res.objective[[1, 2, 3]]))
    np.testing.assert_allclose(res.objective[[0, 4]], res.hydrostatics.wetted_area[[0, 4]], rtol=1e-14)
    # real errors still raise: a successful design (9.50) past the objective's limit (the
    # plain sweep's program of the test above)
    assert dh.sweep(dh.batch(base, lcb=[9.47, 9.50]), chunk_size=CHUNK, progress=False).status.tolist() == [0, 0]
    with pytest.raises(eqx.EquinoxRuntimeError, match="strict objective"):
        dh.sweep(dh.batch(base, lcb=[9.47, 9.50]), objective=_strict, chunk_size=CHUNK, progress=False)


def test_sweep_objective_and_gradient():
    """The sweep's reverse-mode gradient of the objective against central differences of
    the sweep's objective (the program of the test above: no second gradient program; the
    comparison with `jax.grad` of one design, to 1e-9, is the --slow test below)."""
    base = dh.presets.sailing_ship()
    res = dh.sweep(dh.batch(base, lcb=[9.46, 9.48]), objective=_strict, gradient=True,
                   chunk_size=CHUNK, progress=False)
    assert np.all(res.status == 0)
    assert res.objective[1] == pytest.approx(float(res.hydrostatics.wetted_area[1]), rel=1e-14)
    names = ("lcb", "awp", "displacement")
    at = {name: float(getattr(base, name)) for name in names}
    at["lcb"] = 9.48
    rows, steps = [], []
    for name in names:
        step = 1e-6 * abs(at[name])
        steps.append(step)
        rows += [dict(at, **{name: at[name] + step}), dict(at, **{name: at[name] - step})]
    fd = dh.sweep(dh.batch(base, **{n: [r[n] for r in rows] for n in names}), objective=_strict,
                  chunk_size=CHUNK, progress=False)
    assert np.all(fd.status == 0)
    for k, name in enumerate(names):
        want = (fd.objective[2 * k] - fd.objective[2 * k + 1]) / (2 * steps[k])
        assert abs(want) > 1e-3
        assert getattr(res.gradient, name)[1] == pytest.approx(want, rel=1e-7)  # measured 3e-9
    assert "d_objective/dlcb" in res.to_dict()
    with pytest.raises(ValueError, match="gradient=True needs an objective"):
        dh.sweep(dh.batch(base, lcb=[9.46]), gradient=True)
    with pytest.raises(ValueError, match="leading"):
        dh.sweep(base)


@pytest.mark.slow
def test_sweep_gradient_equals_jax_grad_of_one_design():
    """The sweep's gradient equals `jax.grad` of one design to 1e-9 (two gradient programs
    to compile, about 55 s; the default test above checks it against central differences)."""
    base = dh.presets.sailing_ship()
    obj = lambda hull, h: h.wetted_area  # noqa: E731
    res = dh.sweep(dh.batch(base, lcb=[9.46, 9.48]), objective=obj, gradient=True, progress=False)
    g = jax.grad(lambda p: dh.hydrostatics(dh.design(p, throw=False)).wetted_area)(
        dataclasses.replace(base, lcb=9.48))
    assert res.objective[1] == pytest.approx(float(res.hydrostatics.wetted_area[1]), rel=1e-14)
    for name in ("lcb", "awp", "displacement"):
        assert getattr(res.gradient, name)[1] == pytest.approx(float(getattr(g, name)), rel=1e-9)


def test_sweep_shards_across_devices():
    """A sweep sharded over four CPU devices (a new process) equals this process's sweep on
    one device (the plain sweep's program of the tests above), and its chunks come back
    sharded over all four."""
    script = textwrap.dedent("""
        import json, jax, jax.numpy as jnp, numpy as np
        import diffhull as dh
        from diffhull._sweep import _chunk_fn
        from jax.sharding import Mesh, NamedSharding, PartitionSpec
        assert len(jax.devices()) == 4, jax.devices()
        batch = dh.batch(dh.presets.sailing_ship(), lcb=jnp.linspace(9.44, 9.50, 6))
        sharded = dh.sweep(batch, hydrostatics=False, chunk_size=4, progress=False)
        sh = NamedSharding(Mesh(np.array(jax.devices()), ("design",)), PartitionSpec("design"))
        chunk = jax.device_put(jax.tree_util.tree_map(lambda x: x[:4], batch), sh)
        out = _chunk_fn(dh.DesignOptions(), False, None, False)(chunk)
        assert len(out["status"].sharding.device_set) == 4
        print("SHARDED " + json.dumps({"status": sharded.status.tolist(),
                                       "max_fit_distance": sharded.max_fit_distance.tolist()}))
    """)
    # the suite's XLA flags (conftest: optimisation level 0) and four CPU devices
    flags = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip()
    env = dict(os.environ, XLA_FLAGS=flags, JAX_PLATFORMS="cpu")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = next(line for line in proc.stdout.splitlines() if line.startswith("SHARDED "))
    sharded = json.loads(line.removeprefix("SHARDED "))
    single = dh.sweep(dh.batch(dh.presets.sailing_ship(), lcb=jnp.linspace(9.44, 9.50, 6)),
                      chunk_size=CHUNK, progress=False)
    assert sharded["status"] == single.status.tolist() and 0 in sharded["status"]
    np.testing.assert_allclose(sharded["max_fit_distance"], single.max_fit_distance, rtol=1e-12)


@pytest.mark.parametrize("method", ["sobol", "lhs"])
def test_design_of_experiments(method):
    base = dh.presets.patrol_boat()
    ranges = {"lcb": (7.3, 7.5), "x_max": (7.5, 7.8)}
    batch = dh.design_of_experiments(base, ranges, 16, method=method, seed=3)
    for name, (lo, hi) in ranges.items():
        v = np.asarray(getattr(batch, name))
        assert v.shape == (16,) and np.all((v >= lo) & (v <= hi))
        # both fill the range evenly: one point in each of 16 equal bins (LHS by
        # construction, the scrambled Sobol' base-2 net too)
        assert sorted(np.floor((v - lo) / (hi - lo) * 16).astype(int).tolist()) == list(range(16))
    assert np.all(np.asarray(batch.displacement) == float(base.displacement))
    assert np.asarray(batch.centreline.value).shape == (16,) + np.shape(base.centreline.value)
    with pytest.raises(ValueError, match="'beam' is not a scalar field"):
        dh.design_of_experiments(base, {"beam": (1, 2)}, 4)
    with pytest.raises(ValueError, match="low < high"):
        dh.design_of_experiments(base, {"lcb": (2, 1)}, 4)


def test_batch_repeats_the_base_and_sets_the_columns():
    """`dh.batch`: every leaf of the base on a new leading axis, the columns set, equal to
    stacking the designs one by one; bad columns refused by name."""
    base = dh.presets.patrol_boat()
    got = dh.batch(base, lcb=[7.3, 7.4, 7.5], awp=np.array([30.0, 31.0, 32.0]))
    one_by_one = [dataclasses.replace(base, lcb=lcb, awp=awp) for lcb, awp in ((7.3, 30.0), (7.4, 31.0), (7.5, 32.0))]
    want = jax.tree_util.tree_map(lambda *xs: jnp.stack([jnp.asarray(x, float) for x in xs]), *one_by_one)
    for a, b in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want), strict=True):
        assert a.shape == b.shape and a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="'beam' is not a scalar field"):
        dh.batch(base, beam=[1.0, 2.0])
    with pytest.raises(ValueError, match="different lengths: {'lcb': 2, 'awp': 3}"):
        dh.batch(base, lcb=[7.3, 7.4], awp=[30.0, 31.0, 32.0])
    with pytest.raises(ValueError, match=r"column 'lcb' has shape \(\)"):
        dh.batch(base, lcb=7.3)
    with pytest.raises(ValueError, match="at least one column"):
        dh.batch(base)
    with pytest.raises(TypeError, match="base must be a HullParameters"):
        dh.batch({"lcb": 7.3}, lcb=[7.3])
