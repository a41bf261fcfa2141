"""Time one warm jitted design, its compile, and a vmapped batch, side by side.

    python benchmarks/design_time.py [--batch 16]

Prints seconds per design for each preset; no assertion (timings are noisy).
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

import diffhull as dh


def _best(f, x, repeat=5):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(f(x))
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=16)
    args = ap.parse_args()
    opts = dh.DesignOptions()
    run = lambda p: dh.design(p, opts, throw=False).surface.control_points  # noqa: E731
    for name in ("patrol_boat", "sailing_ship"):
        p = getattr(dh.presets, name)()
        t = time.perf_counter()
        compiled = jax.jit(run).lower(p).compile()
        t_compile = time.perf_counter() - t
        t_one = _best(compiled, p)
        batch = jax.tree_util.tree_map(lambda x: jnp.stack([x] * args.batch), p)
        vrun = jax.jit(jax.vmap(run))
        jax.block_until_ready(vrun(batch))
        t_batch = _best(vrun, batch)
        print(
            f"{name}: compile {t_compile:.2f} s, warm design {t_one * 1e3:.1f} ms, "
            f"vmap batch of {args.batch}: {t_batch / args.batch * 1e3:.1f} ms per design "
            f"({args.batch / t_batch:.1f} hulls/s)"
        )


if __name__ == "__main__":
    main()
