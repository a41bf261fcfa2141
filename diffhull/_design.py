"""One call: parameters → SAC → waterline → stations → fits → lofted surface."""

from __future__ import annotations

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from ._batching import one_design_at_a_time
from ._errors import STATUS, DesignError, ParameterError
from ._fit import fit_stations
from ._hull import Hull
from ._loft import loft
from ._params import PROFILE_FIELDS, SCALAR_FIELDS, DesignOptions, HullParameters
from ._sac import SAC, fair_sac, solve_sac
from ._stations import build_stations
from ._waterline import Waterline, fair_waterline, solve_waterline, station_areas


def _inputs_finite(params: HullParameters) -> Array:
    leaves = jax.tree_util.tree_leaves(params)
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf)) for leaf in leaves]))


def curve_status(options: DesignOptions) -> dict[str, tuple[int, int]]:
    """The `STATUS` codes of a curve (``"sac"``, ``"waterline"``) that did not converge and
    of one that is not realistic, as ``(not_converged, unrealistic)``, for the curve method
    of ``options``: with ``curves="fair"`` both are the curve's infeasible code."""
    if options.curves == "fair":
        return {"sac": (STATUS.sac_infeasible,) * 2, "waterline": (STATUS.waterline_infeasible,) * 2}
    return {
        "sac": (STATUS.sac_not_converged, STATUS.sac_unrealistic),
        "waterline": (STATUS.waterline_not_converged, STATUS.waterline_unrealistic),
    }


def solve_curves(params: HullParameters, options: DesignOptions) -> tuple[SAC, Waterline]:
    """The SAC (Sec. 3.1), then the waterline (Sec. 3.2). With ``curves="fair"``, where the
    SAC is realistic but no waterline keeps every station buildable for its areas, both
    curves are solved together (`diffhull._fair.joint_ordinates`, about the half-breadths
    those areas need) and replace the pair where that finds realistic ones. The fair curves
    of a vmapped batch are solved one design at a time (`one_design_at_a_time`), so that
    each design solves only the QPs its `jax.lax.cond` branches take."""
    if options.curves != "fair":
        sac = solve_sac(params, options)
        return sac, solve_waterline(params, options, sac=sac)
    return one_design_at_a_time(functools.partial(_fair_curves, options=options))(params)


def _fair_curves(params: HullParameters, options: DesignOptions) -> tuple[SAC, Waterline]:
    from ._fair import joint_ordinates, station_breadth_bounds

    sac = solve_sac(params, options)
    wl = solve_waterline(params, options, sac=sac)

    def joint():
        area = station_areas(params, sac, options)
        lo, hi, _ = station_breadth_bounds(params, area, options, meet=False)
        (c_sac, c_wl), ok, sac_ok, wl_ok = joint_ordinates(params, jnp.minimum(lo, hi), options)
        pair = (fair_sac(params, options, c_sac, ok, sac_ok),
                fair_waterline(params, options, c_wl, ok, wl_ok, jnp.ones_like(lo, bool)))
        use = pair[0].realistic & pair[1].realistic & pair[1].converged
        return jax.tree_util.tree_map(lambda a, b: jnp.where(use, a, b), pair, (sac, wl))

    rescue = sac.realistic & ~(wl.realistic & wl.converged)
    return jax.lax.cond(rescue, joint, lambda: (sac, wl))


def _stages(params: HullParameters, options: DesignOptions) -> Hull:
    sac, wl = solve_curves(params, options)
    stations = build_stations(params, sac, wl, options)
    fits = fit_stations(stations, options)
    surface, v = loft(fits, options.loft_degree)
    curve_codes = curve_status(options)
    status = jnp.select(
        [
            ~_inputs_finite(params),
            ~sac.converged,
            ~sac.realistic,
            ~wl.converged,
            ~wl.realistic,
            ~jnp.all(stations.feasible),
            ~jnp.all(fits.within_tolerance),
            ~jnp.all(jnp.isfinite(surface.control_points)),
        ],
        [
            STATUS.invalid_input,
            *curve_codes["sac"],
            *curve_codes["waterline"],
            STATUS.station_infeasible,
            STATUS.fit_tolerance,
            STATUS.loft_failed,
        ],
        STATUS.successful,
    )
    return Hull(params, params, sac, wl, stations, fits, surface, v, status)


_stages_compiled = eqx.filter_jit(_stages)
_CLOSURE_DEFAULTS = {name: getattr(DesignOptions(), name) for name in ("closure", "closure_rtol", "closure_max_steps")}


def _stages_jit(params: HullParameters, options: DesignOptions) -> Hull:
    """`_stages`, jitted, with the closure's options (which it does not read) reset and
    ``sections="auto"`` resolved (`DesignOptions.section_family`), so that open and closed
    designs of the same sizes, and the same section family named or implied, share one
    compiled program. Nested in `_design` with closure: traced once for the closure's step
    and the final hull; called on its own by `_design_on_host`; inside `_programs.enabled`
    (the command line) through the exported program kept across processes."""
    from ._programs import run

    shared = dataclasses.replace(options, **_CLOSURE_DEFAULTS, sections=options.section_family)
    return run("stages", _stages_compiled, params, shared)


def _design(params: HullParameters, options: DesignOptions) -> Hull:
    if not options.closure:
        return _stages(params, options)
    from ._closure import closed_curve_parameters

    curve, ok = closed_curve_parameters(params, options, _stages_jit)
    return _closed(params, curve, ok, _stages_jit(curve, options))


def _closed(params: HullParameters, curve: HullParameters, ok, hull: Hull) -> Hull:
    """The hull of the closure's ``curve`` parameters, its targets ``params``."""
    status = jnp.where(
        (hull.status == STATUS.successful) & ~ok, STATUS.closure_failed, hull.status
    )
    return dataclasses.replace(hull, params=params, curve_params=curve, status=status)


def _design_on_host(params: HullParameters, options: DesignOptions) -> Hull:
    """`_design` for concrete parameters: `_stages_jit`, and with closure its fixed point
    iterated from Python (`closed_curve_parameters_on_host`), so that only `_stages_jit`
    and the hydrostatics are compiled, not a program holding the design twice."""
    if not options.closure:
        return _stages_jit(params, options)
    from ._closure import closed_curve_parameters_on_host

    curve, ok = closed_curve_parameters_on_host(params, options, _stages_jit)
    hull = _stages_jit(curve, options)
    if int(hull.status) == STATUS.successful and not ok:  # `_closed`'s status, with no XLA program
        status = jax.device_put(np.asarray(STATUS.closure_failed, hull.status.dtype))
        hull = dataclasses.replace(hull, status=status)
    return dataclasses.replace(hull, params=params, curve_params=curve)


_design_jit = eqx.filter_jit(_design)


def _is_traced(tree) -> bool:
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


def _fmt(params: HullParameters, names) -> str:
    return ", ".join(f"{n}={float(getattr(params, n)):.6g}" for n in names)


SAC_PARAMETERS = ("displacement", "lcb", "x_max", "sac_angle_aft", "sac_angle_fore", "lwl",
                  "sac_area_aft", "sac_area_fore")
"""The parameters the SAC's root depends on (Sec. 3.1)."""
WATERLINE_PARAMETERS = ("awp", "lcf", "wl_angle_aft", "wl_angle_fore", "lwl", "wl_halfbreadth_aft",
                        "wl_halfbreadth_fore")
"""The parameters the waterline's root depends on (Sec. 3.2)."""


def _eager_error(hull: Hull, options: DesignOptions) -> DesignError:
    code = int(hull.status)
    return STATUS.errors[code](stage_message(hull, options, code))


def stage_message(hull: Hull, options: DesignOptions, code: int) -> str:
    """What went wrong in the stage that `STATUS` ``code`` names, with the values."""
    p = hull.params
    if code == STATUS.invalid_input:
        def non_finite(q):
            return [name for name in SCALAR_FIELDS + PROFILE_FIELDS
                    if not all(np.all(np.isfinite(np.asarray(leaf)))
                               for leaf in jax.tree_util.tree_leaves(getattr(q, name)))]

        bad = non_finite(p)
        if bad:
            return f"non-finite (NaN or inf) parameter(s): {', '.join(bad)}; all must be finite"
        # finite targets whose closure-corrected curve parameters overflowed
        grown = non_finite(hull.curve_params)
        big = sorted(SCALAR_FIELDS, key=lambda n: -abs(float(getattr(p, n))))[:3]
        return (f"the closure's corrected {', '.join(grown) or 'parameters'} overflowed to NaN or inf; "
                f"the largest parameters are {_fmt(p, big)}")
    if code in (STATUS.sac_not_converged, STATUS.sac_unrealistic):
        cp = np.asarray(hull.sac.control_points)
        what = "did not converge" if code == STATUS.sac_not_converged else "has no realistic root"
        return (
            f"SAC {what} for {_fmt(p, SAC_PARAMETERS)}; reached control polygon x={np.round(cp[:, 0], 4).tolist()}, "
            f"area={np.round(cp[:, 1], 4).tolist()}, residual={np.asarray(hull.sac.residual).tolist()} "
            f"(a ship-like SAC needs x increasing inside [0, lwl] and areas >= 0)"
        )
    if code in (STATUS.waterline_not_converged, STATUS.waterline_unrealistic):
        cp = np.asarray(hull.waterline.control_points)
        what = "did not converge" if code == STATUS.waterline_not_converged else "has no realistic root"
        return (
            f"waterline {what} for {_fmt(p, WATERLINE_PARAMETERS)}; reached control polygon x={np.round(cp[:, 0], 4).tolist()}, "
            f"half-breadth={np.round(cp[:, 1], 4).tolist()}, residual={np.asarray(hull.waterline.residual).tolist()} "
            f"(a ship-like waterline needs x increasing inside [0, lwl] and half-breadths >= 0)"
        )
    if code == STATUS.sac_infeasible:
        from ._fair import explain_sac

        return explain_sac(hull.curve_params, options)
    if code == STATUS.waterline_infeasible:
        from ._fair import explain_waterline

        area = np.asarray(station_areas(hull.curve_params, hull.sac, options))
        return (explain_waterline(hull.curve_params, area, options) + "; nor do a SAC and a waterline "
                "solved together keep every station buildable with one widest point")
    if code == STATUS.station_infeasible:
        from ._rules import station_problem_lines

        return "infeasible stations:\n  " + "\n  ".join(station_problem_lines(hull))
    if code == STATUS.fit_tolerance:
        md = np.asarray(hull.fits.max_distance)
        stuck = np.nonzero(~np.asarray(hull.fits.converged))[0]
        if stuck.size:
            return (
                f"station fit did not converge within options.fit_iterations={options.fit_iterations} "
                f"Newton steps at station(s) {stuck.tolist()} (x={np.round(np.asarray(hull.stations.x)[stuck], 4).tolist()} m); "
                f"raise options.fit_iterations or options.fit_anchor"
            )
        worst = int(np.argmax(md))
        return (
            f"station fit misses options.tolerance={options.tolerance} m with options.n_ctrl="
            f"{options.n_ctrl}, options.fit_degree={options.fit_degree}: largest distance "
            f"{md[worst]:.4g} m at station {worst} (x={float(hull.stations.x[worst]):.4g} m); "
            f"raise n_ctrl (diffhull.choose_n_ctrl finds the smallest that meets it)"
        )
    return STATUS.messages[code]


def _warn_conditioning(hull: Hull) -> None:
    import warnings

    from ._rules import CONDITION_WARN
    from ._errors import ConditioningWarning

    for name, solved in (("SAC", hull.sac), ("waterline", hull.waterline)):
        cond = float(solved.jacobian_condition)
        if cond > CONDITION_WARN:  # inf (singular) warns too; NaN means the solve failed
            warnings.warn(
                f"the {name} system's Jacobian has condition number {cond:.3g} > {CONDITION_WARN:.0e} "
                f"at its root: the design is near a fold (SPEC trap 4), so small parameter changes "
                f"move the curve a lot and gradients through it are large",
                ConditioningWarning,
                stacklevel=3,
            )


def design(
    params: HullParameters, options: DesignOptions | None = None, *, throw: bool = True
) -> Hull:
    """Design a hull from its Table 1 parameters (Sections 3.1–3.5).

    **Arguments:**

    - `params`: a `HullParameters`.
    - `options`: a `DesignOptions` (static sizes); defaults to `DesignOptions()`.
    - `throw`: raise on failure. Called eagerly, a `DesignError` subclass naming the
      parameters and values; under `jax.jit` / `jax.vmap`, through `eqx.error_if`.
      With `throw=False` the `Hull` carries its `status` code instead.

    **Returns:** a `Hull`.

    With ``options.closure``, called on concrete parameters the closure's fixed point is
    iterated from Python over the compiled design and hydrostatics (one design program to
    compile); traced (under `jax.jit`, `jax.vmap`, `jax.grad`) it is
    `optimistix.fixed_point` with its implicit adjoint. Both take the same steps and
    stopping rule and agree to rounding.
    """
    if options is None:
        options = DesignOptions()
    if not isinstance(params, HullParameters):
        raise TypeError(f"params must be a HullParameters, got {type(params).__name__}")
    traced = _is_traced(params)
    if not traced:
        for name in SCALAR_FIELDS:
            if np.ndim(getattr(params, name)) != 0:
                raise ValueError(
                    f"params.{name} must be a scalar, got shape {np.shape(getattr(params, name))}; "
                    "use jax.vmap for batches"
                )
    if throw and not traced:
        from ._rules import _parameter_problems

        problems = _parameter_problems(params, options)
        if problems:
            raise ParameterError("invalid parameters:\n  " + "\n  ".join(map(str, problems)))
    hull = _design_jit(params, options) if traced else _design_on_host(params, options)
    if not traced:
        _warn_conditioning(hull)
    if not throw:
        return hull
    if not traced:
        if int(hull.status) != STATUS.successful:
            raise _eager_error(hull, options)
        return hull
    checked = eqx.branched_error_if(
        hull.surface.control_points,
        hull.status != STATUS.successful,
        hull.status,
        STATUS.messages,
    )
    return eqx.tree_at(lambda h: h.surface.control_points, hull, checked)


def choose_n_ctrl(
    params: HullParameters,
    options: DesignOptions | None = None,
    *,
    max_ctrl: int = 24,
) -> int:
    """Smallest ``n_ctrl`` whose fitted stations all meet ``options.tolerance`` (Sec. 3.4).

    The paper raises the number of control points until the tolerance holds; this does
    that eagerly (not under jit), from ``max(4, fit_degree + 1)`` up to ``max_ctrl``.
    Raises `FitError` if none does, and the stage's `DesignError` if the design fails
    for another reason.
    """
    from ._errors import FitError

    if options is None:
        options = DesignOptions()
    start = max(4, options.fit_degree + 1)
    best = None
    for n in range(start, max_ctrl + 1):
        opts = dataclasses.replace(options, n_ctrl=n)
        hull = design(params, opts, throw=False)
        code = int(hull.status)
        if code == STATUS.successful:
            return n
        if code != STATUS.fit_tolerance:
            raise _eager_error(hull, opts)
        best = float(jnp.max(hull.fits.max_distance))
    raise FitError(
        f"no n_ctrl in [{start}, {max_ctrl}] meets options.tolerance={options.tolerance} m "
        f"(largest distance {best:.4g} m with n_ctrl={max_ctrl}); raise max_ctrl or the tolerance"
    )
