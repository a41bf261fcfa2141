"""How many floating-point operations a design is, and what that allows on this machine.

    python benchmarks/flop_bound.py [--preset sailing_ship] [--batch 100]

XLA's own count (`compiled.cost_analysis()["flops"]`) of the design program, default
options. XLA counts a while loop's body once, whatever its trip count, so the fit's
Newton iterations are counted from two programs: the design with ``fit_iterations=1``
(every stage, the fit's start and one iteration) and one iteration alone (`_fit._step`,
vmapped over the design's stations). The fit runs every station for
``_fit.FIT_ALL_STEPS`` systems (or until all have converged), then the stations still
running a quarter of the stations at a time, each group as long as its slowest
(`_fit._newton`); from the stations' ``fits.iterations`` that is S station-systems, and
the design ``F(design, 1) + (S − n)·F(step)/n`` for n stations. The root finders'
bounded loops are counted once too, so the total is a lower bound. Then, side by side in this
process: the rate of a 2000 × 2000 float64 matrix product (the most this machine's cores
do) and of a vmapped batch of designs; and what the count allows at the matrix product's
rate: the largest possible hulls per second, and the shortest single design.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from _timing import best, copies

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402
from diffhull import _fit  # noqa: E402
from diffhull._bspline import SpanPolynomials, clamped_uniform_knots  # noqa: E402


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

    hull = dh.design(p, o, throw=False)
    st = hull.stations
    spline = SpanPolynomials(clamped_uniform_knots(o.n_ctrl, o.fit_degree), o.fit_degree)

    def states(points, d0, d1, straight):
        data = _fit._station_data(points, d0, d1, straight, o.fit_anchor)
        return data, _fit._initial_state(data, spline, o.projection_steps)

    data, state = jax.vmap(states)(st.points, st.tangent_keel, st.tangent_deck, st.straight)
    step = _flops(jax.vmap(lambda d, s: _fit._step(spline, d, s)), data, state)
    f1 = _flops(design_with(1), p)
    iterations = np.asarray(hull.fits.iterations)
    n = o.n_stations
    together, group = min(_fit.FIT_ALL_STEPS, int(iterations.max())), _fit._late_group(n)
    late = [int(i) for i in iterations if i > together]  # in station order, as _newton gathers them
    systems = n * together + sum(group * (max(late[j : j + group]) - together) for j in range(0, len(late), group))
    per_hull = f1 + (systems - n) * step / n
    print(f"{args.preset}, DesignOptions() defaults: one Newton iteration of the fit {step / 1e6:.3f} Mflop "
          f"({step / n / 1e3:.1f} kflop per station), the design with one iteration "
          f"{f1 / 1e6:.3f} Mflop; iterations per station {np.bincount(iterations).tolist()} (count of "
          f"stations needing 0, 1, ...); a design ({systems} station-systems: {n} stations × {together} "
          f"together, then groups of {group}) {per_hull / 1e6:.1f} Mflop")  # fmt: skip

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
