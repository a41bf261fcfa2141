"""Analytic stations (Sec. 3.3): Jorde's curve under water, a quadratic Bézier above (a cubic
where the waterline and deck tangents do not meet between them)."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from ._curves import ordinate_at_x
from ._params import DesignOptions, HullParameters
from ._roots import bracketed_newton

# SAC and Waterline are not imported (the curves are duck-typed): the fair waterline
# (_fair, imported by _sac and _waterline) is built to the station rules defined here

FLAT_POWER = 8
"""M of the flattening bottom (``DesignOptions(sections="flat")``): its deadrise slope
decays as (1 − s)^M across the bottom, so the wedge under the deadrise line keeps
about 1/M of the station's half-breadth."""


class Stations(eqx.Module):
    """Analytic stations, one row per station (``n_st = options.n_stations``).

    Heights ``z`` are above the baseline; the underwater part is, relative to the keel,
    ``z − z_k = k·b·w(s) + p·y^q`` for ``0 ≤ y ≤ b``, s = y/b, ``b = B/2``, with the
    deadrise term w(s) = (1 − a)·s + a·(1 − (1 − s)^(M+1))/(M+1) (M = `FLAT_POWER`): at
    flattening a = 0 it is Eq. (17), z − z_k = k·y + p·y^q; a > 0 (``sections="flat"``)
    turns the bottom from the deadrise angle at the keel towards the horizontal.
    """

    x: Float[Array, " n_st"]
    area: Float[Array, " n_st"]
    """S(x) from the SAC, full (both sides) underwater area, m²."""
    halfbreadth: Float[Array, " n_st"]
    """b(x) = B(x)/2 from the waterline, m."""
    keel_z: Float[Array, " n_st"]
    local_draught: Float[Array, " n_st"]
    k: Float[Array, " n_st"]
    p: Float[Array, " n_st"]
    q: Float[Array, " n_st"]
    flattening: Float[Array, " n_st"]
    """a in [0, 1]; zero for Eq. (17)'s sections."""
    deck: Float[Array, "n_st 2"]
    """Deck point C2 as (y, z)."""
    bezier_mid: Float[Array, "n_st 2"]
    """Middle control point of the above-water quadratic Bézier (where not `cubic_above`)."""
    cubic_above: Bool[Array, " n_st"]
    """True where the waterline tangent and the deck tangent do not meet between C1 and C2:
    the curve above water is then the cubic Bézier C1, C1 + (ℓ/3)·d₁, C2 − (ℓ/3)·d₂, C2
    (ℓ = |C2 − C1|, d₁ and d₂ the unit tangents), G1 at both ends."""
    points: Float[Array, "n_st n_pts 2"]
    """Samples (y, z): ``n_samples_under`` on Eq. (17) from the keel, then ``n_samples_above``
    on the Bézier from C1 (waterline) to C2 (deck)."""
    tangent_keel: Float[Array, "n_st 2"]
    tangent_deck: Float[Array, "n_st 2"]
    degenerate: Bool[Array, " n_st"]
    """True at a station with zero waterline breadth (a closed bow or stern): the stem."""
    straight: Bool[Array, " n_st"]
    """True where the station is a straight line (a stem whose deck point is on the
    centreplane too)."""
    feasible: Bool[Array, " n_st"]
    problem: Array
    """Per station: 0 feasible, 1 q ≤ 0 or 4S ≤ k·B² or 4·T_n·B − 4S − k·B² ≤ 0,
    2 T_n ≤ k·B/2, 4 deck not above the waterline, 5 area without breadth, 6 not finite."""


def station_geometry(p: HullParameters, xi):
    """The profiles of ``p`` that shape the stations at x/LWL = ``xi``: keel height z_k
    (centreline), local draught T_n = T − z_k, deadrise slope k = tan β, deck point C2
    (y_d, z_d) and deck angle δ in radians. Returns ``(z_k, T_n, k, y_d, z_d, δ)``."""
    zk = p.centreline(xi)
    tn = p.draught - zk
    k = jnp.tan(jnp.deg2rad(p.deadrise_angle(xi)))
    yd, zd = p.deckline_halfbreadth(xi), p.deckline_height(xi)
    delta = jnp.deg2rad(p.deck_angle(xi))
    return zk, tn, k, yd, zd, delta


def q_terms(area, b, k, tn):
    """Numerator and denominator of Eq. (17)'s exponent for sectional area ``area`` (S) and
    half-breadth ``b`` (B = 2b): q = (4S − k·B²)/(4·T_n·B − 4S − k·B²) = num/den with
    ``num = S − k·b²``, ``den = 2·T_n·b − S − k·b²``; a station has q > 0 only where
    both are positive. Returns ``(num, den)``."""
    return area - k * b**2, 2 * tn * b - area - k * b**2


def flat_terms(a):
    """``(α, γ)`` of the section family of `Stations` at flattening ``a``: its half-area
    condition is (1 + q)·S = 2q·T_n·b − k·b²·(q·γ − α), so that
    q = (S − α·k·b²)/(2·T_n·b − S − γ·k·b²) (Eq. (17)'s `q_terms` at a = 0), with
    α = 1 − a + 2a/((M+1)(M+2)) and γ = 1 − a·M/(M+2)."""
    m = FLAT_POWER
    return 1 - a + 2 * a / ((m + 1) * (m + 2)), 1 - a * m / (m + 2)


def flat_wedge(q_max: float) -> float:
    """The wedge coefficient q·γ − α of `flat_terms` at the fullest section of
    ``sections="flat"`` (a = 1, q = q_max), in place of Eq. (17)'s q − 1."""
    alpha, gamma = flat_terms(1.0)
    return q_max * gamma - alpha


def flat_head(tn, k, b, a):
    """The power term's height p·b^q = T_n − k·b·w(1) of the section of `Stations` at
    flattening ``a`` (T_n − k·b for Eq. (17))."""
    m = FLAT_POWER
    return tn - k * b * (1 - a * m / (m + 1))


def flat_section(area, b, k, tn, q_max: float):
    """The section of ``sections="flat"`` for area S and half-breadth b: Eq. (17) where its q
    is at most ``q_max`` or the station has no deadrise (k = 0); fuller, q = q_max and the
    flattening a in (0, 1] that gives the area; fuller still, a = 1 and q from the area.
    Returns ``(q, a, ok)``, ``ok`` where q > 0 (a station too thin for Eq. (17) is not
    helped by flattening)."""
    num, den = q_terms(area, b, k, tn)
    thin_ok = num > 0
    # q_max·den(a) = num(a) is linear in a: a·k·b²·(q_max·M/(M+2) − (1 − α₁)) = num − q_max·den
    alpha1, gamma1 = flat_terms(1.0)
    slope = k * b**2 * (q_max * (1 - gamma1) - (1 - alpha1))
    # without deadrise (slope 0) flattening changes nothing: Eq. (17) at any q
    eq17 = thin_ok & (den > 0) & ((num <= q_max * den) | (slope <= 0))
    a = jnp.where(slope > 0, (num - q_max * den) / jnp.where(slope > 0, slope, 1.0), jnp.inf)
    a = jnp.where(eq17, 0.0, jnp.clip(a, 0.0, 1.0))
    alpha, gamma = flat_terms(a)
    num_a, den_a = area - alpha * k * b**2, 2 * tn * b - area - gamma * k * b**2
    ok = thin_ok & (num_a > 0) & (den_a > 0)
    q = jnp.where(eq17, num / jnp.where(eq17, den, 1.0),
                  jnp.where(a < 1, q_max, num_a / jnp.where(ok, den_a, 1.0)))
    return jnp.where(ok, q, 1.0), a, ok


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def above_water_legs(b, q, k, head, yd, zd, draught, delta, degenerate=False, flattening=None):
    """The tangent lines at the ends of a station's above-water curve: C1 = (b, T) (b = 0
    where ``degenerate``) with
    the tangent of Eq. (17), ∝ (b, k·b + q·head) with head = T_n − k·b (with
    ``flattening`` a, ∝ (b, (1 − a)·k·b + q·head), head the power term's height p·b^q;
    vertical where ``degenerate``), and
    C2 = (y_d, z_d) with (cos δ, sin δ). Returns ``(C1, C2, d1, d2, C2 − C1, det_ok, sa,
    ra)``: unit tangents d1, d2 and the legs of their meeting point,
    C1 + sa·d1 = C2 − ra·d2 (valid where ``det_ok``, the tangents not parallel)."""
    c1 = jnp.stack([jnp.where(degenerate, 0.0, b), jnp.broadcast_to(draught, jnp.shape(b))], -1)
    c2 = jnp.stack([yd, zd], -1)
    keel_part = k * b if flattening is None else (1 - flattening) * k * b
    d1 = jnp.stack([b, keel_part + q * head], -1)
    d1 = jnp.where(jnp.asarray(degenerate)[..., None], jnp.array([0.0, 1.0]), d1)
    d1 = d1 / jnp.linalg.norm(d1, axis=-1, keepdims=True)
    d2 = jnp.stack([jnp.cos(delta), jnp.sin(delta)], -1)
    chord = c2 - c1
    det = _cross(d1, d2)
    det_ok = jnp.abs(det) > 1e-12
    det_s = jnp.where(det_ok, det, 1.0)
    sa = _cross(chord, d2) / det_s
    ra = _cross(d1, chord) / det_s
    return c1, c2, d1, d2, chord, det_ok, sa, ra


def _even_length_params(lin, head, q, n: int, iterations: int = 40):
    """s_j in [0, 1) with ℓ(s_j) = (j/n)·ℓ(1) for ℓ(s) = lin·s + head·s^q (increasing).

    Bisection-safeguarded Newton for a bounded count, then one Newton step from the
    gradient-stopped solution for exact implicit derivatives."""
    frac = jnp.linspace(0.0, 1.0, n + 1)[:-1]
    lin_, head_, q_ = (x[:, None] for x in (lin, head, q))
    target = frac[None] * (lin_ + head_)

    def ell(s, lin_, head_, q_):
        return lin_ * s + head_ * jnp.where(s > 0, jnp.where(s > 0, s, 1.0) ** q_, 0.0)

    def dell(s, lin_, head_, q_):
        pos = s > 0
        return lin_ + head_ * q_ * jnp.where(pos, jnp.where(pos, s, 1.0) ** (q_ - 1), 0.0)

    sg = [jax.lax.stop_gradient(x) for x in (lin_, head_, q_)]
    tg = jax.lax.stop_gradient(target)

    s0 = jnp.broadcast_to(frac[None], target.shape)
    s = bracketed_newton(lambda s: (ell(s, *sg) - tg, dell(s, *sg)), s0, iterations)
    d = dell(s, lin_, head_, q_)
    inner = (s > 0) & (d > 0)
    return jnp.where(inner, s - (ell(s, lin_, head_, q_) - target) / jnp.where(inner, d, 1.0), 0.0)


def station_offsets(sac, wl, x: Float[Array, " n"]):
    """S(x) and b(x) by solving X(t) = x on the solved `SAC` and `Waterline` (Sec. 3.3)."""
    return ordinate_at_x(sac, x), ordinate_at_x(wl, x)


def build_stations(p: HullParameters, sac, wl, options: DesignOptions) -> Stations:
    """Stations at ``n_stations`` evenly spaced x in [0, LWL] (Sec. 3.3) of the solved `SAC`
    ``sac`` and `Waterline` ``wl``."""
    n = options.n_stations
    xi = jnp.linspace(0.0, 1.0, n)
    x = p.lwl * xi
    area, b = station_offsets(sac, wl, x)
    zk, tn, k, yd, zd, delta = station_geometry(p, xi)
    scale = jnp.maximum(p.lwl, 1.0)

    degenerate = b <= 1e-9 * scale
    b_s = jnp.where(degenerate, 1.0, b)
    s_s = jnp.where(degenerate, 1.0, area)
    if options.section_family == "flat":
        q, a, q_ok = flat_section(s_s, b_s, k, tn, options.station_q[1])
        q = jnp.where(degenerate, 1.0, q)
        a = jnp.where(degenerate, 0.0, a)
        head = flat_head(tn, k, b, a)
    else:
        num, den = q_terms(s_s, b_s, k, tn)
        q_ok = (num > 0) & (den > 0)
        q = jnp.where(degenerate, 1.0, jnp.where(q_ok, num / jnp.where(q_ok, den, 1.0), 1.0))
        a = None
        head = tn - k * b  # T_n − k·B/2, the height the power term must climb
    head_ok = head > 0
    pp = jnp.where(degenerate, 0.0, jnp.where(head_ok, head, 1.0) / b_s**q)

    # underwater samples y = s·b, s ∈ [0, 1): z − z_k = k·s·b + (T_n − k·b)·s^q,
    # spaced evenly in the length ℓ(s) = √(1 + k²)·b·s + (T_n − k·b)·s^q
    nu, na = options.n_samples_under, options.n_samples_above
    s = _even_length_params(
        jnp.sqrt(1 + k**2) * b, jnp.where(head_ok, head, 1.0), q, nu
    )  # (n_st, nu)
    s_pow = jnp.where(s > 0, jnp.where(s > 0, s, 1.0) ** q[:, None], 0.0)
    y_under = s * b[:, None]
    if a is None:
        keel_part = k[:, None] * y_under
    else:
        m, a_ = FLAT_POWER, a[:, None]
        keel_part = k[:, None] * ((1 - a_) * y_under + a_ * b[:, None] * (1 - (1 - s) ** (m + 1)) / (m + 1))
    z_under = zk[:, None] + keel_part + head[:, None] * s_pow

    c1, c2, d1, d2, chord, det_ok, sa, ra = above_water_legs(
        b, q, k, head, yd, zd, p.draught, delta, degenerate, a)
    # ra = 0 is a stem whose deck point lies on the C1 tangent (zero deck half-breadth):
    # the Bézier is then the straight segment C1–C2, the limit of ra → 0⁺.
    meet = det_ok & (sa > 0) & (ra >= 0)
    collinear = ~det_ok & (jnp.abs(_cross(d1, chord)) <= 1e-9 * scale) & (jnp.sum(d1 * chord, -1) > 0)
    mid = jnp.where(
        collinear[:, None], c2, c1 + jnp.where(meet, sa, 0.0)[:, None] * d1
    )
    tau = jnp.linspace(0.0, 1.0, na)[None, :, None]
    above = (
        (1 - tau) ** 2 * c1[:, None] + 2 * tau * (1 - tau) * mid[:, None] + tau**2 * c2[:, None]
    )
    # where the tangents do not meet between C1 and C2 (a steep waterline tangent under a
    # wide deck), no quadratic joins them: a cubic with handles of a third of the chord
    cubic = ~collinear & ~meet
    chord_len = jnp.linalg.norm(chord, axis=-1)
    third = chord_len[:, None] / 3
    p1, p2 = c1 + third * d1, c2 - third * d2
    above_cubic = (
        (1 - tau) ** 3 * c1[:, None] + 3 * tau * (1 - tau) ** 2 * p1[:, None]
        + 3 * tau**2 * (1 - tau) * p2[:, None] + tau**3 * c2[:, None]
    )
    above = jnp.where(cubic[:, None, None], above_cubic, above)
    under = jnp.stack([y_under, z_under], -1)
    points = jnp.concatenate([under, above], axis=1)

    tangent_keel = jnp.where(
        degenerate[:, None],
        jnp.array([0.0, 1.0]),
        jnp.stack([jnp.cos(jnp.arctan(k)), jnp.sin(jnp.arctan(k))], -1),
    )
    # A stem whose deck point is on the centreplane is a straight line: the fit follows
    # its direction there instead of δ (δ is meaningless for a line and would add a hook).
    stem = degenerate & (jnp.abs(yd) <= 1e-9 * scale)
    chord_dir = chord / jnp.where(chord_len > 0, chord_len, 1.0)[:, None]
    tangent_deck = jnp.where(stem[:, None], chord_dir, d2)

    finite = jnp.all(jnp.isfinite(points), axis=(1, 2))
    problem = jnp.select(
        [
            ~finite,
            degenerate & (area > 1e-9 * scale**2),
            ~degenerate & ~q_ok,
            ~degenerate & ~head_ok,
            zd <= p.draught,
        ],
        [6, 5, 1, 2, 4],
        0,
    )
    return Stations(
        x=x,
        area=area,
        halfbreadth=b,
        keel_z=zk,
        local_draught=tn,
        k=k,
        p=pp,
        q=q,
        flattening=jnp.zeros_like(q) if a is None else a,
        deck=c2,
        bezier_mid=mid,
        cubic_above=cubic,
        points=points,
        tangent_keel=tangent_keel,
        tangent_deck=tangent_deck,
        degenerate=degenerate,
        straight=stem,
        feasible=problem == 0,
        problem=problem,
    )
