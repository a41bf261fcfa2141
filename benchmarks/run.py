"""Benchmarks, side by side in one process: diffhull against the SciPy reference, vmap
throughput and memory, gradient cost, the paper's and the fair curves, resistance objectives, compile and cold-process
time, cost growth.

    python benchmarks/run.py [--quick] [--json results.json] [--preset sailing_ship]

Every figure is measured in this run on this machine; compare ratios, not seconds
across machines. ``--quick`` uses batches up to 100, fewer repeats and a smaller
growth table. Sections can be skipped with ``--skip reference,cli,...``.
"""

from __future__ import annotations

import os

# the reference's many tiny LAPACK calls run about 2x faster on one OpenBLAS thread
# (measured); set before NumPy is imported, and recorded in the results
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _timing import copies  # noqa: E402
from _wigley import wigley_cases  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402

FIELDS = ("displacement", "lcb", "vcb", "awp", "lcf", "bmt", "bml", "kmt", "kml", "wetted_area")
SECTIONS = ("reference", "compile", "gradient", "curves", "resistance", "vmap", "cli", "growth")


def _times(fn, repeat, calls=1):
    """``repeat`` samples of the mean time of ``calls`` calls in a row (several for calls of
    a few milliseconds, which one call at a time times mostly noise)."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(calls):
            r = fn()
        jax.block_until_ready(r)
        out.append((time.perf_counter() - t) / calls)
    return out


def _median(fn, repeat, calls=1):
    return statistics.median(_times(fn, repeat, calls))


def _batch(p, n):
    """``n`` copies of ``p`` with LCB spread by ±0.1 % (so the designs differ)."""
    batch = copies(p, n)
    lcb = float(p.lcb) * jnp.linspace(0.999, 1.001, n)
    return dataclasses.replace(batch, lcb=lcb)


def _memory(compiled) -> dict:
    """XLA's buffer assignment for the compiled call: arguments, outputs, temporaries."""
    m = compiled.memory_analysis()
    if m is None:
        return {}
    total = m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
    return {"peak_bytes": int(total), "temp_bytes": int(m.temp_size_in_bytes)}


def bench_reference(p, opts, repeat):
    from benchmarks.reference import as_numpy, reference_design

    design = jax.jit(lambda q: dh.design(q, opts, throw=False).surface.control_points)
    compiled = design.lower(p).compile()
    t_jax = _median(lambda: compiled(p), repeat)
    q = as_numpy(p)
    reference_design(q, opts)
    t_ref = _median(lambda: reference_design(q, opts), repeat)
    ref = reference_design(q, opts)
    diff = float(np.max(np.abs(np.asarray(compiled(p)) - ref["surface_control_points"])))
    return {"diffhull_warm_design_s": t_jax, "reference_design_s": t_ref,
            "reference_over_diffhull": t_ref / t_jax, "max_net_difference_m": diff}


def bench_compile_and_gradient(p, opts, repeat, out, do_gradient):
    design = jax.jit(lambda q: dh.design(q, opts, throw=False).surface.control_points)
    t = time.perf_counter()
    design.lower(p).compile()
    out["compile_design_s"] = time.perf_counter() - t

    def vec(q):
        h = dh.hydrostatics(dh.design(q, opts, throw=False))
        return jnp.stack([getattr(h, f) for f in FIELDS])

    t = time.perf_counter()
    fwd_c = jax.jit(vec).lower(p).compile()
    out["compile_design_hydrostatics_s"] = time.perf_counter() - t
    if not do_gradient:
        return
    t = time.perf_counter()
    rev_c = jax.jit(jax.jacrev(vec)).lower(p).compile()
    out["compile_jacrev_s"] = time.perf_counter() - t
    grad_c = jax.jit(jax.grad(lambda q: vec(q)[FIELDS.index("wetted_area")])).lower(p).compile()
    t_f = _median(lambda: fwd_c(p), repeat)
    t_r = _median(lambda: rev_c(p), repeat)
    t_g = _median(lambda: grad_c(p), repeat)
    n_params = sum(np.size(x) for x in jax.tree_util.tree_leaves(p))
    out["gradient"] = {
        "design_hydrostatics_s": t_f,
        "jacrev_all_fields_s": t_r,
        "jacrev_over_forward": t_r / t_f,
        "grad_one_field_s": t_g,
        "grad_one_field_over_forward": t_g / t_f,
        "n_fields": len(FIELDS),
        "n_params": int(n_params),
        "finite_differences_s": 2 * n_params * t_f,
        "finite_differences_over_jacrev": 2 * n_params * t_f / t_r,
    }


def bench_curves(p, repeat):
    """The SAC and waterline stage alone and a whole design, under ``curves="paper"`` (the
    2 × 2 Newton solves from ten starts) and ``curves="fair"`` (the QPs), for one design and
    per design of a vmapped batch of 100 (a fair batch is solved one design at a time)."""
    from diffhull._design import solve_curves

    batch = _batch(p, 100)
    out = {}
    for curves in ("paper", "fair"):
        o = dh.DesignOptions(curves=curves)

        def stage(q, o=o):
            sac, wl = solve_curves(q, o)
            return sac.control_points, wl.control_points

        one = jax.jit(stage).lower(p).compile()
        many = jax.jit(jax.vmap(stage)).lower(batch).compile()
        design = jax.jit(lambda q, o=o: dh.design(q, o, throw=False).surface.control_points).lower(p).compile()
        jax.block_until_ready((one(p), many(batch), design(p)))  # first calls, untimed
        out[curves] = {"curves_s": _median(lambda: one(p), repeat, 50),
                       "curves_vmap100_per_design_s": _median(lambda: many(batch), repeat, 2) / 100,
                       "design_s": _median(lambda: design(p), repeat, 20)}
        r = out[curves]
        print(f"  {curves}: SAC + waterline {1e3 * r['curves_s']:.2f} ms ({1e3 * r['curves_vmap100_per_design_s']:.2f} "
              f"ms per design in a vmap of 100), whole design {1e3 * r['design_s']:.1f} ms", flush=True)
    for key in ("curves_s", "curves_vmap100_per_design_s", "design_s"):
        out[f"fair_over_paper_{key}"] = out["fair"][key] / out["paper"][key]
    return out


def bench_resistance(p, opts, repeat):
    """Michell's wave resistance (default quadrature, Fn 0.3) and Holtrop & Mennen's total of
    a design, forward and ``jax.grad`` w.r.t. the parameters, against the design alone; and
    Michell's on the Wigley hull (`_wigley.py`: 21-speed curve, one speed, its gradient)."""
    from diffhull.resistance import holtrop_mennen_of, michell

    speed = 0.3 * float(np.sqrt(9.80665 * float(p.lwl)))
    objectives = {"michell": lambda h: michell(h, speed),
                  "holtrop_mennen": lambda h: holtrop_mennen_of(h, speed).total}  # fmt: skip
    design = jax.jit(lambda q: dh.design(q, opts, throw=False).surface.control_points).lower(p).compile()
    t_d = _median(lambda: design(p), repeat)
    out = {"speed_m_s": speed, "froude": 0.3, "design_s": t_d}
    for name, obj in objectives.items():
        f = jax.jit(lambda q: obj(dh.design(q, opts, throw=False))).lower(p).compile()
        g = jax.jit(jax.grad(lambda q: obj(dh.design(q, opts, throw=False)))).lower(p).compile()
        t_f, t_g = _median(lambda: f(p), repeat), _median(lambda: g(p), repeat)
        out[name] = {"forward_s": t_f, "grad_s": t_g, "forward_over_design": t_f / t_d, "grad_over_forward": t_g / t_f}
        print(f"  {name}: design + objective {1e3 * t_f:.1f} ms ({t_f / t_d:.1f}× the design), "
              f"grad {1e3 * t_g:.1f} ms ({t_g / t_f:.1f}× its forward)", flush=True)
    hull = dh.design(p, opts)
    speeds = jnp.linspace(0.15, 1.0, 21) * float(np.sqrt(9.80665 * float(p.lwl)))
    one = jax.jit(lambda u: michell(hull, u)).lower(speeds[0]).compile()
    many = jax.jit(jax.vmap(lambda u: michell(hull, u))).lower(speeds).compile()
    t_one, t_many = _median(lambda: one(speed), repeat), _median(lambda: many(speeds), repeat) / 21
    out["michell_vmap_per_speed_over_one"] = t_many / t_one
    print(f"  michell on the design: one speed {1e3 * t_one:.1f} ms, vmap over 21 speeds "
          f"{1e3 * t_many:.1f} ms per speed ({t_many / t_one:.2f}× one)", flush=True)
    wigley = {}
    for name, (fn, args) in wigley_cases(dh).items():  # Michell on the Wigley hull
        jax.block_until_ready(fn(*args))
        wigley[name] = _median(lambda fn=fn, args=args: fn(*args), repeat)
    one, grad = wigley["Wigley, one speed"], wigley["Wigley, grad of one speed"]
    per_speed = wigley["Wigley, vmap of michell over 21 speeds"] / 21
    out["michell_wigley_s"] = {**wigley, "grad_over_forward": grad / one, "vmap_per_speed_over_one": per_speed / one}
    print(f"  michell, Wigley: 21-speed curve {1e3 * wigley['Wigley curve, 21 speeds']:.1f} ms, one speed "
          f"{1e3 * one:.2f} ms, its grad {1e3 * grad:.2f} ms ({grad / one:.1f}× its forward), "
          f"vmap over 21 speeds {1e3 * per_speed:.2f} ms per speed ({per_speed / one:.2f}× one)", flush=True)
    return out


def bench_vmap(p, opts, batches, repeat):
    run = jax.jit(jax.vmap(lambda q: dh.design(q, opts, throw=False).surface.control_points))
    rows = []
    for n in batches:
        batch = _batch(p, n)
        t = time.perf_counter()
        c = run.lower(batch).compile()
        comp = time.perf_counter() - t
        sec = _median(lambda: c(batch), max(1, repeat if n <= 100 else 1))
        rows.append({"batch": n, "compile_s": comp, "seconds": sec, "hulls_per_s": n / sec, **_memory(c)})
        print(f"  vmap {n:6d}: {n / sec:9.1f} hulls/s", flush=True)
    return rows


def bench_cli(preset_name):
    """Wall time of whole `diffhull design` processes: with and without closure, each with an
    empty persistent compilation cache and then again with the cache the first run filled."""
    exe = shutil.which("diffhull", path=os.path.dirname(sys.executable))
    prefix = [exe] if exe else [sys.executable, "-m", "diffhull._cli"]  # not installed: the checkout's
    root = str(Path(__file__).resolve().parents[1])
    rows = {}
    for label, extra in (("closure", []), ("no_closure", ["--no-closure"])):
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "DIFFHULL_CACHE_DIR": cache,
                   "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
            for run in ("empty_cache", "warm_cache"):
                with tempfile.TemporaryDirectory() as tmp:
                    cmd = [*prefix, "design", "--preset", preset_name.replace("_", "-"), "--out", tmp, *extra]
                    t = time.perf_counter()
                    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
                    rows[f"{label}_{run}"] = {
                        "seconds": time.perf_counter() - t, "returncode": res.returncode,
                        "command": " ".join(["diffhull", "design", "--preset", preset_name.replace("_", "-"),
                                             "--out", "TMP", *extra])}
            print(f"  {label}: {rows[f'{label}_empty_cache']['seconds']:.1f} s, then "
                  f"{rows[f'{label}_warm_cache']['seconds']:.1f} s", flush=True)
    return rows


def bench_growth(p, base, quick):
    """Warm time per hull (vmap batch of 10) as one size grows, the others at ``base``."""
    grid = {
        "n_stations": (11, 21, 41) if quick else (11, 21, 31, 41, 61),
        "samples_per_station": ((20, 10), (40, 20), (80, 40)) if quick else ((20, 10), (40, 20), (80, 40), (160, 80)),
        "n_ctrl": (7, 9, 12) if quick else (6, 7, 9, 12, 16),
    }
    batch = _batch(p, 10)
    table = []
    for name, values in grid.items():
        for value in values:
            if name == "samples_per_station":
                opts = dataclasses.replace(base, n_samples_under=value[0], n_samples_above=value[1])
                shown = value[0] + value[1]
            else:
                opts = dataclasses.replace(base, **{name: value})
                shown = value
            f = jax.jit(jax.vmap(lambda q, o=opts: dh.design(q, o, throw=False).surface.control_points))
            c = f.lower(batch).compile()
            sec = _median(lambda: c(batch), 3)
            table.append({"size": name, "value": shown, "ms_per_hull": 1e3 * sec / 10})
            print(f"  {name}={shown}: {1e3 * sec / 10:.2f} ms/hull", flush=True)
    return table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small batches, few repeats, small growth table")
    ap.add_argument("--json", default="benchmarks/results.json")
    ap.add_argument("--preset", default="sailing_ship", choices=("sailing_ship", "patrol_boat"))
    ap.add_argument("--skip", default="", help=f"comma-separated sections of {', '.join(SECTIONS)}")
    args = ap.parse_args()
    skip = {s for s in args.skip.split(",") if s}
    if skip - set(SECTIONS):
        ap.error(f"--skip: unknown sections {sorted(skip - set(SECTIONS))}; allowed: {', '.join(SECTIONS)}")
    repeat = 3 if args.quick else 7
    batches = (1, 10, 100) if args.quick else (1, 10, 100, 1000, 10000)
    p = getattr(dh.presets, args.preset)()
    opts = dh.DesignOptions()
    out: dict = {
        "preset": args.preset,
        "options": "DesignOptions() defaults",
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpu_count": os.cpu_count(), "devices": [str(d) for d in jax.devices()],
                    "jax": jax.__version__, "python": platform.python_version(),
                    "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")},
    }
    t_all = time.perf_counter()
    if "reference" not in skip:
        print("reference ...", flush=True)
        out["reference"] = bench_reference(p, opts, repeat)
    if "compile" not in skip or "gradient" not in skip:
        print("compile and gradient ...", flush=True)
        bench_compile_and_gradient(p, opts, repeat, out, "gradient" not in skip)
    if "curves" not in skip:
        print("curves ...", flush=True)
        out["curves"] = bench_curves(p, repeat)
    if "resistance" not in skip:
        print("resistance ...", flush=True)
        out["resistance"] = bench_resistance(p, opts, repeat)
    if "vmap" not in skip:
        print("vmap ...", flush=True)
        out["vmap"] = bench_vmap(p, opts, batches, repeat)
    if "cli" not in skip:
        print("cold CLI ...", flush=True)
        out["cold_cli"] = bench_cli(args.preset)
    if "growth" not in skip:
        print("growth ...", flush=True)
        out["growth"] = bench_growth(p, opts, args.quick)
    out["benchmark_wall_s"] = time.perf_counter() - t_all
    print(json.dumps(out, indent=2))
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
