"""The rules a design's parameters must meet before it is run (used by `design` and `check`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._params import PROFILE_FIELDS, SCALAR_FIELDS, DesignOptions, HullParameters, _hermite
from ._stations import flat_terms

MAGNITUDE = 1e12
"""Largest allowed |value| of a scalar parameter: the design forms products of up to five
lengths (moments of inertia, Eq. 8's moment times LWL), which stay finite in float64 far
beyond it, while 1e308 overflows at once."""

_GRID = np.linspace(0.0, 1.0, 1001)  # ξ = x/LWL where profiles are checked between their nodes

CONDITION_WARN = 1e3
"""`design` warns (eagerly) when the SAC or waterline Jacobian's condition number exceeds this.

The residuals are non-dimensional, so a condition number κ means a relative change δ of
the targets can move the curve's unknowns by up to κ·δ: above 10³ a 0.1 % change of a
target can move the control polygon by its own size, the sign of a nearby fold or of
a realistic-root boundary (measured on the patrol boat: κ = 496 at the preset, 1.3·10³
with x_max 0.5 % larger, the realistic branch ending near 0.6 %; the sailing ship
25 and 42)."""


@dataclasses.dataclass(frozen=True)
class Problem:
    """One violated rule: the parameters involved, what was found, and what is allowed."""

    parameters: tuple[str, ...]
    message: str

    def __str__(self) -> str:
        return f"{', '.join(self.parameters)}: {self.message}"


def _f(x) -> float:
    return float(np.asarray(x))


def _profiles_on_grid(p: HullParameters) -> dict[str, np.ndarray]:
    """Every profile of ``p`` on `_GRID`, evaluated by NumPy: `Profile`'s own interpolant
    (`_params._hermite`) without a JAX program to compile."""
    return {name: _hermite(np, np.asarray(getattr(p, name).x), np.asarray(getattr(p, name).value), _GRID, 0)
            for name in PROFILE_FIELDS}


def _parameter_problems(p: HullParameters, options: DesignOptions | None = None) -> list[Problem]:
    """The preconditions of a design with ``options`` (default `DesignOptions()`) that the
    parameters alone decide (see `diffhull.check`)."""
    options = DesignOptions() if options is None else options
    curves = options.curves
    out: list[Problem] = []

    def bad(names, msg):
        out.append(Problem(tuple(names), msg))

    for name in SCALAR_FIELDS:
        v = np.asarray(getattr(p, name))
        if v.ndim != 0:
            bad([name], f"must be a scalar, got shape {v.shape}")
        elif not np.isfinite(v):
            bad([name], f"is {float(v)}; must be finite")
        elif abs(float(v)) > MAGNITUDE:
            bad([name], f"= {float(v):.6g}; allowed: |{name}| <= {MAGNITUDE:.0e} (larger values "
                        "overflow the design's float64 products)")
    for name in PROFILE_FIELDS:
        prof = getattr(p, name)
        for part in ("x", "value"):
            arr = np.asarray(getattr(prof, part))
            if not np.all(np.isfinite(arr)):
                bad([f"{name}.{part}"], f"is {arr.tolist()}; all entries must be finite")
    if out:
        return out  # the relations below need finite numbers

    lwl = _f(p.lwl)
    for name in ("lwl", "draught", "displacement", "awp"):
        if _f(getattr(p, name)) <= 0:
            bad([name], f"= {_f(getattr(p, name)):.6g}; allowed: > 0")
    for name in ("lcb", "x_max", "lcf"):
        v = _f(getattr(p, name))
        if lwl > 0 and not 0 < v < lwl:
            bad([name, "lwl"], f"{name} = {v:.6g} m; allowed: 0 < {name} < lwl = {lwl:.6g} m")
    for name in ("sac_angle_aft", "sac_angle_fore", "wl_angle_aft", "wl_angle_fore"):
        v = _f(getattr(p, name))
        if not -90 < v < 90:
            bad([name], f"= {v:.6g} deg; allowed: -90 < angle < 90 (a finite tangent)")
    for name in ("sac_area_aft", "sac_area_fore", "wl_halfbreadth_aft", "wl_halfbreadth_fore"):
        if _f(getattr(p, name)) < 0:
            bad([name], f"= {_f(getattr(p, name)):.6g}; allowed: >= 0")
    for end in ("aft", "fore"):
        a, b = _f(getattr(p, f"sac_area_{end}")), _f(getattr(p, f"wl_halfbreadth_{end}"))
        if b == 0 and a > 0:
            bad([f"sac_area_{end}", f"wl_halfbreadth_{end}"],
                f"an end with zero breadth must have zero area; got area {a:.6g} m^2")

    for name in PROFILE_FIELDS:
        prof = getattr(p, name)
        x, vals = np.asarray(prof.x), np.asarray(prof.value)
        if np.any(x < 0) or np.any(x > 1):
            bad([f"{name}.x"], f"= {x.tolist()}; positions are fractions of lwl, allowed in [0, 1]")
        if np.any(np.diff(x) <= 0):
            bad([f"{name}.x"], f"= {x.tolist()}; must be strictly increasing")
    if any(pr.parameters[0].endswith(".x") for pr in out):
        return out  # profiles cannot be evaluated reliably

    T = _f(p.draught)
    grid = _profiles_on_grid(p)
    zk, beta = grid["centreline"], grid["deadrise_angle"]
    yd, zd, delta = grid["deckline_halfbreadth"], grid["deckline_height"], grid["deck_angle"]

    def worst(values, mask):
        i = int(np.argmax(mask))
        return values[i], _GRID[i] * lwl

    for mask, vals, names, allowed in (
        (zk >= T, zk, ["centreline", "draught"], f"< draught = {T:.6g} m (T_n = T - z_k > 0)"),
        ((beta < 0) | (beta >= 90), beta, ["deadrise_angle"], "in [0, 90) deg"),
        (yd < 0, yd, ["deckline_halfbreadth"], ">= 0 m"),
        (zd <= T, zd, ["deckline_height", "draught"], f"> draught = {T:.6g} m (deck above the waterline)"),
        ((delta <= 0) | (delta >= 180), delta, ["deck_angle"], "in (0, 180) deg"),
    ):
        if np.any(mask):
            v, xm = worst(vals, mask)
            bad(names, f"{names[0]} = {v:.6g} at x = {xm:.4g} m (checked on 1001 points along the length, "
                f"between the profile's nodes too); allowed: {allowed}")
    if out:
        return out

    # Disp < AWP·max(T_n): every station needs 4S < 4·T_n·B − k·B² ≤ 4·T_n·B (k ≥ 0),
    # so S(x) < T_n(x)·B(x); integrated over the length, Disp < max(T_n)·∫B dx.
    tn_max = T - float(zk.min())
    disp, awp = _f(p.displacement), _f(p.awp)
    if disp >= awp * tn_max:
        bad(["displacement", "awp", "draught", "centreline"],
            f"displacement = {disp:.6g} m^3 >= awp * max(draught - centreline) = {awp:.6g} * "
            f"{tn_max:.6g} = {awp * tn_max:.6g} m^3; every section needs S < T_n * B, so "
            f"allowed: displacement < {awp * tn_max:.6g} m^3")
    # the same rule at the transom/bow station itself, for its fullest section (q → ∞):
    # S < 2b·T_n − γ·k·b², γ of `flat_terms` at flattening 0 (Eq. (17)) or 1 (sections="flat")
    wedge = _FULLEST_WEDGE[options.section_family]
    rule = "k*b^2" if wedge == 1 else f"k*b^2/{1 / wedge:g}"
    for end, xi in (("aft", 0), ("fore", -1)):
        a, b = _f(getattr(p, f"sac_area_{end}")), _f(getattr(p, f"wl_halfbreadth_{end}"))
        lim = 2 * b * (T - zk[xi]) - wedge * math.tan(math.radians(beta[xi])) * b**2
        if b > 0 and a >= lim:
            bad([f"sac_area_{end}", f"wl_halfbreadth_{end}", "draught", "deadrise_angle"],
                f"sac_area_{end} = {a:.6g} m^2; a station needs S < 2b*T_n - {rule} = {lim:.6g} m^2")
    if curves != "paper":  # the fair waterline's interior ordinates are free
        return out
    # AWP: the paper's waterline Bézier lies in the convex hull of its control points; with
    # x1, x2 in [0, lwl], y1 = y0 + tan α'I·x1 and y2 = y3 + tan α'F·(lwl − x2) are at
    # most y0 + tan α'I·lwl and y3 + tan α'F·lwl, so AWP = 2∫y dx < 2·lwl·max y_i.
    y0, y3 = _f(p.wl_halfbreadth_aft), _f(p.wl_halfbreadth_fore)
    ymax = max(y0, y3,
               y0 + math.tan(math.radians(_f(p.wl_angle_aft))) * lwl,
               y3 + math.tan(math.radians(_f(p.wl_angle_fore))) * lwl)
    if awp >= 2 * lwl * ymax:
        bad(["awp", "lwl", "wl_angle_aft", "wl_angle_fore", "wl_halfbreadth_aft", "wl_halfbreadth_fore"],
            f"awp = {awp:.6g} m^2 >= 2 * lwl * (largest control half-breadth the angles allow, "
            f"{ymax:.6g} m) = {2 * lwl * ymax:.6g} m^2")
    return out


_FULLEST_WEDGE = {"eq17": float(flat_terms(0.0)[1]), "flat": float(flat_terms(1.0)[1])}
"""γ of the fullest section of each family (`diffhull._stations.flat_terms`, q → ∞)."""

STATION_RULES = {
    1: ("area, half-breadth, draught, deadrise_angle",
        (f"needs k*B^2 < 4S < 4*T_n*B - k*B^2 (q > 0; with sections='flat', "
         f"4S < 4*T_n*B - k*B^2/{1 / _FULLEST_WEDGE['flat']:g}): "
         "lower deadrise_angle or change the area/breadth/draught")),
    2: ("draught, centreline, deadrise_angle",
        "needs T_n > k*B/2 (the dead-rise line must stay below the waterline)"),
    4: ("deckline_height, draught", "the deck (deckline_height) must be above the waterline (draught)"),
    5: ("sac_area, wl_halfbreadth", "a station with zero waterline breadth must have zero area"),
    6: ("(all)", "station points are not finite"),
}


def station_problem_lines(hull) -> list[str]:
    """One line per infeasible station: where it is, its numbers and the rule it breaks."""
    st = hull.stations
    lines = []
    for i in np.nonzero(np.asarray(st.problem))[0]:
        prob = int(st.problem[i])
        lines.append(
            f"station {i} at x={float(st.x[i]):.4g} m (S={float(st.area[i]):.4g} m^2, "
            f"B={2 * float(st.halfbreadth[i]):.4g} m, T_n={float(st.local_draught[i]):.4g} m, "
            f"deadrise_angle={np.degrees(np.arctan(float(st.k[i]))):.4g} deg, "
            f"deckline_height={float(st.deck[i, 1]):.4g} m): {STATION_RULES[prob][1]}"
        )
    return lines
