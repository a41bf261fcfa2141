"""Errors and per-design status codes."""

from __future__ import annotations


class DesignError(ValueError):
    """A design that cannot be built; the message names the parameters and values."""


class ParameterError(DesignError):
    """An input parameter is not finite or out of its allowed range."""


class SACError(DesignError):
    """The SAC system (Sec. 3.1) has no realistic root from the starting point, or no fair
    SAC meets its constraints."""


class WaterlineError(DesignError):
    """The waterline system (Sec. 3.2) has no realistic root from the starting point, or no
    fair waterline meets its constraints."""


class StationError(DesignError):
    """A station (Sec. 3.3) cannot meet its area, breadth and angles."""


class FitError(DesignError):
    """A fitted station (Sec. 3.4) misses the distance tolerance."""


class LoftError(DesignError):
    """The loft (Sec. 3.5) produced a non-finite surface."""


class ConditioningWarning(UserWarning):
    """The SAC or waterline root is ill-conditioned (near a fold): see ``jacobian_condition``."""


class STATUS:
    """Integer status codes carried by every `Hull` (``hull.status``), as in ``optx.RESULTS``."""

    successful = 0
    invalid_input = 1
    sac_not_converged = 2
    sac_unrealistic = 3
    waterline_not_converged = 4
    waterline_unrealistic = 5
    station_infeasible = 6
    fit_tolerance = 7
    loft_failed = 8
    closure_failed = 9
    sac_infeasible = 10
    waterline_infeasible = 11

    messages: tuple[str, ...] = (
        "successful",
        "a parameter is NaN or infinite",
        "the SAC Newton solve did not converge (displacement, lcb, x_max, sac angles, lwl)",
        "the SAC root is not a ship shape: control points outside [0, lwl], not increasing, "
        "or negative areas (displacement, lcb, x_max, sac angles, sac end areas)",
        "the waterline Newton solve did not converge (awp, lcf, wl angles, lwl)",
        "the waterline root is not a ship shape: control points outside [0, lwl], not "
        "increasing, or negative half-breadths (awp, lcf, wl angles, wl end half-breadths)",
        "a station is infeasible: q <= 0, T_n <= k*B/2 or deck below the waterline "
        "(centreline, deadrise_angle, deckline, draught)",
        "a fitted station misses options.tolerance or its fit did not converge within "
        "options.fit_iterations; raise options.n_ctrl (see choose_n_ctrl)",
        "the lofted surface is not finite",
        "closure did not converge: the surface cannot be made to meet displacement, lcb, "
        "awp and lcf (options.closure_max_steps)",
        "no fair SAC meets displacement, lcb, x_max, the sac angles and end areas with areas "
        ">= 0 and one maximum at x_max (curves='fair')",
        "no fair waterline meets awp, lcf, the wl angles and end half-breadths inside the "
        "half-breadths that make every station buildable (curves='fair')",
    )

    errors: tuple[type[DesignError], ...] = (
        DesignError,
        ParameterError,
        SACError,
        SACError,
        WaterlineError,
        WaterlineError,
        StationError,
        FitError,
        LoftError,
        DesignError,
        SACError,
        WaterlineError,
    )
