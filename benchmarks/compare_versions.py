"""This working tree against a git revision, side by side in one process.

    python benchmarks/compare_versions.py [--base HEAD] [--batch 100] [--rounds 3]
        [--curves paper|fair] [--only TEXT ...]

The revision's ``diffhull/`` is extracted (``git archive``) into a temporary folder as the
package ``diffhull_base`` (the package imports itself relatively), so both versions run in
the same process, interleaved round by round: a slow spell of the machine hits both.
Timed on the sailing ship, default options (``--curves fair``: the fair curves): the fit
stage and the gradient of its control points (batch of stations), a single design and a
vmapped batch, a vmapped batch of designs with their hydrostatics, hydrostatics forward,
one reverse-mode gradient, the jacrev of 10 fields, and Michell's wave resistance of a
design with its gradient; on the Wigley hull,
Michell's 21-speed curve, one speed and its gradient (the curve's "max rel. diff" is the
default quadrature's error against the base's values). Prints the best time of each and
the ratio base ÷ new, then the largest relative difference of the results. ``--only``
keeps the cases whose names contain one of the given texts (e.g. ``--only jacrev
"design, one"``).
"""

from __future__ import annotations

import argparse
import importlib
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
from _timing import FIELDS, best, copies
from _wigley import wigley_cases

ROOT = Path(__file__).resolve().parents[1]


def _extract(rev: str, into: Path) -> None:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "diffhull"], check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    (into / "diffhull").rename(into / "diffhull_base")


def _cases(dh, batch_size: int, curves: str = "paper"):
    fit_mod = importlib.import_module(dh.__name__ + "._fit")
    design_fn = importlib.import_module(dh.__name__ + "._design")._design
    bs = importlib.import_module(dh.__name__ + "._bspline")
    p = dh.presets.sailing_ship()
    o = dh.DesignOptions() if curves == "paper" else dh.DesignOptions(curves=curves)  # revisions before fair curves
    batch = copies(p, batch_size)
    st = copies(dh.design(p, o).stations, batch_size)
    span = bs.SpanPolynomials(bs.clamped_uniform_knots(o.n_ctrl, o.fit_degree), o.fit_degree)

    def fit(q, a, b, s):
        return jax.vmap(jax.vmap(lambda *x: fit_mod.fit_station(*x, span, o)[0]))(q, a, b, s)

    args = (st.points, st.tangent_keel, st.tangent_deck, st.straight)

    michell = importlib.import_module(dh.__name__ + ".resistance").michell
    speed = 0.3 * (9.80665 * float(p.lwl)) ** 0.5

    def hyd(q):
        h = dh.hydrostatics(design_fn(q, o), q.draught)
        return jnp.stack([getattr(h, n) for n in FIELDS])

    return {
        f"fit stage ({batch_size} hulls)": (jax.jit(fit), args),
        f"fit gradient ({batch_size} hulls)": (jax.jit(jax.grad(lambda q: jnp.sum(fit(q, *args[1:]) ** 2))), args[:1]),
        "design, one": (jax.jit(lambda q: design_fn(q, o).surface.control_points), (p,)),
        f"design, vmap {batch_size}": (jax.jit(jax.vmap(lambda q: design_fn(q, o).surface.control_points)), (batch,)),
        f"design + hydrostatics, vmap {batch_size}": (jax.jit(jax.vmap(hyd)), (batch,)),
        "hydrostatics forward": (jax.jit(hyd), (p,)),
        "grad of displacement": (jax.jit(jax.grad(lambda q: hyd(q)[0])), (p,)),
        "jacrev of 10 fields": (jax.jit(jax.jacrev(hyd)), (p,)),
        "michell, Fn 0.3": (jax.jit(lambda q: michell(design_fn(q, o), speed)), (p,)),
        "grad of michell": (jax.jit(jax.grad(lambda q: michell(design_fn(q, o), speed))), (p,)),
        **wigley_cases(dh),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", default="HEAD")
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--curves", choices=("paper", "fair"), default="paper")
    ap.add_argument("--only", nargs="+", metavar="TEXT", help="only the cases whose names contain a TEXT")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="diffhull-base-"))
    try:
        _extract(args.base, tmp)
        sys.path.insert(0, str(tmp))
        sys.path.insert(0, str(ROOT))
        versions = {"base": importlib.import_module("diffhull_base"), "new": importlib.import_module("diffhull")}
        cases = {tag: {k: v for k, v in _cases(dh, args.batch, args.curves).items()
                       if not args.only or any(text in k for text in args.only)}
                 for tag, dh in versions.items()}
        results = {tag: {k: jax.block_until_ready(f(*a)) for k, (f, a) in c.items()} for tag, c in cases.items()}
        times = {tag: {k: [] for k in c} for tag, c in cases.items()}
        for _ in range(args.rounds):
            for k in cases["base"]:
                for tag in cases:
                    f, a = cases[tag][k]
                    times[tag][k].append(best(lambda: f(*a), repeat=2 if "hulls" in k or "vmap" in k else 4))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"base = {args.base}, new = working tree, curves={args.curves}; best of {args.rounds} interleaved rounds")
    for k in cases["base"]:
        b, n = min(times["base"][k]), min(times["new"][k])
        rb, rn = jax.tree_util.tree_leaves(results["base"][k]), jax.tree_util.tree_leaves(results["new"][k])
        diff = max(float(jnp.max(jnp.abs(x - y)) / (jnp.max(jnp.abs(x)) + 1e-300)) for x, y in zip(rb, rn))
        print(f"{k:28s} base {b * 1e3:9.1f} ms   new {n * 1e3:9.1f} ms   base/new {b / n:5.2f}   max rel. diff {diff:.1e}")


if __name__ == "__main__":
    main()
