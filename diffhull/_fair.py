"""Fair curves: the SAC and waterline as fairness-optimal explicit B-splines (``curves="fair"``).

With the control-point abscissae fixed at the Greville abscissae of a clamped knot vector
graded towards both ends (`fair_knots`, scaled by LWL), X(t) = LWL·t and the curve is an
explicit function y(x) whose ordinates ``c`` enter every Table 1 constraint linearly: the end values, the end slopes
(tan αI, −tan αF), ∫y dx and ∫x·y dx, and for the SAC y'(XMAX) = 0. The ordinates minimise
the fairness energy ∫y''² dx under those equalities and under the ship-shape and station
conditions as linear inequalities sampled along x:

- SAC (solved first): y ≥ 0; y' ≥ 0 on (0, XMAX), y' ≤ 0 on (XMAX, LWL).
- Waterline: y ≥ 0; at every interior station, the half-breadth bounds of
  `station_breadth_bounds` for the SAC's area there (Eq. 17's q within
  ``options.station_q``, or with ``sections="flat"`` up to a fully flattened bottom at
  q_max, T_n > k·b with a 2 % margin, b no wider than the deckline and,
  where the waterline allows it, the above-water tangents meeting well between C1 and
  C2); one widest point: the fairest of the optimum without that condition and those
  with y' ≥ 0 before x_w and ≤ 0 after (x_w on a grid of candidates) that has one.
- Both together (`joint_ordinates`), where no such waterline exists for the SAC's areas:
  the station condition couples each station's area and half-breadth.

Each problem is a small convex QP (`diffhull._qp`). A Mehrotra primal–dual interior point
in the null space of the equalities finds its active set; the KKT system of the equalities
and the active inequalities is then solved exactly, so the equalities hold to rounding and
derivatives (forward and reverse) are those of that linear solve: exact wherever the
active set does not change.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ._bspline import _basis_numpy, basis
from ._params import DesignOptions, HullParameters
from ._qp import QP, solve_qp, unit_rows
from ._stations import (
    _cross,
    above_water_legs,
    flat_head,
    flat_section,
    flat_wedge,
    q_terms,
    station_geometry,
)

FAIR_DEGREE = 3
_SAMPLES = 48  # inequality samples along the whole length (positivity, deck)
_SIDE = 40  # least monotonicity samples on each side of the waterline's widest point
_SAC_SIDE = 80  # and of the SAC's maximum (its joint solutions can have a shoulder)
_WIDEST = tuple(np.linspace(0.15, 0.85, 15))  # candidate widest points x_w/LWL of the waterline
_HEAD_MARGIN = 0.02  # k·b ≤ (1 − margin)·T_n
_LEG = (0.35, 0.15)  # least legs of a station's above-water Bézier from C1 and from C2 / chord C1C2
_JOINT_PASSES = 12  # most relinearisations of the joint SAC and waterline's station condition
_GRADING = 0.9  # the knots' end grading a in t = s − a·sin(2πs)/(2π), 0 (uniform) ≤ a ≤ 1


@functools.lru_cache(maxsize=16)
def fair_knots(n_ctrl: int) -> tuple[float, ...]:
    """Clamped cubic knot vector with ``n_ctrl`` control points on [0, 1], its interior knots
    t = s − a·sin(2πs)/(2π) (a = `_GRADING`) of uniform s: spans shrink towards both ends
    (the first to about (1 − a) of the uniform one), so that a curve can leave its
    prescribed end value and slope within the first and last stations' spacing and still
    meet the station conditions there."""
    s = np.linspace(0.0, 1.0, n_ctrl - FAIR_DEGREE + 1)[1:-1]
    inner = s - _GRADING * np.sin(2 * np.pi * s) / (2 * np.pi)
    return tuple([0.0] * (FAIR_DEGREE + 1) + inner.tolist() + [1.0] * (FAIR_DEGREE + 1))


@functools.lru_cache(maxsize=16)
def _static(n_ctrl: int):
    """Greville abscissae, ∫N_i dt, ∫t·N_i dt and the Gram matrix ∫N_i''·N_j'' dt (exact:
    Gauss–Legendre with 4 nodes per span)."""
    knots = np.asarray(fair_knots(n_ctrl))
    p = FAIR_DEGREE
    greville = np.array([knots[i + 1 : i + p + 1].mean() for i in range(n_ctrl)])
    breaks = np.unique(knots)
    g, w = np.polynomial.legendre.leggauss(4)
    a, b = breaks[:-1, None], breaks[1:, None]
    t = (0.5 * (b - a) * g + 0.5 * (a + b)).ravel()
    wt = (0.5 * (b - a) * w).ravel()
    n0 = _basis_numpy(knots, p, t, 0)
    n2 = _basis_numpy(knots, p, t, 2)
    integral = wt @ n0
    moment = (wt * t) @ n0
    gram = (n2 * wt[:, None]).T @ n2
    return knots, greville, integral, moment, gram


def _rows(knots, t, deriv=0) -> Array:
    """Basis rows at ``t``: NumPy constants for static ``t`` (no traced basis to compile)."""
    if isinstance(t, np.ndarray):
        return jnp.asarray(_basis_numpy(np.asarray(knots), FAIR_DEGREE, t, deriv))
    return basis(np.asarray(knots), FAIR_DEGREE, t, deriv)


def _equalities(n, L, y0, y1, slope0, slope1, area, moment, scale):
    """Rows and right sides (scaled ordinates ĉ = c/scale) of the end values, end slopes
    (dy/dx), ∫y dx and ∫x·y dx."""
    knots, _, integral, mom, _ = _static(n)
    ends = _rows(knots, np.array([0.0, 1.0]), 1)
    e0 = jnp.zeros(n).at[0].set(1.0)
    e1 = jnp.zeros(n).at[-1].set(1.0)
    A = jnp.stack([e0, e1, ends[0], ends[1], jnp.asarray(integral), jnp.asarray(mom)])
    b = jnp.stack([y0, y1, slope0 * L, slope1 * L, area / L, moment / L**2]) / scale
    return A, b


def _numpy_rows(knots, t, deriv=0):
    """`_rows` by NumPy for any concrete ``t`` (the eager explanations)."""
    return _basis_numpy(np.asarray(knots), FAIR_DEGREE, np.asarray(t, dtype=float), deriv)


def _sac_equalities(p: HullParameters, options: DesignOptions, rows=_rows):
    """The fair SAC's equalities ``A ĉ = b`` in its scaled ordinates ĉ = c/scale: the
    `_equalities` (ends, end slopes, displacement, its moment about x = 0, rows 0–5), then
    y'(XMAX) = 0, that basis row from ``rows``. Returns ``(A, b, scale)``."""
    n = options.curve_ctrl
    L = p.lwl
    scale = p.displacement / L
    A, b = _equalities(
        n, L, p.sac_area_aft, p.sac_area_fore,
        jnp.tan(jnp.deg2rad(p.sac_angle_aft)), -jnp.tan(jnp.deg2rad(p.sac_angle_fore)),
        p.displacement, p.displacement * p.lcb, scale,
    )
    tau = p.x_max / L
    A = jnp.concatenate([A, rows(_static(n)[0], tau[None], 1)])
    b = jnp.concatenate([b, jnp.zeros(1)])
    return A, b, scale


def _waterline_equalities(p: HullParameters, options: DesignOptions):
    """The fair waterline's `_equalities` ``A ĉ = b`` (ends, end slopes, AWP/2, its moment
    about x = 0, rows 0–5) in its scaled ordinates ĉ = c/scale. Returns ``(A, b, scale)``."""
    L = p.lwl
    scale = p.awp / (2 * L)
    A, b = _equalities(
        options.curve_ctrl, L, p.wl_halfbreadth_aft, p.wl_halfbreadth_fore,
        jnp.tan(jnp.deg2rad(p.wl_angle_aft)), -jnp.tan(jnp.deg2rad(p.wl_angle_fore)),
        0.5 * p.awp, 0.5 * p.awp * p.lcf, scale,
    )
    return A, b, scale


def sides(n_ctrl: int) -> tuple[int, int]:
    """Slope samples on each side of the waterline's widest point and of the SAC's maximum:
    `_SIDE` and `_SAC_SIDE`, or 3 and 6 per knot span where that is more (with more control
    points a curve can rise between fewer samples)."""
    spans = n_ctrl - FAIR_DEGREE
    return max(_SIDE, 3 * spans), max(_SAC_SIDE, 6 * spans)


def _check_t(n_ctrl: int) -> np.ndarray:
    """The ship-shape test's grid, 8·side + 1 points (`sides`): four per slope sample of the
    waterline's rows, two or more per sample of the SAC's."""
    return np.linspace(0.0, 1.0, 8 * sides(n_ctrl)[0] + 1)


def _station_xi(options: DesignOptions) -> np.ndarray:
    return np.linspace(0.0, 1.0, options.n_stations)[1:-1]


def _realistic_shape(c, knots, t_split):
    """Ship-shape test of an explicit curve on a grid finer than the constraints' samples
    (`_check_t`): y ≥ 0, y' ≥ 0 before ``t_split`` and ≤ 0 after, each to 10⁻³ of the
    largest |y| or |y'| (between samples the sampled constraints can be missed by that
    much)."""
    t = _check_t(len(knots) - FAIR_DEGREE - 1)
    y = _rows(knots, t) @ c
    d = _rows(knots, t, 1) @ c
    ty = 1e-3 * jnp.max(jnp.abs(y))
    td = 1e-3 * jnp.max(jnp.abs(d))
    near = jnp.abs(t - t_split) <= t[1]
    ok_d = jnp.where(t < t_split, d >= -td, d <= td) | near
    return jnp.all(y >= -ty) & jnp.all(ok_d)


def _shape_rows(knots, t_split, side: int):
    """Inequality rows ``G ĉ ≤ 0`` for y ≥ 0 and one maximum at ``t_split`` (``side``
    samples of the slope on each side)."""
    tp = np.linspace(0.0, 1.0, _SAMPLES + 1)
    frac = np.linspace(0.0, 1.0, side + 2)[1:-1]
    before = t_split * frac
    after = t_split + (1.0 - t_split) * frac
    return jnp.concatenate([
        -_rows(knots, tp),
        -_rows(knots, before, 1),
        _rows(knots, after, 1),
    ])


def _bisect_decreasing(phi, lo, hi, iterations: int = 60):
    """Smallest b in [lo, hi] with phi(b) ≤ 0 for phi decreasing (elementwise), by
    bisection on gradient-stopped inputs; ``hi`` where phi(hi) > 0."""
    def body(_, bracket):
        a, c = bracket
        m = 0.5 * (a + c)
        down = phi(m) <= 0
        return jnp.where(down, a, m), jnp.where(down, m, c)

    _, c = jax.lax.fori_loop(0, iterations, body, (lo, hi))
    return c


def station_breadth_bounds(p: HullParameters, area, options: DesignOptions, meet: bool | Bool[Array, ""] = True):
    """Half-breadth bounds ``lo ≤ b ≤ hi`` at the interior stations that make each one
    buildable (Sec. 3.3) with sectional area ``area`` (from the SAC): Eq. (17)'s q within
    ``options.station_q`` (with ``sections="flat"``, fuller up to a fully flattened bottom
    at q_max), T_n > k·b (2 % margin) and b no wider than the deckline; with
    ``meet`` (a bool, or traced), also the above-water tangents meeting between C1 and C2
    with the quadratic Bézier's legs from C1 and from C2 at least `_LEG` of the chord C1C2
    (`diffhull._stations.above_water_legs`), so that no station turns sharply at the
    waterline or the deck (a turn the station fit cannot follow). Returns
    ``(lo, hi, possible)``: ``possible`` is False where no breadth satisfies them all.

    Below the breadth of q = q_min, q(b) and the deck-side leg's shortfall decrease with b
    and the waterline-side leg decreases, so each bound is one bisection there.
    Derivatives: one Newton step from the gradient-stopped bisection root (the
    implicit-function derivative) where the root is interior."""
    _, tn, k, yd, zd, delta = station_geometry(p, jnp.asarray(_station_xi(options)))
    q_min, q_max = options.station_q

    def q_of(b, S, k, tn):
        num, den = q_terms(S, b, k, tn)
        return jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), jnp.inf)

    def section(b, S, k, tn):
        """The station's ``(q, a, head)`` at half-breadth b: Eq. (17)'s q (inf where too
        full for it) and head T_n − k·b; with ``sections="flat"``, `flat_section`'s q and
        flattening a where it flattens (q inf where too full even so)."""
        q = q_of(b, S, k, tn)
        if options.section_family != "flat":
            return q, None, tn - k * b
        q_f, a, ok = flat_section(S, b, k, tn, q_max)
        return jnp.where(a > 0, jnp.where(ok, q_f, jnp.inf), q), a, flat_head(tn, k, b, a)

    def legs(b, S, k, tn, yd, zd, delta):
        """``(f1, f2)`` at half-breadth b with the station's section there (`section`): the
        legs from C1 and from C2 over the chord, less `_LEG`, each times the sine between
        the tangents: sin(δ − φ) − _LEG[0]·sin(δ − θ) and sin(φ − θ) − _LEG[1]·sin(δ − θ)
        (θ, φ the C1 tangent's and the chord's angles), so no pole where the tangents are
        parallel; f1 decreases and f2 increases with b."""
        q, a, head = section(b, S, k, tn)
        finite = jnp.isfinite(q)
        _, _, d1, d2, chord, *_ = above_water_legs(
            b, jnp.where(finite, q, 1.0), k, head, yd, zd, p.draught, delta, flattening=a)
        length = jnp.linalg.norm(chord, axis=-1)
        finite = finite & (length > 0)
        u = chord / jnp.where(finite, length, 1.0)[..., None]
        sine = _cross(d1, d2)
        f1, f2 = _cross(u, d2) - _LEG[0] * sine, _cross(d1, u) - _LEG[1] * sine
        return jnp.where(finite, f1, jnp.inf), jnp.where(finite, f2, -jnp.inf)

    def fullness(b, S, k, tn):
        """≤ 0 where the station is no fuller than `station_q`'s q_max allows, decreasing in
        b: Eq. (17)'s q/q_max − 1; with ``sections="flat"``, (1 + q)·S − 2q·T_n·b + c·k·b²
        over 2q·T_n·b at q = q_max, c = `flat_wedge` (decreasing up to b = q·T_n/(c·k),
        beyond the head bound)."""
        if options.section_family != "flat":
            return q_of(b, S, k, tn) / q_max - 1.0
        return ((1 + q_max) * S + flat_wedge(q_max) * k * b**2) / (2 * q_max * tn * b) - 1.0

    def phi(b, S, k, tn, yd, zd, delta):
        full = fullness(b, S, k, tn)
        return jnp.where(meet, jnp.maximum(full, -legs(b, S, k, tn, yd, zd, delta)[1]), full)

    def psi(b, S, k, tn, yd, zd, delta):
        return legs(b, S, k, tn, yd, zd, delta)[0]

    hi = jnp.where(k > 0, (1 - _HEAD_MARGIN) * tn / jnp.where(k > 0, k, 1.0), jnp.inf)
    args = (area, k, tn, yd, zd, delta)
    sg = [jax.lax.stop_gradient(v) for v in args]
    b_cap = jnp.minimum(jax.lax.stop_gradient(hi), 1e3 * jnp.maximum(jax.lax.stop_gradient(p.lwl), 1.0))
    b_floor = jnp.full_like(b_cap, 1e-9)
    b_qmin = _bisect_decreasing(lambda b: q_of(b, *sg[:3]) - q_min, b_floor, b_cap)
    # searched below q = q_min only: far outboard of it the legs turn back
    b_top = jnp.minimum(b_cap, b_qmin)
    lo_root = _bisect_decreasing(lambda b: phi(b, *sg), b_floor, b_top)

    def polish(root, fn, args):
        f, df = jax.jvp(lambda b: fn(b, *args), (root,), (jnp.ones_like(root),))
        inner = jnp.isfinite(f) & (df != 0) & (root > b_floor) & (root < b_cap)
        step = jnp.where(inner, f / jnp.where(inner, df, 1.0), 0.0)
        return root - jnp.where(inner, step - jax.lax.stop_gradient(step), 0.0)

    lo = polish(lo_root, phi, args)
    b_q = polish(b_qmin, lambda b, S, k, tn, *_: q_of(b, S, k, tn) - q_min, args)
    # a bisection that ends at its cap found no root below it: the bound is the cap itself
    hi = jnp.where(b_qmin < b_cap, jnp.minimum(hi, b_q), hi)
    possible = phi(lo_root, *sg) <= 1e-9
    # the waterline-side leg shrinks as b grows: b at most where it is _LEG of the chord
    b_leg = _bisect_decreasing(lambda b: psi(b, *sg), lo_root, b_top)
    hi = jnp.where(meet & (b_leg < b_top), jnp.minimum(hi, polish(b_leg, psi, args)), hi)
    possible = possible & (~meet | (psi(lo_root, *sg) >= -1e-9))
    hi = jnp.minimum(hi, yd)  # no wider than the deckline
    lo = jnp.where(lo_root < b_top, lo, hi)
    return lo, hi, possible & (lo <= hi)


def _waterline_qps(p: HullParameters, lo, hi, options: DesignOptions):
    """The fair waterline's QPs (scaled ordinates) for station half-breadth bounds
    ``lo ≤ b ≤ hi`` (``hi`` may be inf), stacked: without the one-maximum rows (zero rows,
    which the solver drops), then with them for every candidate widest point of `_WIDEST`.
    Returns ``((H, A, b, G, h), scale)``, G and h with a leading candidate axis."""
    n = options.curve_ctrl
    knots, _, _, _, gram = _static(n)
    A, b, scale = _waterline_equalities(p, options)
    A, b = unit_rows(A, b)
    H = jnp.asarray(gram / np.max(np.abs(gram)))
    tp = np.linspace(0.0, 1.0, _SAMPLES + 1)
    rows_st = _rows(knots, _station_xi(options))
    finite_hi = jnp.isfinite(hi)
    base_G = jnp.concatenate([-_rows(knots, tp), -rows_st, rows_st * finite_hi[:, None]])
    base_h = jnp.concatenate([jnp.zeros(tp.shape), -lo / scale, jnp.where(finite_hi, hi, 0.0) / scale])
    G = jax.vmap(lambda rows: jnp.concatenate([base_G, rows]))(_widest_rows(knots, n))
    h = jnp.concatenate([base_h, jnp.zeros(2 * sides(n)[0])])
    G, h = jax.vmap(lambda g: unit_rows(g, h))(G)
    return (H, A, b, G, h), scale


def _widest_rows(knots, n: int):
    """The waterline's one-maximum rows for each candidate of `_WIDEST`, after a block of
    zero rows (no such condition), stacked: shape (1 + len(_WIDEST), 2·side, n), ``side``
    from `sides`."""
    side = sides(n)[0]
    return jnp.stack([jnp.zeros((2 * side, n))]
                     + [_shape_rows(knots, np.float64(ts), side)[_SAMPLES + 1 :] for ts in _WIDEST])


def _one_widest(c, knots):
    """`_realistic_shape` about the curve's own widest point: its largest ordinate on the
    test's grid (a candidate's widest point may lie a little off its split, between the
    sampled rows)."""
    t = _check_t(len(knots) - FAIR_DEGREE - 1)
    widest = jnp.asarray(t)[jnp.argmax(_rows(knots, t) @ jax.lax.stop_gradient(c))]
    return _realistic_shape(c, knots, widest)


def _choose(i, last: int, result, chosen, one_widest):
    """One step of `_fairest_candidate`: candidate ``i``'s `solve_qp` ``result`` against
    the ``chosen`` ``(index, c, ok, good, energy)`` so far (`_unchosen` before the first).
    Returns the new chosen and whether the choice is made: candidate 0 (no one-maximum
    rows) good or proven infeasible, or candidate ``last`` solved."""
    c_i, ok_i, energy_i, infeasible = result
    good_i = ok_i & one_widest(c_i)
    energy_i = jnp.where(good_i, energy_i, jnp.inf)
    take = (i <= 1) | (energy_i < chosen[4])
    chosen = jax.tree_util.tree_map(lambda new, old: jnp.where(take, new, old), (i, c_i, ok_i, good_i, energy_i), chosen)
    return chosen, ((i == 0) & (good_i | infeasible)) | (i == last)


def _unchosen(n: int):
    """`_choose`'s ``(index, c, ok, good, energy)`` before the first candidate."""
    no = jnp.asarray(False)
    return jnp.asarray(0), jnp.zeros(n), no, no, jnp.asarray(jnp.inf)


def _fairest_candidate(solve, G, h, one_widest):
    """The QP without the one-maximum rows (``G[0]``, ``h[0]``) where its solution has one
    widest point (``one_widest``) or its rows are proven infeasible (each candidate adds
    rows to them, so then so is every candidate); else the lowest-energy verified
    candidate of ``G[1:]`` with one widest point (the first of them where none is). The
    QPs are solved in turn in one `jax.lax.while_loop`, so the program holds one copy of
    the solver and each QP takes only its own branches. Returns ``(index, c, ok, good)``,
    ``good`` verified with one widest point."""

    def step(carry):
        i, chosen, _ = carry
        chosen, done = _choose(i, G.shape[0] - 1, solve(G[i], h[i]), chosen, one_widest)
        return i + 1, chosen, done

    start = (jnp.asarray(0), _unchosen(G.shape[-1]), jnp.asarray(False))
    _, (best, c, ok, good, _), _ = jax.lax.while_loop(lambda carry: ~carry[-1], step, start)
    return best, c, ok, good


def _solve_waterline_qps(p, lo, hi, options):
    """`_fairest_candidate` of the `_waterline_qps` for bounds ``lo``, ``hi``. Returns
    ``((c, ok, realistic), scale)``, ``c`` scaled."""
    (H, A, b, G, h), scale = _waterline_qps(p, lo, hi, options)
    knots = _static(options.curve_ctrl)[0]

    def solve(g, hh):
        return solve_qp(QP(H, A, b, g, hh))

    _, c, ok, good = _fairest_candidate(solve, G, h, lambda c: _one_widest(c, knots))
    return (c, ok, good), scale


def fair_waterline_ordinates(p: HullParameters, area, options: DesignOptions):
    """Half-breadth ordinates of the fair waterline, kept inside `station_breadth_bounds` for
    the SAC's ``area`` at the interior stations: those with the above-water tangents meeting
    (every station a quadratic Bézier above water) where that waterline exists, else those
    without (some stations then cubic above water).
    Returns ``(c, ok, realistic, possible)``."""

    def attempt(carry):
        i, *_ = carry
        lo, hi, possible = station_breadth_bounds(p, area, options, meet=i == 0)
        (c, ok, realistic), scale = _solve_waterline_qps(p, lo, hi, options)
        return i + 1, c * scale, ok, realistic, possible, (realistic & jnp.all(possible)) | (i == 1)

    no = jnp.asarray(False)
    start = (jnp.asarray(0), jnp.zeros(options.curve_ctrl), no, no, jnp.zeros(_station_xi(options).shape, bool), no)
    _, c, ok, realistic, possible, _ = jax.lax.while_loop(lambda carry: ~carry[-1], attempt, start)
    return _exact_ends(c, p.wl_halfbreadth_aft, p.wl_halfbreadth_fore), ok, realistic, possible


def fair_sac_ordinates(p: HullParameters, options: DesignOptions):
    """Area ordinates of the fair SAC (y ≥ 0, one maximum at XMAX); returns
    ``(c, ok, realistic)``."""
    knots, _, _, _, gram = _static(options.curve_ctrl)
    A, b, scale = _sac_equalities(p, options)
    A, b = unit_rows(A, b)
    tau = p.x_max / p.lwl
    H = jnp.asarray(gram / np.max(np.abs(gram)))
    G = _shape_rows(knots, tau, sides(options.curve_ctrl)[1])
    h = jnp.zeros(G.shape[0])
    c, ok, *_ = solve_qp(QP(H, A, b, *unit_rows(G, h)))
    realistic = ok & _realistic_shape(c, knots, tau)
    return _exact_ends(c * scale, p.sac_area_aft, p.sac_area_fore), ok, realistic


def _joint_station_rows(p: HullParameters, b0, options: DesignOptions, s_sac, s_wl):
    """Eq. (17)'s station condition as rows ``G z ≤ h`` on the joint ordinates z = (ĉ_SAC,
    ĉ_WL) at the interior stations: q_min ≤ q ≤ q_max is (1 + q)·S ≶ 2q·T_n·b − (q − 1)·k·b²
    (S the SAC's ordinate, b the waterline's), whose right side, concave in b, enters as its
    tangent at ``b0`` (exact where k = 0; for q_min on the safe side), with ``sections="flat"``
    the q_max row's wedge q − 1 is `flat_wedge` (a fully flattened bottom at q_max); T_n > k·b
    with `_HEAD_MARGIN`; and b no wider than the deckline."""
    n = options.curve_ctrl
    rows = _rows(_static(n)[0], _station_xi(options))
    _, tn, k, yd, _, _ = station_geometry(p, jnp.asarray(_station_xi(options)))
    zero = jnp.zeros_like(rows)

    def q_row(q, sign, wedge):
        slope = 2 * (q * tn - wedge * k * b0)
        G = sign * jnp.concatenate([(1 + q) * s_sac * rows, -slope[:, None] * s_wl * rows], axis=1)
        return G, sign * wedge * k * b0**2

    q_min, q_max = options.station_q
    wedge = flat_wedge(q_max) if options.section_family == "flat" else q_max - 1
    (g_hi, h_hi), (g_lo, h_lo) = q_row(q_max, 1.0, wedge), q_row(q_min, -1.0, q_min - 1)
    g_head = jnp.concatenate([zero, k[:, None] * s_wl * rows], axis=1)
    g_deck = jnp.concatenate([zero, s_wl * rows], axis=1)
    return (jnp.concatenate([g_hi, g_lo, g_head, g_deck]),
            jnp.concatenate([h_hi, h_lo, (1 - _HEAD_MARGIN) * tn, yd]))


def _joint_qps(p: HullParameters, b0, options: DesignOptions):
    """The SAC and the waterline as one QP on z = (ĉ_SAC, ĉ_WL): both curves' equalities,
    the SAC's shape rows, y ≥ 0 for the waterline, `_joint_station_rows` about ``b0``; stacked
    like `_waterline_qps` (without and with the waterline's one-maximum rows for each
    candidate of `_WIDEST`). Returns ``((H, A, b, G, h), (s_sac, s_wl))``."""
    n = options.curve_ctrl
    knots, _, _, _, gram = _static(n)
    a_s, b_s, s_sac = _sac_equalities(p, options)
    a_w, b_w, s_wl = _waterline_equalities(p, options)
    (a_s, b_s), (a_w, b_w) = unit_rows(a_s, b_s), unit_rows(a_w, b_w)
    Hn = gram / np.max(np.abs(gram))
    H = jnp.asarray(np.block([[Hn, np.zeros_like(Hn)], [np.zeros_like(Hn), Hn]]))
    A = jnp.block([[a_s, jnp.zeros_like(a_s)], [jnp.zeros_like(a_w), a_w]])
    b = jnp.concatenate([b_s, b_w])
    g_sac = _shape_rows(knots, p.x_max / p.lwl, sides(n)[1])
    g_st, h_st = _joint_station_rows(p, b0, options, s_sac, s_wl)
    tp = np.linspace(0.0, 1.0, _SAMPLES + 1)
    base_G = jnp.concatenate([
        jnp.concatenate([g_sac, jnp.zeros_like(g_sac)], axis=1),
        jnp.concatenate([jnp.zeros((tp.size, n)), -_rows(knots, tp)], axis=1),
        g_st,
    ])
    base_h = jnp.concatenate([jnp.zeros(g_sac.shape[0] + tp.size), h_st])
    split_rows = _widest_rows(knots, n)
    split_rows = jnp.concatenate([jnp.zeros_like(split_rows), split_rows], axis=2)
    G = jax.vmap(lambda rows: jnp.concatenate([base_G, rows]))(split_rows)
    h = jnp.concatenate([base_h, jnp.zeros(2 * sides(n)[0])])
    G, h = jax.vmap(lambda g: unit_rows(g, h))(G)
    return (H, A, b, G, h), (s_sac, s_wl)


def joint_ordinates(p: HullParameters, b0, options: DesignOptions):
    """The fairest SAC and waterline together (`_joint_qps`), for designs where the waterline
    fitted to the SAC alone cannot keep every station buildable. The station condition is
    linearised about the half-breadths ``b0`` to choose the waterline's widest-point
    candidate (`_choose`, as in `_fairest_candidate`), then about each solution's own
    half-breadths until a pass moves the station half-breadths by < 1e-9 of the largest,
    at most `_JOINT_PASSES` passes: at that fixed point the linearised KKT conditions are
    the exact ones. Both phases are one `jax.lax.while_loop` around one QP solve. Returns
    ``((c_sac, c_wl), ok, sac_realistic, wl_realistic)``, ``ok`` false where no pass
    settled."""
    n = options.curve_ctrl
    knots = _static(n)[0]
    rows = _rows(knots, _station_xi(options))

    def one_widest(c):
        return _one_widest(c[n:], knots)

    def step(carry):
        i, chosen, b_lin, relinearising, passes, _, _ = carry
        (H, A, b, G, h), (_, s_wl) = _joint_qps(p, b_lin, options)
        k = jnp.where(relinearising, chosen[0], i)
        result = solve_qp(QP(H, A, b, G[k], h[k]))
        picked, chose = _choose(i, len(_WIDEST), result, chosen, one_widest)
        relinearised = (chosen[0], result[0], result[1], chosen[3], chosen[4])
        chosen = jax.tree_util.tree_map(lambda a, b: jnp.where(relinearising, a, b), relinearised, picked)
        b_next = s_wl * (rows @ chosen[1][n:])
        moved = jnp.max(jnp.abs(jax.lax.stop_gradient(b_next) - jax.lax.stop_gradient(b_lin)))
        settled = relinearising & (moved <= 1e-9 * jnp.max(jnp.abs(jax.lax.stop_gradient(b_next))))
        passes = jnp.where(relinearising, passes + 1, passes)
        done = jnp.where(relinearising, settled | (passes >= _JOINT_PASSES), chose & ~chosen[3])
        b_lin = jnp.where(relinearising | chose, b_next, b_lin)
        return jnp.where(relinearising, i, i + 1), chosen, b_lin, relinearising | chose, passes, settled, done

    no = jnp.asarray(False)
    start = (jnp.asarray(0), _unchosen(2 * n), b0, no, jnp.asarray(0), no, no)
    _, (_, c, ok, good, _), _, _, _, settled, _ = jax.lax.while_loop(lambda carry: ~carry[-1], step, start)
    ok = ok & good & settled
    s_sac, s_wl = _sac_equalities(p, options)[2], _waterline_equalities(p, options)[2]
    c_sac = _exact_ends(c[:n] * s_sac, p.sac_area_aft, p.sac_area_fore)
    c_wl = _exact_ends(c[n:] * s_wl, p.wl_halfbreadth_aft, p.wl_halfbreadth_fore)
    return (c_sac, c_wl), ok, ok & _realistic_shape(c[:n], knots, p.x_max / p.lwl), ok & _one_widest(c[n:], knots)


def _exact_ends(c, aft, fore):
    """The end ordinates are equalities of the QP: set them to the given values exactly (the
    KKT solve leaves them within rounding, and a station needs b ≥ 0 exactly at a closed end)."""
    return c.at[0].set(aft).at[-1].set(fore)


def fair_control_points(c: Float[Array, " n"], lwl) -> Float[Array, "n 2"]:
    """Control polygon (x, y) of an explicit fair curve: x at the Greville abscissae."""
    greville = jnp.asarray(_static(c.shape[-1])[1])
    return jnp.stack([lwl * greville, c], axis=-1)


def fair_curve(c, ok, p: HullParameters, options: DesignOptions, residual_of):
    """The solved fair curve of ordinates ``c`` (``ok`` from its QP): its control points,
    knot vector, residual ``residual_of(control_points, knots, FAIR_DEGREE, p)`` and whether
    it converged (``ok``, every residual below 1e-9 and finite control points). Returns
    ``(control_points, knots, residual, converged)``."""
    cp = fair_control_points(c, p.lwl)
    knots = fair_knots(options.curve_ctrl)
    r = residual_of(cp, np.asarray(knots), FAIR_DEGREE, p)
    converged = ok & jnp.all(jnp.abs(r) < 1e-9) & jnp.all(jnp.isfinite(cp))
    return cp, knots, r, converged


def _lp_range(A, b, G, h, row):
    """[min, max] of ``row·c`` over ``A c = b``, ``G c ≤ h`` (SciPy's HiGHS), or None."""
    from scipy.optimize import linprog

    out = []
    for sign in (1.0, -1.0):
        r = linprog(sign * row, A_ub=G, b_ub=h, A_eq=A, b_eq=b, bounds=[(None, None)] * row.size)
        if r.status != 0:
            return None
        out.append(sign * r.fun)
    return out


def explain_sac(p: HullParameters, options: DesignOptions) -> str:
    """Why no fair SAC exists (eager, for the error message): the range of LCB that the
    other constraints allow, or that they conflict without it."""
    knots, _, _, mom, _ = _static(options.curve_ctrl)
    L, disp = float(p.lwl), float(p.displacement)
    A, b, scale = (np.asarray(v) for v in _sac_equalities(p, options, _numpy_rows))
    scale = float(scale)
    tau = float(p.x_max) / L
    G = np.asarray(_shape_rows(knots, np.float64(tau), sides(options.curve_ctrl)[1]))
    h = np.zeros(G.shape[0])
    keep = [i for i in range(A.shape[0]) if i != 5]  # all but the moment
    rng = _lp_range(A[keep], b[keep], G, h, np.asarray(mom))
    shape = "areas >= 0, rising to its maximum at x_max and falling after"
    if rng is None:
        return (f"no SAC with {shape} has displacement={disp:.6g} m^3 and the end areas "
                f"(sac_area_aft={float(p.sac_area_aft):.6g}, sac_area_fore={float(p.sac_area_fore):.6g} m^2), "
                f"end angles (sac_angle_aft={float(p.sac_angle_aft):.6g}, sac_angle_fore="
                f"{float(p.sac_angle_fore):.6g} deg) and x_max={float(p.x_max):.6g} m")
    lo, hi = (v * scale * L**2 / disp for v in rng)
    return (f"the SAC cannot reach lcb={float(p.lcb):.6g} m with {shape}: with displacement="
            f"{disp:.6g} m^3, x_max={float(p.x_max):.6g} m, the end areas and angles, lcb is "
            f"allowed in [{lo:.6g}, {hi:.6g}] m")


def explain_waterline(p: HullParameters, area, options: DesignOptions) -> str:
    """Why no fair waterline exists (eager): stations with no buildable breadth, or the
    range of AWP that the station bounds and the other constraints allow."""
    xi = _station_xi(options)
    lo, hi, possible = (np.asarray(v) for v in station_breadth_bounds(p, jnp.asarray(area), options, meet=False))
    L = float(p.lwl)
    bad = np.nonzero(~possible)[0]
    if bad.size:
        where = ", ".join(f"x={xi[i] * L:.4g} m (S={float(area[i]):.4g} m^2)" for i in bad[:6])
        q_lo, q_hi = options.station_q
        rule = (f"q >= {q_lo}, sections fuller than q = {q_hi} flattened from the deadrise line, T_n above "
                "the flattened head" if options.section_family == "flat" else
                f"q in options.station_q={options.station_q}, T_n > k*b")
        return (f"no waterline half-breadth makes these stations buildable ({rule}, b <= "
                f"deckline_halfbreadth): {where}; change the SAC (displacement, lcb, x_max), draught, "
                "centreline or deadrise_angle")
    knots, _, integral, _, _ = _static(options.curve_ctrl)
    A, b, scale = (np.asarray(v) for v in _waterline_equalities(p, options))
    scale = float(scale)
    rows = _basis_numpy(np.asarray(knots), FAIR_DEGREE, xi, 0)
    fin = np.isfinite(hi)
    G = np.concatenate([-rows, rows[fin]])
    h = np.concatenate([-lo / scale, hi[fin] / scale])
    tight = np.argsort(hi - lo)[:3]
    stations = ", ".join(f"x={xi[i] * L:.4g} m [{lo[i]:.3g}, {hi[i]:.3g}] m" for i in tight)
    keep = [0, 1, 2, 3, 5]  # all but the area
    rng = _lp_range(A[keep], b[keep], G, h, np.asarray(integral))
    if rng is None:
        return (f"the waterline cannot meet lcf={float(p.lcf):.6g} m with its end half-breadths and "
                f"angles inside the station half-breadth bounds (tightest: {stations})")
    lo_a, hi_a = (2 * L * scale * v for v in rng)
    return (f"the waterline cannot reach awp={float(p.awp):.6g} m^2 inside the station half-breadth "
            f"bounds (tightest: {stations}); with lcf={float(p.lcf):.6g} m, the end half-breadths "
            f"and angles, awp is allowed in [{lo_a:.6g}, {hi_a:.6g}] m^2")
