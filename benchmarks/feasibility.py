"""Share of the ±30 % neighbourhood of each preset that gives a valid hull.

Every float parameter is scaled by an independent uniform factor in [0.7, 1.3] (interior
profile nodes move by up to 30 % of the gap to their nearer neighbour), as in the fuzz
test tests/test_robustness.py; designs run in vmapped batches with ``throw=False`` and
their status codes are counted.

    python benchmarks/feasibility.py [--n 2000] [--rel 0.3] [--seed 0] [--curves paper|fair]
        [--sections auto|eq17|flat] [--ctrl N] [--presets patrol_boat,sailing_ship]

With ``--curves fair`` the SAC and waterline are the fairness-optimal curves
(``DesignOptions(curves="fair")``), ``--sections`` and ``--ctrl`` set
``DesignOptions.sections`` (``auto``: Eq. (17) with the paper's curves, flat with the fair
ones) and ``curve_ctrl``. ``hull_share`` counts a design whose only failure is a
station missing the fit tolerance as a hull (status 0 or 7), and the hulls' largest sample
distance of the station fits (percentiles 10, 50, 90); ``checked`` counts the draws
whose preconditions (`diffhull.check`'s parameter rules, before any design) hold.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

import diffhull as dh
from diffhull._check import _parameter_problems
from diffhull._params import PROFILE_FIELDS, SCALAR_FIELDS


def sample(base, rng, rel):
    changes = {name: float(getattr(base, name)) * rng.uniform(1 - rel, 1 + rel) for name in SCALAR_FIELDS}
    for name in PROFILE_FIELDS:
        prof = getattr(base, name)
        x, v = np.asarray(prof.x).copy(), np.asarray(prof.value)
        for i in range(1, x.size - 1):
            x[i] += rel * min(x[i] - x[i - 1], x[i + 1] - x[i]) * rng.uniform(-1, 1)
        changes[name] = dh.Profile(x, v * rng.uniform(1 - rel, 1 + rel, v.size))
    return dataclasses.replace(base, **changes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--rel", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--curves", choices=("paper", "fair"), default="paper")
    ap.add_argument("--sections", choices=("auto", "eq17", "flat"), default=dh.DesignOptions().sections)
    ap.add_argument("--ctrl", type=int, default=dh.DesignOptions().curve_ctrl)
    ap.add_argument("--presets", default="patrol_boat,sailing_ship")
    args = ap.parse_args()
    opts = dh.DesignOptions(curves=args.curves, sections=args.sections, curve_ctrl=args.ctrl)

    def status_and_fit(p):
        hull = dh.design(p, opts, throw=False)
        return hull.status, jnp.max(hull.fits.max_distance)

    run = jax.jit(jax.vmap(status_and_fit))
    result = {}
    for preset in args.presets.split(","):
        base = getattr(dh.presets, preset)()
        rng = np.random.default_rng(args.seed)
        counts = collections.Counter()
        checked = collections.Counter()
        fit_mm = []
        t0 = time.perf_counter()
        for start in range(0, args.n, args.chunk):
            draws = [sample(base, rng, args.rel) for _ in range(min(args.chunk, args.n - start))]
            batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *draws)
            status, distance = (np.asarray(v) for v in run(batch))
            codes = [int(s) for s in status]
            counts.update(codes)
            hull = (status == dh.STATUS.successful) | (status == dh.STATUS.fit_tolerance)
            fit_mm.extend((1e3 * distance[hull]).tolist())
            for draw, code in zip(draws, codes):
                if not _parameter_problems(draw, opts):
                    checked[code] += 1
        names = {code: msg.split(":")[0].split(" (")[0] for code, msg in enumerate(dh.STATUS.messages)}
        result[preset] = {
            "draws": args.n,
            "feasible_share": counts[dh.STATUS.successful] / args.n,
            "hull_share": (counts[dh.STATUS.successful] + counts[dh.STATUS.fit_tolerance]) / args.n,
            "checked": sum(checked.values()),
            "hull_share_of_checked": (checked[dh.STATUS.successful] + checked[dh.STATUS.fit_tolerance])
            / max(1, sum(checked.values())),
            "status_counts": {f"{code} {names[code]}": c for code, c in sorted(counts.items())},
            "hull_fit_distance_mm_p10_p50_p90": [round(float(v), 2) for v in np.percentile(fit_mm, [10, 50, 90])]
            if fit_mm else None,
            "seconds": round(time.perf_counter() - t0, 1),
        }
    print(json.dumps({"rel": args.rel, "seed": args.seed, "curves": args.curves, "sections": opts.section_family,
                      "ctrl": args.ctrl, **result}, indent=2))


if __name__ == "__main__":
    main()
