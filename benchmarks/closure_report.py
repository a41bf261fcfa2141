"""Measure how far the final surface is from the targets, with and without closure.

    python benchmarks/closure_report.py

For both presets and a few randomised sailing-ship designs (Table 1 scalars ±2%), prints
the surface's displacement, AWP (relative) and LCB, LCF (mm) deviations from the targets,
then a worked gradient at the patrol boat.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

import diffhull as dh
from diffhull._closure import surface_deviation


def _perturbed(p, rng, rel):
    names = ("displacement", "lcb", "x_max", "sac_angle_aft", "sac_angle_fore", "awp", "lcf",
             "wl_angle_aft", "wl_angle_fore")
    return dataclasses.replace(p, **{n: float(getattr(p, n)) * (1 + rel * rng.uniform(-1, 1)) for n in names})


def row(name, p, opts):
    out = [name]
    for closure in (False, True):
        hull = dh.design(p, dataclasses.replace(opts, closure=closure), throw=False)
        if int(hull.status) != dh.STATUS.successful:
            out.append(f"status {int(hull.status)}")
            continue
        dev = np.asarray(surface_deviation(p, dh.hydrostatics(hull)))
        lwl = float(p.lwl)
        out.append(f"dV {dev[0]:+.2e}  dLCB {dev[1] * lwl * 1e3:+.3f} mm  dAWP {dev[2]:+.2e}  dLCF {dev[3] * lwl * 1e3:+.3f} mm")
    return " | ".join(out)


def main() -> None:
    opts = dh.DesignOptions()
    print("design | open (closure=False) | closed (closure=True)")
    print(row("patrol_boat", dh.presets.patrol_boat(), opts))
    print(row("sailing_ship", dh.presets.sailing_ship(), opts))
    rng = np.random.default_rng(0)
    tol = dataclasses.replace(opts, tolerance=1.0)
    for i in range(4):
        print(row(f"sailing_ship ±2% #{i}", _perturbed(dh.presets.sailing_ship(), rng, 0.02), tol))

    p = dh.presets.patrol_boat()
    g_kmt = jax.grad(lambda p: dh.hydrostatics(dh.design(p, opts)).kmt)(p)
    g_wet = jax.grad(lambda p: dh.hydrostatics(dh.design(p, opts)).wetted_area)(p)
    h = dh.hydrostatics(dh.design(p, opts))
    print(f"patrol boat: KMt = {float(h.kmt):.6f} m, wetted area = {float(h.wetted_area):.6f} m^2")
    print(f"d(KMt)/d(awp) = {float(g_kmt.awp):.6g} m/m^2;  d(wetted_area)/d(lcb) = {float(g_wet.lcb):.6g} m^2/m")


if __name__ == "__main__":
    main()
