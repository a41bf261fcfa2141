"""Warm time of each pipeline stage, alone, single design and vmapped batch.

    python benchmarks/profile_stages.py [--batch 100] [--preset sailing_ship]

Each stage is jitted on its own with the previous stage's output as input, so the
times add up to about the whole pipeline's; the largest is where speed-ups pay.
"""

from __future__ import annotations

import argparse
import time

import jax
from _timing import best, copies

import diffhull as dh
from diffhull._fit import fit_stations
from diffhull._loft import loft
from diffhull._sac import solve_sac
from diffhull._stations import build_stations
from diffhull._waterline import solve_waterline


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--preset", default="sailing_ship")
    args = ap.parse_args()
    p = getattr(dh.presets, args.preset)()
    o = dh.DesignOptions()
    n = args.batch
    batch = copies(p, n)

    stages = {
        "sac": lambda q: solve_sac(q, o),
        "waterline": lambda q: solve_waterline(q, o),
    }
    sac = jax.vmap(stages["sac"])(batch)
    wl = jax.vmap(stages["waterline"])(batch)
    st = jax.vmap(lambda q, s, w: build_stations(q, s, w, o))(batch, sac, wl)
    fits = jax.vmap(lambda s: fit_stations(s, o))(st)
    rows = [
        ("sac", jax.jit(jax.vmap(stages["sac"])), (batch,)),
        ("waterline", jax.jit(jax.vmap(stages["waterline"])), (batch,)),
        ("stations", jax.jit(jax.vmap(lambda q, s, w: build_stations(q, s, w, o))), (batch, sac, wl)),
        ("fit", jax.jit(jax.vmap(lambda s: fit_stations(s, o))), (st,)),
        ("loft", jax.jit(jax.vmap(lambda f: loft(f, o.loft_degree))), (fits,)),
        ("design", jax.jit(jax.vmap(lambda q: dh.design(q, o, throw=False).surface.control_points)), (batch,)),
    ]
    print(f"{args.preset}, batch {n}, {jax.devices()}")
    for name, f, a in rows:
        t = time.perf_counter()
        c = f.lower(*a).compile()
        comp = time.perf_counter() - t
        sec = best(lambda: c(*a))
        print(f"{name:10s} compile {comp:6.1f} s   warm {sec * 1e3:9.2f} ms   {n / sec:9.1f} hulls/s")


if __name__ == "__main__":
    main()
