"""Holtrop & Mennen (1982) resistance prediction, in JAX.

J. Holtrop and G. G. J. Mennen, *An approximate power prediction method*, International
Shipbuilding Progress 29 (335), 1982, 166–170 — the 1982 revision, not Holtrop's 1984
re-analysis (ISP 31, 272–276), whose form factor (with c14), wave formulas
(c17, m3, m4, an interpolation between Fn = 0.4 and 0.55) and other changes are not
used here. The total resistance is

    R_total = R_F (1 + k1) + R_APP + R_W + R_B + R_TR + R_A

with, from the 1982 paper and in its symbols:

- R_F: ITTC-1957 friction, ``C_F = 0.075 / (log10 Re - 2)²``, ``Re = V L / ν``.
- 1 + k1 = c13 {0.93 + c12 (B/L_R)^0.92497 (0.95 - C_P)^-0.521448
  (1 - C_P + 0.0225 lcb)^0.6906}, c13 = 1 + 0.003 C_stern, c12 piecewise in T/L,
  L_R = L (1 - C_P + 0.06 C_P lcb / (4 C_P - 1)).
- S (when not given) = L (2T + B) √C_M (0.453 + 0.4425 C_B - 0.2862 C_M
  - 0.003467 B/T + 0.3696 C_WP) + 2.38 A_BT / C_B.
- R_APP = ½ ρ V² S_APP (1 + k2)_eq C_F.
- R_W = c1 c2 c5 ∇ ρ g exp{m1 Fn^d + m2 cos(λ Fn^-2)}, d = -0.9: one formula at every
  Froude number (the 1982 paper has no separate high-speed formula; the 1984 paper
  added one because predictions above Fn ≈ 0.5 were often wrong). c1 from c7 (piecewise
  in B/L) and the half angle of entrance i_E (the paper's regression in L/B, C_WP,
  C_P, lcb, L_R/B, ∇/L³); c2 = exp(-1.89 √c3) and c3 for the bulb; c5 for the transom;
  m1 with c16 (piecewise in C_P); m2 = c15 C_P² exp(-0.1 Fn^-2), c15 piecewise in L³/∇;
  λ piecewise in L/B.
- R_B (bulb near the surface, with P_B and Fn_i), R_TR (immersed transom, with Fn_T
  and c6).
- R_A = ½ ρ V² S C_A, with the 1982 correlation allowance
  ``C_A = 0.006 (L + 100)^-0.16 - 0.00205 + 0.003 √(L/7.5) C_B⁴ c2 (0.04 - c4)``,
  c4 = min(T_F/L, 0.04).

Water: the keywords' defaults are the paper's example conditions, sea water at 15 °C
(ρ = 1025 kg/m³, ν = 1.1883e-6 m²/s) and g = 9.81 m/s². C_B = ∇/(L B T) and
C_P = C_B/C_M use the waterline length L and the mean draught T = (T_F + T_A)/2.

The piecewise coefficients are continuous at their boundaries to the rounding of the
printed constants (jumps of 7.9e-7 in c7 at B/L = 0.11, 3.2e-7 in c12 at T/L = 0.05,
2.7e-6 in c16 at C_P = 0.8; none elsewhere). c15 is the paper's ramp written as a clip
to [-1.69385, 0]: it reaches 0 at L³/∇ = 1726.9, where the printed ramp switches to 0 at
1727 with a jump of 8.4e-5. Each branch is a `jnp.where` whose branches are finite
everywhere, and the bulb and transom terms use the double-where trick, so gradients are
finite with ``abt = 0`` or ``at = 0`` (there the derivative in ``abt``, whose true
one-sided value is unbounded through c2 = exp(-k abt^0.75), is reported as 0).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._friction import NU_SEA_WATER_15C, RHO_SEA_WATER, _cf, _concrete, _require

_N = Float[Array, "*batch"]
_In = Float[ArrayLike, "*batch"]


class HoltropMennen(eqx.Module):
    """Holtrop & Mennen (1982) resistance at one speed (or a batch of them).

    Forces in N; ``total = frictional * form_factor + appendage + wave + bulb + transom
    + correlation``. Every field has the broadcast shape of the inputs.
    """

    total: _N
    """R_total, N."""
    frictional: _N
    """R_F = ½ ρ V² S C_F, the ITTC-1957 flat-plate friction without the form factor, N."""
    form_factor: _N
    """1 + k1, dimensionless."""
    viscous: _N
    """R_F (1 + k1), N."""
    appendage: _N
    """R_APP, N."""
    wave: _N
    """R_W, N."""
    bulb: _N
    """R_B, additional pressure resistance of a bulbous bow near the surface, N."""
    transom: _N
    """R_TR, additional pressure resistance of the immersed transom, N."""
    correlation: _N
    """R_A, model-ship correlation resistance, N."""
    speed: _N
    """V, m/s."""
    froude: _N
    """Fn = V / √(g L)."""
    reynolds: _N
    """Re = V L / ν."""
    c_f: _N
    """ITTC-1957 C_F."""
    c_a: _N
    """Correlation allowance C_A (1982 formula)."""
    wetted_area: _N
    """S used, m² (given, or the paper's formula)."""
    cb: _N
    """C_B = ∇ / (L B T)."""
    cp: _N
    """C_P = C_B / C_M."""
    lr: _N
    """Length of the run L_R, m."""
    i_e: _N
    """Half angle of entrance of the waterline i_E, degrees."""
    c1: _N
    c2: _N
    c3: _N
    c4: _N
    c5: _N
    c6: _N
    c7: _N
    c12: _N
    c13: _N
    c15: _N
    c16: _N
    m1: _N
    m2: _N
    lam: _N
    """λ of the wave formula."""
    p_b: _N
    """P_B, emergence of the bow (0 without a bulb)."""
    fn_i: _N
    """Froude number based on the immersion of the bulb (0 without a bulb)."""
    fn_t: _N
    """Froude number based on the transom immersion (inf without a transom)."""

    @property
    def effective_power(self) -> _N:
        """P_E = R_total V, W."""
        return self.total * self.speed


_NON_NEGATIVE_INPUTS = ("abt", "hb", "at", "sapp")


def _positive_inputs(wetted_given: bool) -> tuple[tuple[str, str], ...]:
    """``(name, unit)`` of the arguments that must be > 0 (checked eagerly and traced)."""
    names = (
        ("lwl", "m"), ("beam", "m"), ("draught_fore", "m"), ("draught_aft", "m"),
        ("displacement", "m³"), ("speed", "m/s"), ("rho", "kg/m³"), ("nu", "m²/s"),
        ("g", "m/s²"),
    )  # fmt: skip
    return names + ((("wetted_area", "m²"),) if wetted_given else ())


def _validate(x: dict, wetted_given: bool) -> None:
    """Eager range checks on the concrete inputs (traced ones are skipped)."""
    f = "holtrop_mennen"

    def need(name, value, ok, allowed):
        if _concrete(value):
            _require(f, name, value, ok(np.asarray(value, dtype=float)), allowed)

    for name, unit in _positive_inputs(wetted_given):
        need(name, x[name], lambda a: a > 0, f"> 0 {unit}")
    for name in _NON_NEGATIVE_INPUTS:
        need(name, x[name], lambda a: a >= 0, ">= 0")
    need("cm", x["cm"], lambda a: (a > 0) & (a <= 1), "0 < cm <= 1")
    need("cwp", x["cwp"], lambda a: (a > 0) & (a < 1), "0 < cwp < 1")
    need("k2", x["k2"], lambda a: a >= 1, ">= 1: k2 is the factor 1 + k2, not k2")
    need(
        "c_stern",
        x["c_stern"],
        lambda a: 1 + 0.003 * a > 0,
        "> -333 (c13 = 1 + 0.003 c_stern > 0; the paper's values are -25 to 10)",
    )
    need("lcb_percent", x["lcb_percent"], np.isfinite, "finite")
    geo = [x[n] for n in ("displacement", "lwl", "beam", "draught_fore", "draught_aft", "cm")]
    if not _concrete(*geo, x["lcb_percent"], x["at"], x["abt"], x["hb"]):
        return
    disp, lwl, beam, tf, ta, cm = (np.asarray(a, dtype=float) for a in geo)
    lcb, at, abt, hb = (np.asarray(x[n], dtype=float) for n in ("lcb_percent", "at", "abt", "hb"))
    t = 0.5 * (tf + ta)
    cp = disp / (lwl * beam * t * cm)
    _require(
        f,
        "C_P = displacement/(lwl·beam·T·cm)",
        cp,
        (cp > 0.25) & (cp < 0.95),
        "0.25 < C_P < 0.95 (L_R has 4 C_P - 1 in a denominator, 1 + k1 has (0.95 - C_P)^-0.52)",
    )
    _require(
        f,
        "lcb_percent",
        lcb,
        (1 - cp - 0.0225 * np.abs(lcb) > 0),
        f"|lcb| < (1 - C_P)/0.0225 = {float(np.min((1 - cp) / 0.0225)):.4g} % "
        "(1 + k1 and i_E take powers of 1 - C_P ± 0.0225 lcb)",
    )
    lr = 1 - cp + 0.06 * cp * lcb / (4 * cp - 1)
    _require(f, "lcb_percent", lcb, lr > 0, "a positive length of run L_R")
    _require(f, "at", at, at <= beam * t * cm, "<= the midship section area beam·T·cm")
    has_bulb = abt > 0
    _require(
        f,
        "hb",
        hb,
        ~has_bulb | (hb < tf - 0.25 * np.sqrt(abt)),
        "< draught_fore - 0.25·√abt (the bulb's centre under the waterline)",
    )


def holtrop_mennen(
    *,
    lwl: _In,
    beam: _In,
    draught_fore: _In,
    draught_aft: _In,
    displacement: _In,
    lcb_percent: _In,
    cm: _In,
    cwp: _In,
    speed: _In,
    wetted_area: _In | None = None,
    abt: _In = 0.0,
    hb: _In = 0.0,
    at: _In = 0.0,
    sapp: _In = 0.0,
    k2: _In = 1.5,
    c_stern: _In = 0.0,
    rho: _In = RHO_SEA_WATER,
    nu: _In = NU_SEA_WATER_15C,
    g: _In = 9.81,
) -> HoltropMennen:
    """Resistance by Holtrop & Mennen (1982) (see the module docstring for the formulas).

    **Arguments** (SI; any may be an array, broadcast together, or traced):

    - `lwl`: L, waterline length, m.
    - `beam`: B, moulded breadth, m.
    - `draught_fore`, `draught_aft`: T_F, T_A, moulded draughts at the perpendiculars, m;
      T = (T_F + T_A)/2.
    - `displacement`: ∇, displacement volume, m³.
    - `lcb_percent`: lcb, centre of buoyancy forward of 0.5 L in % of L (negative aft).
    - `cm`, `cwp`: midship section and waterplane coefficients.
    - `speed`: V, m/s, > 0.
    - `wetted_area`: S of the bare hull, m²; None uses the paper's formula.
    - `abt`, `hb`: A_BT, transverse area of the bulb where the still-water surface meets
      the stem, m², and h_B, the height of its centre above the keel, m.
    - `at`: A_T, immersed transom area at zero speed, m².
    - `sapp`: S_APP, wetted area of the appendages, m².
    - `k2`: the equivalent appendage form factor **(1 + k2)_eq itself** (not k2), ≥ 1.
      The default 1.5 is the paper's worked example's 1 + k2.
    - `c_stern`: stern shape coefficient C_stern: -25 pram with gondola, -10 V-shaped
      sections, 0 normal sections, +10 U-shaped sections with Hogner stern.
    - `rho`, `nu`, `g`: water density, kinematic viscosity, gravity (the paper's values).

    **Returns:** a `HoltropMennen`. Pure `jnp`, jit-able, vmappable and differentiable
    in every argument. Concrete values out of range raise ``ValueError`` naming the
    argument, its value and the allowed range; traced values out of the same ranges
    raise at run time through `eqx.error_if` (naming the argument and its range). No range of validity is
    enforced: above Fn ≈ 0.5 the 1982 wave formula is used outside the data it was
    fitted to (Holtrop 1984 re-fitted that range).
    """
    given = wetted_area is not None
    x = dict(
        lwl=lwl, beam=beam, draught_fore=draught_fore, draught_aft=draught_aft,
        displacement=displacement, lcb_percent=lcb_percent, cm=cm, cwp=cwp, speed=speed,
        wetted_area=wetted_area if given else 0.0, abt=abt, hb=hb, at=at, sapp=sapp, k2=k2,
        c_stern=c_stern, rho=rho, nu=nu, g=g,
    )  # fmt: skip
    x = {k: jnp.asarray(v, dtype=float) for k, v in x.items()}
    _validate(x, given)
    shape = jnp.broadcast_shapes(*(v.shape for v in x.values()))
    # one compiled variant per shape, whichever arguments are arrays
    return _holtrop({k: jnp.broadcast_to(v, shape) for k, v in x.items()}, given)


@eqx.filter_jit
def _holtrop(x: dict, wetted_given: bool) -> HoltropMennen:
    L, B, tf, ta, disp, lcb, cm, cwp = (
        x[k] for k in ("lwl", "beam", "draught_fore", "draught_aft", "displacement",
                       "lcb_percent", "cm", "cwp")
    )  # fmt: skip
    abt, hb, at, sapp, k2, c_stern, rho, nu, g = (
        x[k] for k in ("abt", "hb", "at", "sapp", "k2", "c_stern", "rho", "nu", "g")
    )
    v = x["speed"]
    # the eager checks of `_validate` again, for traced inputs (run-time errors, no NaN)
    for name, unit in _positive_inputs(wetted_given):
        L = eqx.error_if(L, x[name] <= 0, f"holtrop_mennen: {name} must be > 0 {unit}")
    for name in _NON_NEGATIVE_INPUTS:
        L = eqx.error_if(L, x[name] < 0, f"holtrop_mennen: {name} must be >= 0")
    L = eqx.error_if(L, (cm <= 0) | (cm > 1), "holtrop_mennen: cm must satisfy 0 < cm <= 1")
    L = eqx.error_if(L, (cwp <= 0) | (cwp >= 1), "holtrop_mennen: cwp must satisfy 0 < cwp < 1")
    L = eqx.error_if(L, k2 < 1, "holtrop_mennen: k2 must be >= 1 (it is the factor 1 + k2)")
    L = eqx.error_if(L, 1 + 0.003 * c_stern <= 0, "holtrop_mennen: c_stern must be > -333")
    t = 0.5 * (tf + ta)
    cb = disp / (L * B * t)
    cp = cb / cm
    cp = eqx.error_if(
        cp, (cp <= 0.25) | (cp >= 0.95), "holtrop_mennen: C_P = displacement/(lwl beam T cm) "
        "must be in (0.25, 0.95)"
    )  # fmt: skip
    lcb = eqx.error_if(
        lcb,
        1 - cp - 0.0225 * jnp.abs(lcb) <= 0,
        "holtrop_mennen: lcb_percent must satisfy |lcb| < (1 - C_P)/0.0225",
    )
    q = 0.5 * rho * v**2
    fn = v / jnp.sqrt(g * L)
    re = v * L / nu
    c_f = _cf(re)

    # form factor 1 + k1, with the length of the run L_R
    lr = L * (1 - cp + 0.06 * cp * lcb / (4 * cp - 1))
    lr = eqx.error_if(
        lr, lr <= 0, "holtrop_mennen: lcb_percent must give a positive length of run L_R"
    )
    at = eqx.error_if(
        at, at > B * t * cm, "holtrop_mennen: at must be <= the midship section area beam·T·cm"
    )
    hb = eqx.error_if(
        hb,
        (abt > 0) & (hb >= tf - 0.25 * jnp.sqrt(jnp.maximum(abt, 0.0))),
        "holtrop_mennen: hb must be < draught_fore - 0.25·√abt (the bulb's centre under "
        "the waterline)",
    )
    tl = t / L
    c12 = jnp.where(
        tl > 0.05,
        tl**0.2228446,
        jnp.where(tl > 0.02, 48.20 * jnp.maximum(tl - 0.02, 0.0) ** 2.078 + 0.479948, 0.479948),
    )
    c13 = 1 + 0.003 * c_stern
    k1 = c13 * (
        0.93
        + c12 * (B / lr) ** 0.92497 * (0.95 - cp) ** -0.521448 * (1 - cp + 0.0225 * lcb) ** 0.6906
    )

    # wetted area of the bare hull
    if wetted_given:
        s = x["wetted_area"]
    else:
        s = (
            L
            * (2 * t + B)
            * jnp.sqrt(cm)
            * (0.453 + 0.4425 * cb - 0.2862 * cm - 0.003467 * B / t + 0.3696 * cwp)
            + 2.38 * abt / cb
        )

    # bulb: c3, c2 (double where: abt = 0 gives c3 = 0, c2 = 1, R_B = 0; the stand-in
    # abt = 1, hb = T_F - 1 keeps every bulb expression finite whatever hb is then)
    has_bulb = abt > 0
    abt_s = jnp.where(has_bulb, abt, 1.0)
    hb = jnp.where(has_bulb, hb, tf - 1.0)
    sq_abt = jnp.sqrt(abt_s)
    c3_s = 0.56 * abt_s**1.5 / (B * t * (0.31 * sq_abt + tf - hb))
    c3 = jnp.where(has_bulb, c3_s, 0.0)
    c2 = jnp.exp(-1.89 * jnp.where(has_bulb, jnp.sqrt(jnp.where(has_bulb, c3_s, 1.0)), 0.0))

    # wave resistance
    c5 = 1 - 0.8 * at / (B * t * cm)
    bl = B / L
    c7 = jnp.where(bl < 0.11, 0.229577 * bl**0.33333, jnp.where(bl < 0.25, bl, 0.5 - 0.0625 / bl))
    i_e = 1 + 89 * jnp.exp(
        -((L / B) ** 0.80856)
        * (1 - cwp) ** 0.30484
        * (1 - cp - 0.0225 * lcb) ** 0.6367
        * (lr / B) ** 0.34574
        * (100 * disp / L**3) ** 0.16302
    )
    c1 = 2223105 * c7**3.78613 * (t / B) ** 1.07961 * (90 - i_e) ** -1.37565
    c16 = jnp.where(
        cp < 0.8, 8.07981 * cp - 13.8673 * cp**2 + 6.984388 * cp**3, 1.73014 - 0.7067 * cp
    )
    m1 = 0.0140407 * L / t - 1.75254 * disp ** (1 / 3) / L - 4.79323 * B / L - c16
    c15 = jnp.clip(-1.69385 + (L / disp ** (1 / 3) - 8.0) / 2.36, -1.69385, 0.0)
    m2 = c15 * cp**2 * jnp.exp(-0.1 * fn**-2)
    lam = jnp.where(L / B < 12, 1.446 * cp - 0.03 * L / B, 1.446 * cp - 0.36)
    d = -0.9
    r_w = c1 * c2 * c5 * disp * rho * g * jnp.exp(m1 * fn**d + m2 * jnp.cos(lam * fn**-2))

    # bulb near the surface; exp(-3 / P_B²) written with 1/P_B, smooth through T_F = 1.5 h_B
    inv_pb = (tf - 1.5 * hb) / (0.56 * sq_abt)
    fn_i_s = v / jnp.sqrt(g * (tf - hb - 0.25 * sq_abt) + 0.15 * v**2)
    r_b_s = 0.11 * jnp.exp(-3 * inv_pb**2) * fn_i_s**3 * abt_s**1.5 * rho * g / (1 + fn_i_s**2)
    r_b = jnp.where(has_bulb, r_b_s, 0.0)
    p_b = jnp.where(has_bulb, 0.56 * sq_abt / (tf - 1.5 * hb), 0.0)
    fn_i = jnp.where(has_bulb, fn_i_s, 0.0)

    # immersed transom
    has_tr = at > 0
    at_s = jnp.where(has_tr, at, 1.0)
    fn_t_s = v / jnp.sqrt(2 * g * at_s / (B + B * cwp))
    c6_s = jnp.where(fn_t_s < 5, 0.2 * (1 - 0.2 * fn_t_s), 0.0)
    r_tr = jnp.where(has_tr, q * at_s * c6_s, 0.0)
    c6 = jnp.where(has_tr, c6_s, 0.0)
    fn_t = jnp.where(has_tr, fn_t_s, jnp.inf)

    # correlation allowance (1982)
    c4 = jnp.minimum(tf / L, 0.04)
    c_a = (
        0.006 * (L + 100) ** -0.16 - 0.00205 + 0.003 * jnp.sqrt(L / 7.5) * cb**4 * c2 * (0.04 - c4)
    )

    r_f = q * s * c_f
    r_app = q * sapp * k2 * c_f
    r_a = q * s * c_a
    viscous = r_f * k1
    total = viscous + r_app + r_w + r_b + r_tr + r_a
    return HoltropMennen(
        total=total, frictional=r_f, form_factor=k1, viscous=viscous, appendage=r_app,
        wave=r_w, bulb=r_b, transom=r_tr, correlation=r_a, speed=v, froude=fn, reynolds=re,
        c_f=c_f, c_a=c_a, wetted_area=s, cb=cb, cp=cp, lr=lr, i_e=i_e, c1=c1, c2=c2, c3=c3,
        c4=c4, c5=c5, c6=c6, c7=c7, c12=c12, c13=c13, c15=c15, c16=c16, m1=m1, m2=m2,
        lam=lam, p_b=p_b, fn_i=fn_i, fn_t=fn_t,
    )  # fmt: skip


def holtrop_mennen_of(
    hull,
    speed: _In,
    *,
    abt: _In = 0.0,
    hb: _In = 0.0,
    at: _In | None = None,
    sapp: _In = 0.0,
    k2: _In = 1.5,
    c_stern: _In = 0.0,
    rho: _In = RHO_SEA_WATER,
    nu: _In = NU_SEA_WATER_15C,
    g: _In = 9.81,
    hydrostatics=None,
) -> HoltropMennen:
    """`holtrop_mennen` with the particulars measured on a designed hull's surface.

    From `diffhull.hydrostatics(hull)` at the design draught: ``lwl``, ``beam = bwl``,
    ``draught_fore = draught_aft = draught`` (even keel), ``displacement``, ``cm``,
    ``cwp``, ``wetted_area`` (the surface's, transom excluded) and
    ``lcb_percent = (lcb - lwl/2) / lwl · 100``. ``at=None`` takes the immersed transom
    area at rest from the design, ``hull.params.sac_area_aft`` (the SAC at x = 0). The
    other options are passed through (the hull has no bulb or appendages unless given).
    Differentiable back to the hull's parameters through the hydrostatics; pass
    ``hydrostatics`` (`diffhull.hydrostatics(hull)`) when it is already at hand.
    """
    from .._design import Hull
    from .._hydrostatics import hydrostatics as _hydrostatics

    if not isinstance(hull, Hull):
        raise TypeError(f"holtrop_mennen_of: expected a diffhull.Hull, got {type(hull).__name__}")
    hs = _hydrostatics(hull) if hydrostatics is None else hydrostatics
    return holtrop_mennen(
        lwl=hs.lwl,
        beam=hs.bwl,
        draught_fore=hs.draught,
        draught_aft=hs.draught,
        displacement=hs.displacement,
        lcb_percent=(hs.lcb - 0.5 * hs.lwl) / hs.lwl * 100.0,
        cm=hs.cm,
        cwp=hs.cwp,
        speed=speed,
        wetted_area=hs.wetted_area,
        abt=abt,
        hb=hb,
        at=hull.params.sac_area_aft if at is None else at,
        sapp=sapp,
        k2=k2,
        c_stern=c_stern,
        rho=rho,
        nu=nu,
        g=g,
    )
