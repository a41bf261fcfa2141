"""Where a vmapped stage spends its time, operation by operation (XLA's profiler).

    python benchmarks/profile_ops.py [--stage fit|design|hydrostatics|jacrev] [--batch 100] [--preset sailing_ship]
        [--calls 5] [--top 30]

Runs the jitted, vmapped stage (the fit of the preset's stations, the whole design, or the
hydrostatics of the designed hull at its draught; ``jacrev``: the reverse-mode Jacobian of
ten hydrostatics fields of one design, as in `run.py`, not vmapped) ``--calls`` times under
`jax.profiler.trace` and sums each compiled operation's time over the calls. Prints, per
call, the operations run inside loops (executed more than once per call: a fit's Newton
iterations) and those run once, then the ``--top`` operations with how often each ran per
call, its result shape and the JAX operation it came from (HLO metadata). The profiler's
own overhead makes the total larger than `profile_stages.py`'s warm time; compare shares,
not totals.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import re
import tempfile

import jax
import jax.numpy as jnp
from _timing import copies

import diffhull as dh
from diffhull._fit import fit_stations


def _op_info(hlo: str) -> dict[str, tuple[str, str]]:
    """Result shape and JAX op name of every instruction of the compiled HLO text."""
    info = {}
    for line in hlo.splitlines():
        m = re.match(r"\s*(?:ROOT )?%([\w.\-]+) = (\S+)", line)
        if m:
            name = re.search(r'op_name="([^"]+)"', line)
            info[m.group(1)] = (m.group(2)[:40], name.group(1) if name else "")
    return info


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stage", choices=("fit", "design", "hydrostatics", "jacrev"), default="fit")
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--preset", default="sailing_ship")
    ap.add_argument("--calls", type=int, default=5)
    ap.add_argument("--top", type=int, default=30)
    args = ap.parse_args()
    p, o = getattr(dh.presets, args.preset)(), dh.DesignOptions()
    if args.stage == "fit":
        x = copies(dh.design(p, o).stations, args.batch)
        f = jax.jit(jax.vmap(lambda s: fit_stations(s, o).control_points))
    elif args.stage == "design":
        x = copies(p, args.batch)
        f = jax.jit(jax.vmap(lambda q: dh.design(q, o, throw=False).surface.control_points))
    elif args.stage == "hydrostatics":
        x = copies(dh.design(p, o), args.batch)
        f = jax.jit(jax.vmap(dh.hydrostatics))
    else:
        from run import FIELDS

        def vec(q):
            h = dh.hydrostatics(dh.design(q, o, throw=False))
            return jnp.stack([getattr(h, name) for name in FIELDS])

        x, f = p, jax.jit(jax.jacrev(vec))
    compiled = f.lower(x).compile()
    for _ in range(3):
        jax.block_until_ready(compiled(x))
    with tempfile.TemporaryDirectory() as folder:
        with jax.profiler.trace(folder):
            for _ in range(args.calls):
                jax.block_until_ready(compiled(x))
        (trace,) = glob.glob(f"{folder}/**/*.trace.json.gz", recursive=True)
        with gzip.open(trace) as fh:
            events = json.load(fh)["traceEvents"]
    total, count = collections.Counter(), collections.Counter()
    for e in events:
        if e.get("ph") == "X" and not e["name"].startswith(("ThunkExecutor", "$", "SlinkyThreadPool")):
            total[e["name"]] += e["dur"] / args.calls / 1e3
            count[e["name"]] += 1 / args.calls
    info = _op_info(compiled.as_text())
    in_loops = sum(t for k, t in total.items() if count[k] > 1.5)
    print(f"{args.stage}, {args.preset}, batch {args.batch}: per call {in_loops:.1f} ms in operations run "
          f"more than once, {sum(total.values()) - in_loops:.1f} ms in those run once")
    for name, t in total.most_common(args.top):
        shape, op = info.get(name, ("", ""))
        print(f"{t:8.2f} ms  x{count[name]:4.0f}  {name[:28]:28s} {shape:40s} {op[-70:]}")


if __name__ == "__main__":
    main()
