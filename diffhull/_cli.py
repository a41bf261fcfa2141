"""Command line: ``diffhull design`` designs a preset hull and prints what it achieved."""

from __future__ import annotations

import argparse
import sys

import numpy as np

PRESETS = {"patrol-boat": "patrol_boat", "sailing-ship": "sailing_ship"}


def _summary(hull) -> str:
    from ._curves import area_and_moment
    from ._sac import SAC_DEGREE, SAC_KNOTS
    from ._waterline import WL_DEGREE, WL_KNOTS

    p = hull.params
    a_s, m_s = area_and_moment(hull.sac.control_points, SAC_KNOTS, SAC_DEGREE)
    a_w, m_w = area_and_moment(hull.waterline.control_points, WL_KNOTS, WL_DEGREE)
    rows = [
        ("displacement (SAC area)", "m^3", float(p.displacement), float(a_s)),
        ("LCB (SAC centroid)", "m", float(p.lcb), float(m_s / a_s)),
        ("XMAX (SAC knot t=0.5)", "m", float(p.x_max), float(hull.sac.evaluate(0.5)[0])),
        ("AWP (2 x WL area)", "m^2", float(p.awp), float(2 * a_w)),
        ("LCF (WL centroid)", "m", float(p.lcf), float(m_w / a_w)),
    ]
    out = [f"{'constraint':<26}{'unit':<6}{'target':>12}{'achieved':>16}{'rel. error':>12}"]
    for name, unit, target, got in rows:
        out.append(f"{name:<26}{unit:<6}{target:>12.6g}{got:>16.10g}{abs(got - target) / abs(target):>12.1e}")
    md = np.asarray(hull.fits.max_distance) * 1000
    x = np.asarray(hull.stations.x)
    out.append("")
    out.append(
        f"station fits: {md.size} stations, degree {hull.fits.degree}, "
        f"{hull.fits.control_points.shape[1]} control points, tolerance "
        f"{hull.fits.tolerance * 1000:g} mm"
    )
    out.append("  x [m]     " + " ".join(f"{v:6.2f}" for v in x))
    out.append("  max [mm]  " + " ".join(f"{v:6.3f}" for v in md))
    out.append(f"  largest sample-to-curve distance: {md.max():.3f} mm")
    cp = np.asarray(hull.surface.control_points)
    out.append(f"surface: {cp.shape[0]} x {cp.shape[1]} control points (u along stations, v along the length)")
    return "\n".join(out)


def _design_cmd(args) -> int:
    from . import presets
    from ._design import design
    from ._errors import DesignError
    from ._params import DesignOptions

    params = getattr(presets, PRESETS[args.preset])()
    options = DesignOptions(n_stations=args.n_stations, n_ctrl=args.n_ctrl)
    try:
        hull = design(params, options)
    except DesignError as err:
        print(f"diffhull: design failed: {err}", file=sys.stderr)
        return 1
    print(f"diffhull design --preset {args.preset}")
    print(_summary(hull))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="diffhull", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("design", help="design a preset hull and print its constraints and fit")
    d.add_argument("--preset", choices=sorted(PRESETS), default="patrol-boat")
    d.add_argument("--n-stations", type=int, default=21, help="number of stations (default 21)")
    d.add_argument("--n-ctrl", type=int, default=9, help="control points per station (default 9)")
    d.set_defaults(func=_design_cmd)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
