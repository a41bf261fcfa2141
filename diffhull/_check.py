"""Eager feasibility checks: every violated precondition of a design at once."""

from __future__ import annotations


import numpy as np

from ._design import SAC_PARAMETERS, WATERLINE_PARAMETERS, curve_status, design, stage_message
from ._errors import STATUS
from ._params import DesignOptions, HullParameters
from ._rules import (  # noqa: F401  (re-exported: the rules are part of check's contract)
    CONDITION_WARN as CONDITION_WARN,
    STATION_RULES as STATION_RULES,
    Problem as Problem,
    _parameter_problems as _parameter_problems,
    station_problem_lines as station_problem_lines,
)

def check(params: HullParameters, options: DesignOptions | None = None) -> list[Problem]:
    """Every violated precondition of a design, at once (eager; not for use under jit).

    An empty list means the design succeeds. Rules, in order:

    1. Every parameter finite; scalars are scalars.
    2. Ranges: ``lwl``, ``draught``, ``displacement``, ``awp`` > 0; ``lcb``, ``x_max``,
       ``lcf`` in (0, lwl) (centroids and the maximum of curves over [0, lwl]); angles
       in (−90°, 90°) (finite tangents); end areas and half-breadths ≥ 0, an end area
       only with an end breadth (a station of zero breadth has zero area).
    3. Profiles: nodes in [0, 1], strictly increasing; on 1001 points along the length
       (between nodes too: the interpolant can overshoot) keel below the waterline
       (T_n > 0), 0 ≤ β < 90°, deck half-breadth ≥ 0, deck above the waterline,
       0 < δ < 180°.
    4. ``displacement < awp · max(T − z_k)``: Eq. 17 needs q > 0, i.e.
       ``4S < 4·T_n·B − k·B²`` with k = tan β ≥ 0, so every section has
       ``S < T_n·B``; integrating, ``Disp < max T_n · ∫B dx = max T_n · AWP``. The same
       rule at an open end: ``S < 2b·T_n − k·b²`` (flat sections, the fair curves'
       default: ``− k·b²/5``).
    5. With ``curves="paper"``: ``awp < 2·lwl·max y_i`` over the largest control
       half-breadths the waterline angles allow (``y0 + tan α'I·lwl``,
       ``y3 + tan α'F·lwl``): a realistic Bézier lies in its control polygon's convex
       hull with x1, x2 in [0, lwl]. (A fair waterline's interior ordinates are free.)
    6. If 1–5 hold, the design is run (eagerly, ``throw=False``) and every failure of
       its stages is reported: the SAC and waterline roots (none realistic), each
       infeasible station with its rule (``4S > k·B²``, ``4·T_n·B − 4S − k·B² > 0``,
       ``T_n > k·B/2``, deck above the waterline), each station missing the fit
       tolerance, closure.

    No bound on the displacement follows from the SAC angles alone: the SAC's middle
    control ordinate YP2 is free, so the largest area is not limited by αI, αF.
    """
    if options is None:
        options = DesignOptions()
    if not isinstance(params, HullParameters):
        raise TypeError(f"params must be a HullParameters, got {type(params).__name__}")
    problems = _parameter_problems(params, options)
    if problems:
        return problems
    hull = design(params, options, throw=False)
    if int(hull.status) == STATUS.successful:
        return []
    curve_names = {"sac": SAC_PARAMETERS, "waterline": WATERLINE_PARAMETERS}
    curves_ok = True
    for curve, (failed, unreal) in curve_status(options).items():
        solved = getattr(hull, curve)
        if not bool(solved.converged) or not bool(solved.realistic):
            curves_ok = False
            problems.append(Problem(curve_names[curve], stage_message(hull, options, failed if not bool(solved.converged) else unreal)))
    if not curves_ok:
        return problems  # stations are built from both curves
    problem = np.asarray(hull.stations.problem)
    if np.any(problem):
        for line, i in zip(station_problem_lines(hull), np.nonzero(problem)[0]):
            names = tuple(s.strip() for s in STATION_RULES[int(problem[i])][0].split(","))
            problems.append(Problem(names, line))
        return problems
    md = np.asarray(hull.fits.max_distance)
    for i in np.nonzero(~np.asarray(hull.fits.converged))[0]:
        problems.append(Problem(
            ("options.fit_iterations", "options.fit_anchor"),
            f"station {i} at x={float(hull.stations.x[i]):.4g} m: its fit did not converge within "
            f"options.fit_iterations = {options.fit_iterations}; raise fit_iterations or fit_anchor",
        ))
    for i in np.nonzero(md > options.tolerance)[0]:
        problems.append(Problem(
            ("options.n_ctrl", "options.tolerance"),
            f"station {i} at x={float(hull.stations.x[i]):.4g} m fits to {md[i] * 1000:.4g} mm "
            f"> options.tolerance = {options.tolerance * 1000:g} mm with options.n_ctrl = "
            f"{options.n_ctrl}; raise n_ctrl (diffhull.choose_n_ctrl)",
        ))
    if not problems:
        problems.append(Problem(("(design)",), stage_message(hull, options, int(hull.status))))
    return problems
