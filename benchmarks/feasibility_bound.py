"""An upper bound on the share of `feasibility.py`'s draws that fair curves can build.

For each draw (the same sampler and seed as `feasibility.py`) a linear programme asks
whether *any* SAC and waterline with ``--ctrl`` control points (explicit cubic
B-splines, the fair curves' space) meet every Table 1 equality of both curves and keep
every interior station buildable: SAC ≥ 0 rising to XMAX and falling after it, waterline
≥ 0, T_n > k·b (2 % margin), b no wider than the deckline and Eq. (17)'s q in
[q_min, ``--q-max``]. The waterline's one-widest-point condition and the station fit are
left out, so a draw that fails here fails under ``curves="fair"`` with any fairness
objective; the share that passes (``bound_on_hull_share``) bounds the hull share from
above. ``bound_with_one_widest_point`` adds the waterline's one widest point at one of the
fair waterline's candidate positions: nearly a bound (a fair waterline's widest point may
also lie between the candidates). ``--sections`` picks the stations' family: ``eq17``,
``flat`` (the fair curves' default, ``DesignOptions(sections="flat")``: Eq. (17) up to
q_max and, fuller than that, a bottom leaving the keel at the deadrise angle and flattening towards
the bilge, up to its fully flattened section at q_max, `benchmarks.reference.sections`)
or ``rectangle`` (any section shape inside its box, S ≤ 2·T_n·b): what station families
fuller than Eq. (17)'s could reach.
Independent of ``diffhull._fair``: NumPy/SciPy only (`benchmarks.reference`), the concave side of q ≤
q_max as 41 tangents per station, SciPy's HiGHS.

    python benchmarks/feasibility_bound.py [--n 200] [--rel 0.1] [--seed 0] [--ctrl 16] [--q-max 10]
        [--sections eq17|flat|rectangle] [--samples N]

Between the samples a solution can still dip or turn (the fair curves test their own on a
finer grid afterwards), so the bound tightens as ``--samples`` grows.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np
import scipy.optimize

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import diffhull as dh
from benchmarks.feasibility import sample
from benchmarks.reference import fair
from benchmarks.reference.pipeline import as_numpy, profile_eval
from benchmarks.reference.sections import flat_wedge

SECTIONS = ("eq17", "flat", "rectangle")


def buildable(p, n: int, q_min: float, q_max: float, n_stations: int = 21, one_widest: bool = False,
              sections: str = "eq17") -> bool:
    """True where some pair of curves with ``n`` control points meets the constraints above;
    with ``one_widest``, also the waterline rising to a widest point at one of the fair
    waterline's candidates (`benchmarks.reference.fair.WIDEST`) and falling after it.
    ``sections`` (see the module's docstring): with ``"rectangle"`` a station's only
    conditions are S ≤ 2·T_n·b and b inside the deckline, any section shape inside its
    box, not Eq. (17)'s, whose fullest (q → ∞) leaves out the deadrise wedge k·b²; with
    ``"flat"`` the bound q ≤ q_max becomes that of the fully flattened section."""
    if sections not in SECTIONS:
        raise ValueError(f"sections={sections!r}: expected one of {SECTIONS}")
    knots = fair._static(n)[0]
    a_s, b_s, s_sac = fair.sac_equalities(p, n)
    a_w, b_w, s_wl = fair.waterline_equalities(p, n)
    tau = p.x_max / p.lwl
    zero = np.zeros
    A = np.block([[a_s, zero((a_s.shape[0], n))], [zero((a_w.shape[0], n)), a_w]])
    b = np.concatenate([b_s, b_w])

    def prof(name, x):
        return profile_eval(*p.profiles[name], x)

    xi = np.linspace(0, 1, n_stations)[1:-1]
    R = fair._basis(knots, xi)
    k = np.tan(np.radians(prof("deadrise_angle", xi)))
    tn = p.draught - prof("centreline", xi)
    yd = prof("deckline_halfbreadth", xi)
    tp = np.linspace(0, 1, fair.SAMPLES + 1)
    shape = fair._shape_rows(knots, tau, fair.sides(n)[1])
    G = [np.hstack([shape, zero((shape.shape[0], n))]),
         np.hstack([zero((tp.size, n)), -fair._basis(knots, tp)]),
         np.hstack([zero((xi.size, n)), s_wl * R])]
    h = [zero(shape.shape[0] + tp.size), yd]
    if sections == "rectangle":
        G.append(np.hstack([s_sac * R, -2 * tn[:, None] * s_wl * R]))
        h.append(zero(xi.size))
        return _feasible(np.vstack(G), np.concatenate(h), A, b, knots, n, tp, one_widest)
    G.append(np.hstack([zero((xi.size, n)), k[:, None] * s_wl * R]))
    h.append((1 - fair.HEAD_MARGIN) * tn)
    # q ≥ q_min: (1 + q)·S ≥ 2q·T_n·b − (q − 1)·k·b², convex for q_min ≤ 1 (linear at 1)
    if q_min > 1:
        raise ValueError(f"--q-min={q_min}: only q_min <= 1 is a convex condition here")
    for b0 in (np.linspace(0, 1, 41) if q_min < 1 else [0.0]):
        bb = b0 * yd
        slope = 2 * q_min * tn - 2 * (q_min - 1) * k * bb
        G.append(np.hstack([-(1 + q_min) * s_sac * R, slope[:, None] * s_wl * R]))
        h.append(-(q_min - 1) * k * bb**2 if q_min < 1 else zero(xi.size))
    # q ≤ q_max: (1 + q)·S ≤ 2q·T_n·b − wedge·k·b², wedge = q − 1 (Eq. (17)) or that of
    # the fully flattened section (sections="flat"); its concave right side as tangents
    wedge = q_max - 1 if sections == "eq17" else flat_wedge(q_max)
    for b0 in np.linspace(0, 1, 41):
        bb = b0 * yd
        slope = 2 * q_max * tn - 2 * wedge * k * bb
        G.append(np.hstack([(1 + q_max) * s_sac * R, -slope[:, None] * s_wl * R]))
        h.append(wedge * k * bb**2)
    return _feasible(np.vstack(G), np.concatenate(h), A, b, knots, n, tp, one_widest)


def _feasible(G, h, A, b, knots, n, tp, one_widest) -> bool:
    """Whether ``A z = b``, ``G z ≤ h`` has a solution (HiGHS), with ``one_widest`` for some
    candidate widest point of the waterline."""
    zero = np.zeros
    for t_w in fair.WIDEST if one_widest else [None]:
        Gw, hw = G, h
        if t_w is not None:
            rows = fair._shape_rows(knots, t_w, fair.sides(n)[0])[tp.size:]  # rising before t_w, falling after
            Gw = np.vstack([G, np.hstack([zero((rows.shape[0], n)), rows])])
            hw = np.concatenate([h, zero(rows.shape[0])])
        r = scipy.optimize.linprog(np.zeros(2 * n), *fair._unit(Gw, hw), A_eq=A, b_eq=b, bounds=(None, None),
                                   method="highs")
        if r.status == 0:
            return True
    return False


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--rel", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ctrl", type=int, default=dh.DesignOptions().curve_ctrl)
    ap.add_argument("--q-min", type=float, default=dh.DesignOptions().station_q[0])
    ap.add_argument("--q-max", type=float, default=dh.DesignOptions().station_q[1])
    ap.add_argument("--sections", choices=SECTIONS, default=dh.DesignOptions(curves="fair").section_family,
                    help="the stations' family: Eq. (17); Eq. (17) then a flattening bottom; any section in its box")
    ap.add_argument("--samples", type=int, default=None,
                    help="sample the shape conditions at N points along x and N/2 slope points each side of "
                         "the maximum (default: the fair curves' own, 48 and 40 / 80): a tighter bound")
    args = ap.parse_args()
    if args.samples is not None:
        fair.SAMPLES, fair.SIDE, fair.SAC_SIDE = args.samples, args.samples // 2, args.samples // 2
    out = {"rel": args.rel, "seed": args.seed, "ctrl": args.ctrl, "q_max": args.q_max,
           "sections": args.sections, "samples": [fair.SAMPLES, *fair.sides(args.ctrl)]}
    for preset in ("patrol_boat", "sailing_ship"):
        base = getattr(dh.presets, preset)()
        rng = np.random.default_rng(args.seed)
        draws = [as_numpy(sample(base, rng, args.rel)) for _ in range(args.n)]
        ok = [buildable(p, args.ctrl, args.q_min, args.q_max, sections=args.sections) for p in draws]
        widest = [buildable(p, args.ctrl, args.q_min, args.q_max, one_widest=True, sections=args.sections)
                  if good else False for p, good in zip(draws, ok)]
        out[preset] = {"draws": args.n, "bound_on_hull_share": float(np.mean(ok)),
                       "bound_with_one_widest_point": float(np.mean(widest))}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
