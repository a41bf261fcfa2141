"""Benchmarks, side by side in one process: compile, warm design, vmap throughput, gradient cost.

    python benchmarks/run.py [--quick] [--json results.json]

Every figure is measured in this run on this machine; compare ratios, not seconds
across machines. Not yet included (issue 6): the SciPy reference implementation and the
cost growth tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

import diffhull as dh

FIELDS = ("displacement", "lcb", "vcb", "awp", "lcf", "bmt", "bml", "kmt", "kml", "wetted_area")


def _best(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small batches and few repeats (about a minute)")
    ap.add_argument("--json", default="benchmarks/results.json")
    args = ap.parse_args()
    repeat = 3 if args.quick else 7
    batches = (1, 10, 100) if args.quick else (1, 10, 100, 1000)
    p = dh.presets.sailing_ship()
    opts = dh.DesignOptions()
    out: dict = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                             "devices": [str(d) for d in jax.devices()], "jax": jax.__version__}}

    design = jax.jit(lambda q: dh.design(q, opts, throw=False).surface.control_points)
    t = time.perf_counter()
    compiled = design.lower(p).compile()
    out["compile_design_s"] = time.perf_counter() - t
    out["warm_design_s"] = _best(lambda: compiled(p), repeat)

    def vec(q):
        h = dh.hydrostatics(dh.design(q, opts, throw=False))
        return jnp.stack([getattr(h, f) for f in FIELDS])

    fwd = jax.jit(vec)
    rev = jax.jit(jax.jacrev(vec))
    t = time.perf_counter()
    fwd_c = fwd.lower(p).compile()
    out["compile_design_hydrostatics_s"] = time.perf_counter() - t
    t = time.perf_counter()
    rev_c = rev.lower(p).compile()
    out["compile_jacrev_s"] = time.perf_counter() - t
    t_f = _best(lambda: fwd_c(p), repeat)
    t_r = _best(lambda: rev_c(p), repeat)
    n_params = sum(np.size(x) for x in jax.tree_util.tree_leaves(p))
    out["design_hydrostatics_s"] = t_f
    out["jacrev_all_fields_s"] = t_r
    out["jacrev_over_forward"] = t_r / t_f
    out["finite_differences_over_jacrev"] = 2 * n_params * t_f / t_r
    out["n_params"] = n_params

    run = jax.jit(jax.vmap(lambda q: dh.design(q, opts, throw=False).status))
    rows = []
    for n in batches:
        lcb = jnp.linspace(9.44, 9.50, n)
        batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), p)
        batch = dataclasses.replace(batch, lcb=lcb)
        t = time.perf_counter()
        c = run.lower(batch).compile()
        comp = time.perf_counter() - t
        sec = _best(lambda: c(batch), max(1, repeat // 2))
        rows.append({"batch": n, "compile_s": comp, "seconds": sec, "hulls_per_s": n / sec})
    out["vmap"] = rows
    print(json.dumps(out, indent=2))
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
