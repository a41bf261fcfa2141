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


class Stations(eqx.Module):
    """Analytic stations, one row per station (``n_st = options.n_stations``).

    Heights ``z`` are above the baseline; the underwater part is, relative to the keel,
    ``z − z_k = k·y + p·y^q`` for ``0 ≤ y ≤ b`` (Eq. 17) with ``b = B/2``.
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


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def above_water_legs(b, q, k, head, yd, zd, draught, delta, degenerate=False):
    """The tangent lines at the ends of a station's above-water curve: C1 = (b, T) with
    the tangent of Eq. (17), ∝ (b, k·b + q·(T_n − k·b)) (vertical where ``degenerate``), and
    C2 = (y_d, z_d) with (cos δ, sin δ). Returns ``(C1, C2, d1, d2, C2 − C1, det_ok, sa,
    ra)``: unit tangents d1, d2 and the legs of their meeting point,
    C1 + sa·d1 = C2 − ra·d2 (valid where ``det_ok``, the tangents not parallel)."""
    c1 = jnp.stack([b, jnp.broadcast_to(draught, jnp.shape(b))], -1)
    c2 = jnp.stack([yd, zd], -1)
    d1 = jnp.stack([b, k * b + q * head], -1)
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
    num, den = q_terms(s_s, b_s, k, tn)
    q_ok = (num > 0) & (den > 0)
    q = jnp.where(degenerate, 1.0, jnp.where(q_ok, num / jnp.where(q_ok, den, 1.0), 1.0))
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
    z_under = zk[:, None] + k[:, None] * y_under + head[:, None] * s_pow

    c1, c2, d1, d2, chord, det_ok, sa, ra = above_water_legs(
        b, q, k, head, yd, zd, p.draught, delta, degenerate)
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
