"""Sweeps: chunked, sharded, failures masked; designs of experiments."""

import dataclasses
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffhull as dh


def _batch(base, **columns):
    n = len(next(iter(columns.values())))
    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), base)
    return dataclasses.replace(batch, **{k: jnp.asarray(v, float) for k, v in columns.items()})


def test_sweep_equals_a_loop_and_masks_failures():
    base = dh.presets.sailing_ship()
    lcbs = [9.47, 30.0, 9.50, float("nan"), 9.44]
    res = dh.sweep(_batch(base, lcb=lcbs), chunk_size=2, progress=False)  # 3 chunks, the last padded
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
    """An objective that refuses bad input (eqx.error_if, as the resistance functions do)
    is not tripped by the failed designs of a batch, nor by a chunk of failures only."""
    import equinox as eqx

    def strict(hull, h):
        bad = ~jnp.isfinite(h.displacement) | (h.displacement < 1.0)
        return eqx.error_if(h.displacement, bad, "strict objective: bad hull")

    base = dh.presets.sailing_ship()
    lcbs = [9.47, 30.0, float("nan"), 9.44]
    for chunk in (4, 1):  # one mixed chunk; then chunks of one, two of them failed only
        res = dh.sweep(_batch(base, lcb=lcbs), objective=strict, chunk_size=chunk, progress=False)
        assert res.status[1] != 0 and res.status[2] == dh.STATUS.invalid_input
        assert np.isnan(res.objective[1]) and np.isnan(res.objective[2])
        np.testing.assert_allclose(res.objective[[0, 3]], res.hydrostatics.displacement[[0, 3]], rtol=1e-14)
    with pytest.raises(eqx.EquinoxRuntimeError, match="strict objective"):  # real errors still raise
        dh.sweep(_batch(base, lcb=[9.47]), objective=lambda hull, h: strict(hull, h) * 0 + eqx.error_if(
            h.lcb, h.lcb > 0, "strict objective: always"), progress=False)


def test_sweep_objective_and_gradient():
    base = dh.presets.sailing_ship()
    obj = lambda hull, h: h.wetted_area  # noqa: E731
    res = dh.sweep(_batch(base, lcb=[9.46, 9.48]), objective=obj, gradient=True, progress=False)
    g = jax.grad(lambda p: dh.hydrostatics(dh.design(p, throw=False)).wetted_area)(
        dataclasses.replace(base, lcb=9.48))
    assert res.objective[1] == pytest.approx(float(res.hydrostatics.wetted_area[1]), rel=1e-14)
    for name in ("lcb", "awp", "displacement"):
        assert getattr(res.gradient, name)[1] == pytest.approx(float(getattr(g, name)), rel=1e-9)
    assert "d_objective/dlcb" in res.to_dict()
    with pytest.raises(ValueError, match="gradient=True needs an objective"):
        dh.sweep(_batch(base, lcb=[9.46]), gradient=True)
    with pytest.raises(ValueError, match="leading"):
        dh.sweep(base)


def test_sweep_shards_across_devices():
    script = textwrap.dedent("""
        import dataclasses, jax, jax.numpy as jnp, numpy as np
        import diffhull as dh
        from diffhull._sweep import _chunk_fn
        from jax.sharding import Mesh, NamedSharding, PartitionSpec
        assert len(jax.devices()) == 4, jax.devices()
        base = dh.presets.sailing_ship()
        n = 6
        batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), base)
        batch = dataclasses.replace(batch, lcb=jnp.linspace(9.44, 9.50, n))
        # small static sizes: this only checks the sharding, and compiles in a subprocess
        opts = dh.DesignOptions(n_stations=5, n_ctrl=5, n_samples_under=8, n_samples_above=4,
                                projection_steps=1, tolerance=1.0)
        sharded = dh.sweep(batch, opts, hydrostatics=False, chunk_size=4, progress=False)
        single = dh.sweep(batch, opts, hydrostatics=False, chunk_size=4, progress=False,
                          devices=jax.devices()[:1])
        np.testing.assert_array_equal(sharded.status, single.status)
        np.testing.assert_allclose(sharded.max_fit_distance, single.max_fit_distance, rtol=1e-12)
        sh = NamedSharding(Mesh(np.array(jax.devices()), ("design",)), PartitionSpec("design"))
        chunk = jax.device_put(jax.tree_util.tree_map(lambda x: x[:4], batch), sh)
        out = _chunk_fn(opts, False, None, False)(chunk)
        assert len(out["status"].sharding.device_set) == 4
        print("SHARDED-OK", sharded.status.tolist())
    """)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "SHARDED-OK [0, 0, 0, 0, 0, 0]" in proc.stdout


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
