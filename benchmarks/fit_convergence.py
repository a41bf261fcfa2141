"""Is the station fit well defined, and what does its anchor weight buy? Both presets.

    python benchmarks/fit_convergence.py [--anchors 0.01,0.03,0.05,0.07,0.1] [--ctrl 5,6,7,8,9,10]
                                         [--curves paper|fair]

For the default options: how many Newton iterations each station's fit needs (count of
stations per iteration number), whether all converged, the largest control-point change
when the bound ``fit_iterations`` is raised fourfold, and the largest difference to the
SciPy reference (`benchmarks/reference`: MINPACK's Levenberg–Marquardt and a dense Newton
polish on the same objective). Then, per anchor weight ``fit_anchor``: the largest sample
distance (N = 9) and the most iterations a station needs; and per control-point count
(default anchor): the largest distance, so the smallest count meeting the 2 mm tolerance.
The stations are those of the SAC and waterline of ``--curves`` (default: the paper's).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402
from benchmarks.reference import reference_design  # noqa: E402
from diffhull._design import solve_curves  # noqa: E402
from diffhull._fit import fit_stations  # noqa: E402
from diffhull._stations import build_stations  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--anchors", default="0.01,0.03,0.05,0.07,0.1")
    ap.add_argument("--ctrl", default="5,6,7,8,9,10")
    ap.add_argument("--curves", choices=("paper", "fair"), default="paper")
    args = ap.parse_args()
    o = dh.DesignOptions(curves=args.curves)
    for preset in ("patrol_boat", "sailing_ship"):
        p = getattr(dh.presets, preset)()
        st = build_stations(p, *solve_curves(p, o), o)

        def fit(**kw):
            return jax.jit(lambda s: fit_stations(s, dh.DesignOptions(curves=args.curves, **kw)))(st)

        base, four = fit(), fit(fit_iterations=4 * o.fit_iterations)
        ref = reference_design(p, o)["fit_control_points"]
        its = np.asarray(base.iterations)
        print(f"{preset}: {its.size} stations, fit_anchor={o.fit_anchor}, bound {o.fit_iterations}: "
              f"iterations per station {dict(zip(*(a.tolist() for a in np.unique(its, return_counts=True))))}, "
              f"all converged {bool(np.all(base.converged))}; largest distance "
              f"{1e3 * float(base.max_distance.max()):.4f} mm; bound ×4 moves a control point by "
              f"{float(np.abs(four.control_points - base.control_points).max()):.1e} m; "
              f"reference differs by {float(np.abs(np.asarray(base.control_points) - ref).max()):.1e} m")  # fmt: skip
        for w in (float(a) for a in args.anchors.split(",")):
            f = fit(fit_anchor=w, fit_iterations=4 * o.fit_iterations)
            print(f"  fit_anchor {w:<5g}: largest distance {1e3 * float(f.max_distance.max()):.4f} mm, "
                  f"iterations ≤ {int(f.iterations.max())}, all converged {bool(np.all(f.converged))}")  # fmt: skip
        for n in (int(a) for a in args.ctrl.split(",")):
            f = fit(n_ctrl=n)
            md = float(f.max_distance.max())
            print(f"  n_ctrl {n:2d}: largest distance {1e3 * md:.4f} mm"
                  f"{' (meets 2 mm)' if md <= 0.002 and bool(np.all(f.converged)) else ''}, "
                  f"iterations ≤ {int(f.iterations.max())}")  # fmt: skip


if __name__ == "__main__":
    main()
