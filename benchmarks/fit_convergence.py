"""Does the fit's parameter correction converge? Control points and largest distance
after N project-and-refit sweeps, against a long run, for one preset.

    python benchmarks/fit_convergence.py [--preset sailing_ship] [--long 3000]

Prints, for N = 2, 5, 10, 20, 30 (the default), 120, 500, 1000 and 2·long, the largest
control-point difference to the ``long``-sweep fit (m), the largest sample distance (mm;
how many sweeps the 2 mm tolerance needs), and per station the drift between 1000 and
``long`` sweeps.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402
from diffhull._fit import fit_stations  # noqa: E402
from diffhull._sac import solve_sac  # noqa: E402
from diffhull._stations import build_stations  # noqa: E402
from diffhull._waterline import solve_waterline  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="sailing_ship")
    ap.add_argument("--long", type=int, default=3000)
    args = ap.parse_args()
    p, o = getattr(dh.presets, args.preset)(), dh.DesignOptions()
    st = build_stations(p, solve_sac(p, o), solve_waterline(p, o), o)

    def fit(n):
        fits = jax.jit(lambda s: fit_stations(s, dh.DesignOptions(fit_iterations=n)))(st)
        return np.asarray(fits.control_points), np.asarray(fits.max_distance)

    ref, ref_d = fit(args.long)
    print(f"{args.preset}: {st.points.shape[0]} stations; reference {args.long} sweeps, "
          f"largest distance {ref_d.max() * 1e3:.3f} mm")  # fmt: skip
    for n in (2, 5, 10, 20, 30, 120, 500, 1000, 2 * args.long):
        c, d = fit(n)
        print(f"{n:6d} sweeps: max |Δ control point| {np.abs(c - ref).max():.4f} m, "
              f"largest distance {d.max() * 1e3:.3f} mm")  # fmt: skip
        if n == 1000:
            drift = np.abs(c - ref).max(axis=(1, 2))
    print("drift per station, 1000 vs", args.long, "sweeps (m):", np.round(drift, 4))


if __name__ == "__main__":
    main()
