import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffhull as dh
from conftest import perturbed

OPTS = dh.DesignOptions(n_stations=9, n_ctrl=7, fit_iterations=20, tolerance=0.05)


def _scalar(hull):
    """A fixed smooth functional of the surface: weighted sum of its control net."""
    cp = hull.surface.control_points
    w = jnp.sin(jnp.arange(cp.size, dtype=float).reshape(cp.shape))
    return jnp.sum(w * cp)


def _leaves_and_names(params):
    leaves, treedef = jax.tree_util.tree_flatten(params)
    paths = [jax.tree_util.keystr(k) for k, _ in jax.tree_util.tree_flatten_with_path(params)[0]]
    return leaves, treedef, paths


@pytest.mark.parametrize("preset", ["sailing_ship", pytest.param("patrol_boat", marks=pytest.mark.slow)])
def test_grad_matches_central_differences_for_every_float_parameter(preset):
    params = getattr(dh.presets, preset)()
    def f(p):  # the eager design: the compiled design program the other tests here share
        return _scalar(dh.design(p, OPTS, throw=False))

    g = jax.jit(jax.grad(lambda p: _scalar(dh.design(p, OPTS))))(params)
    leaves, treedef, paths = _leaves_and_names(params)
    gl = jax.tree_util.tree_leaves(g)
    checked = 0
    for li, (leaf, gleaf, path) in enumerate(zip(leaves, gl, paths)):
        leaf = np.asarray(leaf)
        for j in np.ndindex(leaf.shape):
            v = float(leaf[j])
            if v == 0.0 and ("sac_area" in path or "wl_halfbreadth" in path or "deckline_halfbreadth.value" in path):
                continue  # closed end: a negative area or breadth is not a hull
            if path.endswith(".x") and v in (0.0, 1.0):
                continue  # a profile's end node: the profile is held constant beyond it (one-sided)
            h = 1e-6 * max(abs(v), 1.0)  # the patrol boat sits near a fold: small steps

            def at(delta):
                new = leaf.copy()
                new[j] = v + delta
                ls = list(leaves)
                ls[li] = new
                return float(f(jax.tree_util.tree_unflatten(treedef, ls)))

            fd = (at(h) - at(-h)) / (2 * h)
            ad = float(np.asarray(gleaf)[j])
            assert np.isfinite(ad), path
            assert ad == pytest.approx(fd, rel=1e-5, abs=1e-6 * max(1.0, abs(fd))), (path, j, ad, fd)
            checked += 1
    assert checked >= 40


def test_jit_equals_eager_and_does_not_retrace():
    p = dh.presets.sailing_ship()
    eager = dh.design(p, OPTS)

    @eqx.debug.assert_max_traces(max_traces=1)
    def run(p):
        return dh.design(p, OPTS).surface.control_points

    jitted = jax.jit(run)
    np.testing.assert_allclose(np.asarray(jitted(p)), np.asarray(eager.surface.control_points), atol=1e-12)
    q = dataclasses.replace(p, displacement=48.5, lcb=9.4)
    out = jitted(q)  # new float values: no retrace (assert_max_traces would raise)
    assert np.all(np.isfinite(np.asarray(out)))


def test_vmap_equals_python_loop():
    base = dh.presets.sailing_ship()
    rng = np.random.default_rng(11)
    ps = [perturbed(base, rng, 0.03) for _ in range(3)]
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *ps)
    out = jax.vmap(lambda p: dh.design(p, OPTS, throw=False))(batch)
    for i, p in enumerate(ps):
        one = dh.design(p, OPTS, throw=False)
        assert int(out.status[i]) == int(one.status)
        np.testing.assert_allclose(np.asarray(out.surface.control_points[i]), np.asarray(one.surface.control_points), atol=1e-10)


def test_nan_input_is_rejected_by_name():
    p = dataclasses.replace(dh.presets.sailing_ship(), lcb=float("nan"))
    with pytest.raises(dh.ParameterError, match="lcb"):
        dh.design(p, OPTS)


def test_infeasible_sac_raises_eagerly_and_under_jit():
    p = dataclasses.replace(dh.presets.sailing_ship(), lcb=1.0)  # centroid far aft of any ship SAC
    with pytest.raises(dh.SACError, match="lcb=1"):
        dh.design(p, OPTS)
    hull = dh.design(p, OPTS, throw=False)
    assert int(hull.status) in (dh.STATUS.sac_unrealistic, dh.STATUS.sac_not_converged)
    with pytest.raises(Exception, match="SAC"):
        jax.block_until_ready(jax.jit(lambda p: dh.design(p, OPTS).surface.control_points)(p))


def test_bad_options_and_shapes_raise_at_trace_time():
    with pytest.raises(ValueError, match="n_ctrl"):
        dh.DesignOptions(n_ctrl=3)
    p = dataclasses.replace(dh.presets.sailing_ship(), lwl=np.array([20.0, 21.0]))
    with pytest.raises(ValueError, match="lwl"):
        dh.design(p)


def test_huge_values_are_a_named_range_error():
    """lwl = 1e308 (finite, but the design's products overflow) is refused by name, eagerly,
    by check() and by the parameter-file reader."""
    from diffhull._paramfile import params_toml, parse_params

    p = dataclasses.replace(dh.presets.patrol_boat(), lwl=1e308)
    with pytest.raises(dh.ParameterError, match=r"lwl: = 1e\+308; allowed: \|lwl\| <= 1e\+12"):
        dh.design(p)
    assert [pr.parameters for pr in dh.check(p)] == [("lwl",)]
    text = params_toml(dh.presets.patrol_boat()).replace("lwl = 16.7", "lwl = 1e308")
    assert "lwl = 1e308" in text
    with pytest.raises(dh.ParameterError, match="lwl"):
        parse_params(text)


def test_unconverged_fit_is_named():
    """A fit stopped by options.fit_iterations fails with a FitError that says so."""
    opts = dh.DesignOptions(fit_iterations=1, n_stations=5)
    hull = dh.design(dh.presets.sailing_ship(), opts, throw=False)
    assert not bool(np.all(hull.fits.converged))
    with pytest.raises(dh.FitError, match=r"did not converge within options.fit_iterations=1"):
        dh.design(dh.presets.sailing_ship(), opts)
    named = [pr for pr in dh.check(dh.presets.sailing_ship(), opts) if "did not converge" in pr.message]
    assert named and all(pr.parameters == ("options.fit_iterations", "options.fit_anchor") for pr in named)
    assert len(named) == int(np.sum(~np.asarray(hull.fits.converged)))
