"""Design parameters (Table 1 of Pérez & Clemente 2011) and static design options."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float


_HOST_SCALARS = (int, float, np.generic)


def _as_float(x) -> Array:
    """``x`` as a float64 JAX array. Python and NumPy values are converted by NumPy and put
    on the device, which compiles no XLA program (``jnp.asarray`` compiles one per shape)."""
    if isinstance(x, (*_HOST_SCALARS, np.ndarray)) or (
        isinstance(x, (list, tuple)) and all(isinstance(v, _HOST_SCALARS) for v in x)
    ):
        return jax.device_put(np.asarray(x, dtype=float))
    return jnp.asarray(x, dtype=float)


class Profile(eqx.Module):
    """A smooth function along the length, given by its values at a few positions.

    Positions ``x`` are fractions of the waterline length, ξ = x/LWL (0 the aft end,
    1 the fore end), so that boundaries scale with ``lwl`` and a change of ``lwl``
    moves no profile node across a station.
    ``Profile(x=[0, 0.5, 1], value=[0.1, 0.0, 0.5])`` is the C¹ piecewise-cubic
    Hermite interpolant of the points, with the slope at each node taken from the
    parabola through it and its two neighbours (one-sided parabolas at the ends), so
    quadratics are reproduced exactly. Outside ``[x[0], x[-1]]`` the end values are
    held constant. Both ``x`` and ``value`` are differentiable leaves.
    """

    x: Float[Array, " n"] = eqx.field(converter=_as_float)
    value: Float[Array, " n"] = eqx.field(converter=_as_float)

    def __check_init__(self):
        if self.x.ndim < 1 or self.x.shape != self.value.shape:
            raise ValueError(
                f"Profile x and value must be 1-D of equal length, got shapes "
                f"{self.x.shape} and {self.value.shape}"
            )

    def slopes(self) -> Float[Array, " n"]:
        return _slopes(jnp, self.x, self.value)

    def __call__(self, x: Float[ArrayLike, "..."], deriv: int = 0) -> Float[Array, "..."]:
        """Value (``deriv=0``) or slope (``deriv=1``) at ``x``."""
        return _hermite(jnp, self.x, self.value, jnp.asarray(x, dtype=float), deriv)


def _slopes(xp, x: Float[ArrayLike, " n"], y: Float[ArrayLike, " n"]) -> Float[ArrayLike, " n"]:
    """Node slopes of `Profile` (parabolas through each node and its neighbours), in the
    array namespace ``xp`` (``jax.numpy``, or ``numpy`` for the eager checks)."""
    n = x.shape[-1]
    if n == 1:
        return xp.zeros_like(y)
    h = xp.diff(x)
    d = xp.diff(y) / h
    if n == 2:
        return xp.stack([d[0], d[0]])
    h0, h1, d0, d1 = h[:-1], h[1:], d[:-1], d[1:]
    inner = (h1 * d0 + h0 * d1) / (h0 + h1)
    first = ((2 * h[0] + h[1]) * d[0] - h[0] * d[1]) / (h[0] + h[1])
    last = ((2 * h[-1] + h[-2]) * d[-1] - h[-1] * d[-2]) / (h[-1] + h[-2])
    return xp.concatenate([first[None], inner, last[None]])


def _hermite(
    xp, xs: Float[ArrayLike, " n"], ys: Float[ArrayLike, " n"], x: Float[ArrayLike, "..."], deriv: int
) -> Float[ArrayLike, "..."]:
    """`Profile.__call__` in the array namespace ``xp``: the cubic Hermite interpolant of
    ``(xs, ys)`` with `_slopes`, held constant outside ``[xs[0], xs[-1]]``."""
    n = xs.shape[-1]
    if n == 1:
        return xp.broadcast_to(ys[0], x.shape) * (1.0 if deriv == 0 else 0.0)
    ms = _slopes(xp, xs, ys)
    xc = xp.clip(x, xs[0], xs[-1])
    method = {"method": "compare_all"} if xp is jnp else {}
    i = xp.clip(xp.searchsorted(xs, xc, side="right", **method) - 1, 0, n - 2)
    h = xs[i + 1] - xs[i]
    s = (xc - xs[i]) / h
    y0, y1, m0, m1 = ys[i], ys[i + 1], ms[i] * h, ms[i + 1] * h
    if deriv == 0:
        h00 = 2 * s**3 - 3 * s**2 + 1
        h10 = s**3 - 2 * s**2 + s
        h01 = -2 * s**3 + 3 * s**2
        h11 = s**3 - s**2
        return h00 * y0 + h10 * m0 + h01 * y1 + h11 * m1
    if deriv == 1:
        g00 = 6 * s**2 - 6 * s
        g10 = 3 * s**2 - 4 * s + 1
        g01 = -6 * s**2 + 6 * s
        g11 = 3 * s**2 - 2 * s
        inside = (x >= xs[0]) & (x <= xs[-1])
        return xp.where(inside, (g00 * y0 + g10 * m0 + g01 * y1 + g11 * m1) / h, 0.0)
    raise ValueError(f"deriv must be 0 or 1, got {deriv}")


class HullParameters(eqx.Module):
    """Every design parameter of Table 1 (Pérez & Clemente 2011), SI units, angles in degrees.

    Coordinates: x forward from the aft end of the waterline (0 ≤ x ≤ ``lwl``),
    y the half-breadth (starboard, ≥ 0), z up from the baseline; the waterplane is
    z = ``draught``. Angles of the SAC are measured in its dimensional coordinates
    (tan α in m²/m), those of the waterline in metres per metre.

    **Fields:**

    - `displacement`: Disp, volume under the SAC, m³.
    - `lcb`: LCB, x of the centroid of the SAC area, m.
    - `x_max`: XMAX, x of the SAC maximum (its knot t = 0.5), m.
    - `sac_angle_aft`, `sac_angle_fore`: αI, αF, SAC end tangent angles, degrees
      (aft: rising forward; fore: falling forward).
    - `lwl`: LWL, waterline length, m.
    - `awp`: AWP, waterplane area (both sides), m².
    - `lcf`: LCF, x of the waterplane centroid, m.
    - `wl_angle_aft`, `wl_angle_fore`: α'I, α'F, waterline end tangent angles, degrees.
    - `draught`: T, height of the waterplane above the baseline, m.
    - `sac_area_aft`, `sac_area_fore`: sectional areas at x = 0 (transom) and x = LWL, m².
    - `wl_halfbreadth_aft`, `wl_halfbreadth_fore`: waterline half-breadths at the ends, m.
    - `centreline`: keel height z_k(x) above the baseline, m (a [`Profile`][] over
      ξ = x/LWL, as are the four below).
    - `deadrise_angle`: dead-rise angle β(x) at the keel, degrees from the horizontal.
    - `deckline_halfbreadth`, `deckline_height`: the deck edge (x, y_d(x), z_d(x)), m.
    - `deck_angle`: δ(x), angle of the station tangent at the deck edge, degrees from the
      horizontal (90° a vertical side, below 90° flare, above 90° tumblehome).
    """

    displacement: Float[Array, ""] = eqx.field(converter=_as_float)
    lcb: Float[Array, ""] = eqx.field(converter=_as_float)
    x_max: Float[Array, ""] = eqx.field(converter=_as_float)
    sac_angle_aft: Float[Array, ""] = eqx.field(converter=_as_float)
    sac_angle_fore: Float[Array, ""] = eqx.field(converter=_as_float)
    lwl: Float[Array, ""] = eqx.field(converter=_as_float)
    awp: Float[Array, ""] = eqx.field(converter=_as_float)
    lcf: Float[Array, ""] = eqx.field(converter=_as_float)
    wl_angle_aft: Float[Array, ""] = eqx.field(converter=_as_float)
    wl_angle_fore: Float[Array, ""] = eqx.field(converter=_as_float)
    draught: Float[Array, ""] = eqx.field(converter=_as_float)
    sac_area_aft: Float[Array, ""] = eqx.field(converter=_as_float)
    sac_area_fore: Float[Array, ""] = eqx.field(converter=_as_float)
    wl_halfbreadth_aft: Float[Array, ""] = eqx.field(converter=_as_float)
    wl_halfbreadth_fore: Float[Array, ""] = eqx.field(converter=_as_float)
    centreline: Profile
    deadrise_angle: Profile
    deckline_halfbreadth: Profile
    deckline_height: Profile
    deck_angle: Profile


SCALAR_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(HullParameters) if f.type != "Profile"
)
PROFILE_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(HullParameters) if f.type == "Profile"
)


class DesignOptions(eqx.Module):
    """Static sizes and tolerances of the pipeline (Python numbers, never traced).

    - `n_stations`: stations evenly spaced over [0, LWL], ends included.
    - `fit_degree`, `n_ctrl`: degree p and number of control points N + 1 of every
      fitted station (Sec. 3.4); shared by all stations.
    - `n_samples_under`, `n_samples_above`: sample points on the underwater (Eq. 17)
      and above-water (quadratic Bézier) parts of each station.
    - `fit_anchor`: the weight w of the fit's anchoring term ``(w·L)² Σ(t_k − s_k)²``
      (`fit_station`): it makes the fitted curve a unique minimiser, reached in a few
      Newton steps; a smaller w fits a little closer and needs more steps.
    - `fit_iterations`: bound on the Newton systems of each station's fit; a station that
      has not converged within it fails (`StationFits.converged`, status ``fit_tolerance``).
    - `projection_steps`: Newton steps of each point-to-curve projection (Eq. 20): the
      fit's start (foot points on the first curve) and its reported distances (foot points
      on the fitted curve, differentiated as exact foot points).
    - `tolerance`: largest allowed sample-to-curve distance of a fitted station, m.
    - `loft_degree`: degree in v of the lofted surface (lowered to n_stations - 1 if needed).
    - `solver_rtol`, `solver_atol`, `max_steps`: Newton settings of the SAC/WL solves
      (residuals are non-dimensional).
    - `closure`: correct the SAC/WL targets so that the final *surface* meets
      displacement, LCB, AWP and LCF (see `hydrostatics`); costs a few designs.
    - `closure_rtol`, `closure_max_steps`: tolerance (non-dimensional) and step bound
      of that fixed-point iteration.
    - `curves`: how the SAC and the waterline are built. ``"paper"``: the paper's cubic
      B-spline (5 control points) and Bézier (4) solved as 2×2 nonlinear systems
      (Secs. 3.1–3.2). ``"fair"``: explicit cubic B-splines y(x) with `curve_ctrl` control
      points whose ordinates minimise ∫y''² dx under the same constraints, with the
      ship-shape and station conditions as inequalities (a small convex QP; see
      ``diffhull._fair``): a far wider feasible design space.
    - `curve_ctrl`: control points of each fair curve.
    - `station_q`: ``(q_min, q_max)``, the range of Eq. (17)'s exponent q the fair SAC keeps
      every interior station in (q > 1: the keel tangent is β; large q: a boxy section).
    - `sections`: the stations' family under water, ``"auto"`` (the default) resolving to
      ``"eq17"`` with ``curves="paper"`` and to ``"flat"`` with ``curves="fair"``
      (`section_family`). ``"eq17"``: Eq. (17), z = k·y + p·y^q,
      which keeps the wedge under the deadrise line empty, so a station holds at most
      2·T_n·b − k·b² (its q → ∞). ``"flat"``: Eq. (17) up to q = q_max of `station_q`;
      fuller stations keep q_max and flatten the bottom from the deadrise angle at the
      keel towards the horizontal (`diffhull._stations.Stations`), up to
      (1 + q)·S = 2q·T_n·b − k·b²·(q·γ − α) at full flattening (about a fifth of the
      wedge at q = 10). The fair curves then let every station reach that: a wider design
      space for hulls with deadrise. The two families agree on every station Eq. (17)
      builds with q ≤ q_max.
    """

    n_stations: int = eqx.field(static=True, default=21)
    fit_degree: int = eqx.field(static=True, default=3)
    n_ctrl: int = eqx.field(static=True, default=9)
    n_samples_under: int = eqx.field(static=True, default=40)
    n_samples_above: int = eqx.field(static=True, default=20)
    fit_iterations: int = eqx.field(static=True, default=20)
    fit_anchor: float = eqx.field(static=True, default=0.07)
    projection_steps: int = eqx.field(static=True, default=3)
    tolerance: float = eqx.field(static=True, default=0.002)
    loft_degree: int = eqx.field(static=True, default=3)
    solver_rtol: float = eqx.field(static=True, default=1e-13)
    solver_atol: float = eqx.field(static=True, default=1e-13)
    max_steps: int = eqx.field(static=True, default=64)
    closure: bool = eqx.field(static=True, default=False)
    closure_rtol: float = eqx.field(static=True, default=1e-10)
    closure_max_steps: int = eqx.field(static=True, default=12)
    curves: str = eqx.field(static=True, default="paper")
    curve_ctrl: int = eqx.field(static=True, default=20)
    station_q: tuple[float, float] = eqx.field(static=True, default=(1.0, 10.0))
    sections: str = eqx.field(static=True, default="auto")

    def __check_init__(self):
        def need(name, ok, allowed):
            if not ok:
                raise ValueError(f"options.{name}={getattr(self, name)!r}; allowed: {allowed}")

        need("n_stations", isinstance(self.n_stations, int) and self.n_stations >= 2, "int >= 2")
        need("fit_degree", isinstance(self.fit_degree, int) and 1 <= self.fit_degree <= 7, "int in [1, 7]")
        need(
            "n_ctrl",
            isinstance(self.n_ctrl, int) and self.n_ctrl >= max(4, self.fit_degree + 1),
            f"int >= max(4, fit_degree + 1) = {max(4, self.fit_degree + 1)}",
        )
        need("n_samples_under", isinstance(self.n_samples_under, int) and self.n_samples_under >= 3, "int >= 3")
        need("n_samples_above", isinstance(self.n_samples_above, int) and self.n_samples_above >= 3, "int >= 3")
        need(
            "n_samples_under",
            self.n_samples_under + self.n_samples_above > self.n_ctrl + 2,
            f"n_samples_under + n_samples_above > n_ctrl + 2 = {self.n_ctrl + 2}",
        )
        need("fit_iterations", isinstance(self.fit_iterations, int) and self.fit_iterations >= 0, "int >= 0")
        need("fit_anchor", float(self.fit_anchor) > 0 and np.isfinite(self.fit_anchor), "finite float > 0")
        need("projection_steps", isinstance(self.projection_steps, int) and self.projection_steps >= 1, "int >= 1")
        need("tolerance", float(self.tolerance) > 0 and np.isfinite(self.tolerance), "finite float > 0")
        need("loft_degree", isinstance(self.loft_degree, int) and self.loft_degree >= 1, "int >= 1")
        need("max_steps", isinstance(self.max_steps, int) and self.max_steps >= 1, "int >= 1")
        need("curves", self.curves in ("paper", "fair"), "'paper' or 'fair'")
        need("curve_ctrl", isinstance(self.curve_ctrl, int) and 8 <= self.curve_ctrl <= 40, "int in [8, 40]")
        q = self.station_q
        need(
            "station_q",
            isinstance(q, tuple) and len(q) == 2 and all(isinstance(v, (int, float)) for v in q)
            and 0 < q[0] < q[1] and np.isfinite(q[1]),
            "a tuple (q_min, q_max) with 0 < q_min < q_max < inf",
        )
        need("sections", self.sections in ("auto", "eq17", "flat"), "'auto', 'eq17' or 'flat'")
        need("station_q", self.section_family != "flat" or q[1] >= 2, "q_max >= 2 with flat sections")

    @property
    def section_family(self) -> str:
        """`sections` resolved: ``"auto"`` is ``"flat"`` with ``curves="fair"`` and
        ``"eq17"`` with ``curves="paper"``."""
        if self.sections != "auto":
            return self.sections
        return "flat" if self.curves == "fair" else "eq17"
