"""How many floating-point operations a design is, and what that allows on this machine.

    python benchmarks/flop_bound.py [--preset sailing_ship] [--batch 100]

XLA's own count (`compiled.cost_analysis()["flops"]`) of the design program, default
options. XLA counts a while loop's body once, whatever its trip count, so the fit's
sweeps are counted from two programs: ``fit_iterations=0`` (no sweep loop: the final
least squares and projection, and every other stage) and ``fit_iterations=1`` (the one
sweep inlined); a design with N sweeps is ``F(0) + N·(F(1) − F(0))``. The root finders'
bounded loops are counted once too, so the total is a lower bound. Then, side by side in
this process: the rate of a 2000 × 2000 float64 matrix product (the most this machine's
cores do) and of a vmapped batch of designs; and what the count allows at the matrix
product's rate: the largest possible hulls per second, and the shortest single design.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
from _timing import best, copies

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402


def _flops(fn, *args) -> float:
    cost = jax.jit(fn).lower(*args).compile().cost_analysis()
    return float((cost[0] if isinstance(cost, list) else cost)["flops"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="sailing_ship")
    ap.add_argument("--batch", type=int, default=100)
    args = ap.parse_args()
    p, o = getattr(dh.presets, args.preset)(), dh.DesignOptions()

    def design_with(n):
        opts = dataclasses.replace(o, fit_iterations=n)
        return lambda q: dh.design(q, opts, throw=False).surface.control_points

    f0, f1 = _flops(design_with(0), p), _flops(design_with(1), p)
    sweep = f1 - f0
    per_hull = f0 + o.fit_iterations * sweep
    print(f"{args.preset}, DesignOptions() defaults: one sweep of the fit {sweep / 1e6:.3f} Mflop "
          f"({sweep / o.n_stations / 1e3:.1f} kflop per station), the rest {f0 / 1e6:.3f} Mflop; "
          f"a design with {o.fit_iterations} sweeps {per_hull / 1e6:.1f} Mflop")  # fmt: skip

    a = jnp.ones((2000, 2000))
    matmul = jax.jit(lambda a: a @ a)
    matmul(a).block_until_ready()
    batch = copies(p, args.batch)
    designs = jax.jit(jax.vmap(design_with(o.fit_iterations)))
    designs(batch).block_until_ready()
    t_mm, t_b = [], []
    for _ in range(3):  # interleaved
        t_mm.append(best(lambda: matmul(a), 3))
        t_b.append(best(lambda: designs(batch), 2))
    rate = 2 * 2000**3 / min(t_mm)
    hulls_per_s = args.batch / min(t_b)
    print(f"matrix product 2000 × 2000: {rate / 1e9:.0f} GFLOP/s; designs, vmap {args.batch}: "
          f"{hulls_per_s:.0f} hulls/s = {hulls_per_s * per_hull / 1e9:.1f} GFLOP/s "
          f"({100 * hulls_per_s * per_hull / rate:.1f} % of the matrix product's rate)")  # fmt: skip
    print(f"at the matrix product's rate the count allows at most {rate / per_hull:.0f} hulls/s, "
          f"and a single design no shorter than {per_hull / rate * 1e3:.3f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
