"""A first design in a fresh process (tracing and compiling included), then a warm one.

    python benchmarks/cold_design.py {open,eager,traced} [--preset patrol_boat]

``open``: `dh.design` without closure; ``eager``: with closure, called on concrete
parameters (the fixed point iterated from Python); ``traced``: with closure under
`jax.jit` (optimistix's fixed point inside the program). Run each mode in its own process
and interleave the runs; uses no persistent compilation cache.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["open", "eager", "traced"])
    ap.add_argument("--preset", default="patrol_boat")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)
    p = getattr(dh.presets, args.preset)()
    o = dh.DesignOptions(closure=args.mode != "open")
    if args.mode == "traced":
        run = jax.jit(lambda q: dh.design(q, o, throw=False))
    else:
        def run(q):
            return dh.design(q, o, throw=False)
    times = []
    for _ in range(2):
        t = time.perf_counter()
        hull = jax.block_until_ready(run(p))
        times.append(time.perf_counter() - t)
    print(f"{args.mode:7s} first design {times[0]:5.1f} s, second {times[1] * 1e3:7.1f} ms, "
          f"status {int(hull.status)}")


if __name__ == "__main__":
    main()
