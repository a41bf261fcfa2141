"""End-to-end derivatives: every Hydrostatics field w.r.t. every float parameter."""

import itertools


import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffhull as dh
from conftest import perturbed

FIELDS = ("displacement", "lcb", "vcb", "awp", "lcf", "bmt", "bml", "kmt", "kml", "wetted_area",
          "lwl", "bwl", "midship_area", "cb", "cp", "cm", "cwp")
BASE = dict(n_stations=11, n_ctrl=9, fit_iterations=20, tolerance=1.0)


def _vector(p, opts):
    h = dh.hydrostatics(dh.design(p, opts, throw=False))
    return jnp.stack([getattr(h, f) for f in FIELDS])


def _flat(params):
    leaves, treedef = jax.tree_util.tree_flatten(params)
    sizes = [np.size(x) for x in leaves]
    shapes = [np.shape(x) for x in leaves]
    flat = np.concatenate([np.ravel(np.asarray(x)) for x in leaves])

    def unflat(vec):
        out, i = [], 0
        for n, s in zip(sizes, shapes):
            out.append(jnp.reshape(vec[i : i + n], s))
            i += n
        return jax.tree_util.tree_unflatten(treedef, out)

    names = []
    for (path, leaf) in jax.tree_util.tree_flatten_with_path(params)[0]:
        names += [jax.tree_util.keystr(path) + (f"[{k}]" if np.ndim(leaf) else "") for k in range(np.size(leaf))]
    return flat, unflat, names


def _free(flat, names) -> np.ndarray:
    """The parameters that central differences can step both ways: not a closed end (a
    zero end area or half-breadth: negative ones are not hulls) nor a profile's end node
    at 0 or 1 (the profile is held constant beyond it)."""
    closed_end = ("sac_area", "wl_halfbreadth", "deckline_halfbreadth.value")
    return np.array([not (v == 0.0 and any(c in n for c in closed_end))
                     and not (".x[" in n and v in (0.0, 1.0)) for v, n in zip(flat, names)])


def _check(params, opts, modes=("fwd", "rev")):
    flat, unflat, names = _flat(params)
    f = jax.jit(lambda v: _vector(unflat(v), opts))
    jac = {}
    if "fwd" in modes:
        jac["fwd"] = np.asarray(jax.jit(jax.jacfwd(lambda v: _vector(unflat(v), opts)))(flat))
    if "rev" in modes:
        jac["rev"] = np.asarray(jax.jit(jax.jacrev(lambda v: _vector(unflat(v), opts)))(flat))
    f0 = np.asarray(f(flat))
    scale = np.abs(f0) + 1e-3
    free = _free(flat, names)
    for j, name in enumerate(names):
        v = flat[j]
        if not free[j]:
            continue  # one-sided only
        h = 1e-6 * max(abs(v), 1.0)  # the patrol boat sits near a fold: small steps
        e = np.zeros_like(flat)
        e[j] = h
        fd = (np.asarray(f(flat + e)) - np.asarray(f(flat - e))) / (2 * h)
        for mode, J in jac.items():
            col = J[:, j]
            assert np.all(np.isfinite(col)), (mode, name)
            # relative to each field's size, so that a field's derivative is compared in its units
            np.testing.assert_allclose(col / scale, fd / scale, rtol=1e-5, atol=1e-6,
                                       err_msg=f"{mode} d/d{name}")


# Full Jacobians: --slow (with --slow, on 2026-12-13: the patrol-boat case, fwd and rev, and
# the randomised design, rev, passed; the two closure cases had not finished after 60
# minutes and are unverified). The default suite checks the same derivatives along random
# directions: forward mode of the open and the closed design below, reverse mode of the
# design w.r.t. every float parameter (tests/test_design.py); reverse mode with closure is
# --slow (test_closure_directional_derivatives_match_finite_differences[rev]).
@pytest.mark.slow
@pytest.mark.parametrize("preset", ["sailing_ship", "patrol_boat"])
def test_hydrostatics_jacobians_match_finite_differences(preset):
    _check(getattr(dh.presets, preset)(), dh.DesignOptions(**BASE))


@pytest.mark.slow
def test_hydrostatics_jacobian_randomised_design():
    p = perturbed(dh.presets.sailing_ship(), np.random.default_rng(5), 0.05)
    _check(p, dh.DesignOptions(**BASE), modes=("rev",))


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["sailing_ship", "patrol_boat"])
def test_hydrostatics_jacobian_with_closure(preset):
    _check(getattr(dh.presets, preset)(), dh.DesignOptions(**BASE, closure=True), modes=("rev",))


SMALL = dict(n_stations=7, n_ctrl=6, n_samples_under=12, n_samples_above=6, tolerance=1.0)
"""Small static sizes keep the compiled graphs (closure: designs inside a fixed point,
differentiated) cheap; the fit's default iteration bound, so that every station's fit
converges and its implicit derivative is exact."""


def _directional(opts, mode: str) -> None:
    """``mode`` "fwd": J·d by jvp; "rev": wᵀJ·d from the reverse-mode gradient of wᵀf; each
    against central differences of the sailing ship's hydrostatics along two random
    directions d over every free parameter."""
    p = dh.presets.sailing_ship()
    flat, unflat, names = _flat(p)
    free = _free(flat, names)
    if mode == "fwd":  # one compiled jvp gives both f (for the differences) and J·d
        jvp = jax.jit(lambda v, d: jax.jvp(lambda u: _vector(unflat(u), opts), (v,), (d,)))
        zero = np.zeros_like(flat)
        f = lambda v: np.asarray(jvp(v, zero)[0])  # noqa: E731
    else:
        f = jax.jit(lambda v: _vector(unflat(v), opts))
    f0 = np.asarray(f(flat))
    scale = np.abs(f0) + 1e-3
    rng = np.random.default_rng(3)
    w = rng.standard_normal(f0.size) / scale
    if mode == "rev":
        grad = np.asarray(jax.jit(jax.grad(lambda v: jnp.dot(w, _vector(unflat(v), opts))))(flat))
        assert np.all(np.isfinite(grad))
    for _ in range(2):
        d = rng.standard_normal(flat.size) * free * np.maximum(np.abs(flat), 1.0)
        h = 1e-6
        fd = (np.asarray(f(flat + h * d)) - np.asarray(f(flat - h * d))) / (2 * h)
        if mode == "fwd":
            fwd = np.asarray(jvp(flat, d)[1])
            assert np.all(np.isfinite(fwd))
            np.testing.assert_allclose(fwd / scale, fd / scale, rtol=1e-5, atol=1e-6)
        else:
            g = grad * d
            assert abs(g.sum() - np.dot(w, fd)) <= 1e-5 * np.sum(np.abs(g))  # relative to the terms' size


@pytest.mark.slow
def test_directional_derivatives_match_finite_differences():
    """The open design, forward mode, every hydrostatics field (the full Jacobians, both
    modes, are --slow above). --slow: the default suite's closure test below runs the open
    design's forward mode inside the fixed point's implicit derivative and checks the 13
    fields that closure does not hold fixed, and tests/test_design.py checks its reverse
    mode w.r.t. every float parameter."""
    _directional(dh.DesignOptions(**SMALL), "fwd")


@pytest.mark.parametrize("mode", ["fwd", pytest.param("rev", marks=pytest.mark.slow)])
def test_closure_directional_derivatives_match_finite_differences(mode):
    """Closure on: the fixed point's implicit derivatives, forward mode in the default
    suite, reverse mode (a 40 s compilation) with --slow."""
    _directional(dh.DesignOptions(**SMALL, closure=True), mode)


@pytest.mark.slow
@pytest.mark.parametrize("sections", ["eq17", "flat"])
def test_fair_curves_directional_derivatives_match_finite_differences(sections):
    """curves='fair' (with either station family), both modes: J·d (jvp) and wᵀJ·d (grad) of the hydrostatics against
    central differences along random directions over every parameter, at both presets and
    at up to five ±10 % draws of the patrol boat's Table 1 scalars that give fair curves and
    buildable stations (with ``"flat"``, at least one with a flattened station; of at most 40 tried; one compiled program per preset's parameter
    structure). --slow only (over two minutes): the default suite checks the fair curves'
    derivatives against differences (tests/test_fair.py) and the pipeline's below the
    curves (the Jacobians above)."""
    opts = dh.DesignOptions(curves="fair", sections=sections, n_stations=11, n_ctrl=9, tolerance=1.0)
    rng = np.random.default_rng(11)
    patrol = dh.presets.patrol_boat()
    draws = (perturbed(patrol, rng, 0.10) for _ in range(40))
    groups = [[dh.presets.sailing_ship()], itertools.chain([patrol], draws)]
    checked = flattened_checked = 0
    for designs in groups:
        designs = list(designs) if isinstance(designs, list) else designs
        head = designs[0] if isinstance(designs, list) else patrol
        _, unflat, names = _flat(head)
        jvp = jax.jit(lambda v, d: jax.jvp(lambda u: _vector(unflat(u), opts), (v,), (d,)))
        grad = jax.jit(lambda v, w: jax.grad(lambda u: jnp.dot(w, _vector(unflat(u), opts)))(v))
        usable = jax.jit(lambda v: (lambda hull: (
            hull.sac.converged & hull.waterline.converged & jnp.all(hull.stations.feasible),
            jnp.any(hull.stations.flattening > 0)))(dh.design(unflat(v), opts, throw=False)))
        designs = iter(designs)
        first = next(designs)
        for p in itertools.chain([first], designs):
            flat = _flat(p)[0]
            ok, flattened = (bool(v) for v in usable(flat))
            if not ok:
                continue
            checked += 1
            flattened_checked += flattened
            if checked > 7:
                break
            free = _free(flat, names)
            zero = np.zeros_like(flat)
            f0 = np.asarray(jvp(flat, zero)[0])
            scale = np.abs(f0) + 1e-3
            w = rng.standard_normal(f0.size) / scale
            g = np.asarray(grad(flat, w))
            d = rng.standard_normal(flat.size) * free * np.maximum(np.abs(flat), 1.0)
            h = 1e-6
            fd = (np.asarray(jvp(flat + h * d, zero)[0]) - np.asarray(jvp(flat - h * d, zero)[0])) / (2 * h)
            fwd = np.asarray(jvp(flat, d)[1])
            np.testing.assert_allclose(fwd / scale, fd / scale, rtol=1e-6, atol=1e-6)
            terms = g * d
            assert abs(terms.sum() - np.dot(w, fd)) <= 1e-6 * np.sum(np.abs(terms))
    assert checked >= 3, f"only {checked} designs (both presets included) have fair curves and buildable stations"
    assert sections == "eq17" or flattened_checked >= 1, "no checked design has a flattened station"
