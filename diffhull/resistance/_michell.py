"""Michell's (1898) thin-ship wave resistance, integrated on the B-spline surface itself."""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero
from jaxtyping import Array, ArrayLike, Float

from .._bspline import BSplineSurface, basis
from .._hydrostatics import _monotone_root, hydrostatics, surface_draught_and_knots

_T_NODES = 16  # Gauss–Legendre nodes per lambda panel
_GRADE = 0.5  # ratio of the graded depth panels toward the waterline
_PLANAR_TOL = 1e-6  # allowed |x(u, v) - x(0, v)| on the control net, relative to the length
_DIRECT_ELEMS = 1 << 24  # lambda nodes x quadrature nodes evaluated at once, at most
_CHUNK_ELEMS = 1 << 21  # ... and per chunk above that
_BATCH_ELEMS = 1 << 22  # michell_curve: lambda nodes x quadrature nodes x speeds at once

MICHELL_ACCURACY = {
    "default": {
        "lambda_panels": 16,
        "lambda_max": 15.0,
        "n_kappa": 32,
        "x_sub": 3,
        "n_x": 8,
        "n_grade": 9,
        "n_u": 4,
    },
    "high": {
        "lambda_panels": 96,
        "lambda_max": 30.0,
        "n_kappa": 0,
        "x_sub": 4,
        "n_x": 8,
        "n_grade": 12,
        "n_u": 6,
    },
}
"""The quadrature presets of `michell` and `michell_curve` (see `michell`, **Quadrature**)."""


class MichellCurve(eqx.Module):
    """Michell's wave resistance over speeds (`michell_curve`): ``speed`` [m/s], ``resistance``
    R_w [N], ``cw`` = R_w/(½ρU²S) and the wetted area ``wetted_area`` S [m²] of both
    sides (`diffhull.hydrostatics`) it is made dimensionless with."""

    speed: Float[Array, " n"]
    resistance: Float[Array, " n"]
    cw: Float[Array, " n"]
    wetted_area: Float[Array, ""]


def michell(
    surface_or_hull,
    speed: Float[ArrayLike, ""],
    *,
    draught: Float[ArrayLike, ""] | None = None,
    rho: Float[ArrayLike, ""] = 1025.0,
    g: Float[ArrayLike, ""] = 9.80665,
    accuracy: str = "default",
    lambda_panels: int | None = None,
    lambda_max: float | None = None,
    n_kappa: int | None = None,
    x_sub: int | None = None,
    n_x: int | None = None,
    n_grade: int | None = None,
    n_u: int | None = None,
) -> Float[Array, ""]:
    r"""Michell's thin-ship wave resistance [N] of the whole (two-sided) hull at ``speed`` [m/s].

    **Arguments:**

    - `surface_or_hull`: a `diffhull.Hull` (its ``surface``; ``draught`` defaults to
      ``params.draught``) or a bare `BSplineSurface` (then ``draught`` is required). The
      surface is the starboard side y ≥ 0, u up each iso-v curve, v aft to fore, as for
      `diffhull.hydrostatics`; its iso-v curves must be planar, x = x(v), as every lofted
      hull's are (checked on the control net to 1e-6 of the length by `eqx.error_if`).
    - `speed`: ship speed U > 0 [m/s]; zero, negative or non-finite speeds raise at run
      time (`eqx.error_if`) instead of returning NaN.
    - `draught`: waterplane height above the baseline [m].
    - `rho`, `g`: water density [kg/m³] and gravity [m/s²].
    - `accuracy`: ``"default"`` or ``"high"``, a preset of the quadrature options
      (`diffhull.resistance.MICHELL_ACCURACY`); any of `lambda_panels`, `lambda_max`,
      `n_kappa`, `x_sub`, `n_x`, `n_grade`, `n_u` given overrides its value (static
      ints, `lambda_max` a float; see **Quadrature**).

    **Returns:** R_w [N], a scalar. Jit-compiled (new speeds, draughts and control points
    do not retrace), differentiable w.r.t. the control net (so to the design parameters),
    the speed and the draught, and `jax.vmap`-able: a vmap over the speed alone computes
    the speed-independent work once and integrates the speeds in `michell_curve`'s
    batches, so it costs per speed no more than one call.

    **Formula** (Michell 1898, in the standard form of e.g. Tuck 1989 and Newman 1977,
    ch. 6, for a hull y = ±Y(x, z); R_w is the resistance of both sides together):

        R_w = (4ρg²/πU²) ∫₁^∞ |A(λ)|² λ²/√(λ²−1) dλ,
        A(λ) = ∬ Y_x exp(k₀λ²ζ + i k₀λx) dx dζ,   k₀ = g/U²,  ζ = z − T ≤ 0.

    On the surface Y_x dx dζ = −(S_u × S_v)_x du dv, so A is an integral over the immersed
    parameter domain 0 ≤ u ≤ u*(v), z(u*, v) = T (the waterline root of
    `diffhull.hydrostatics`): no offsets, no inversion of y(x, z). The constant and the
    two-sidedness are checked against published Michell coefficients of Wigley hulls
    (tests/test_michell.py).

    **Quadrature.** A(λ) = Σ_x W_x(k₀λ) G_x(k₀λ²): Filon weights W in x times the
    depth-integrated density G_x(κ) = ∫ Y_x e^{κζ} dζ at each x node. Everything but the
    λ rule is computed once per surface (`michell_curve` shares it over speeds).

    - x: Filon quadrature. Each v knot span's image under x(v) is cut into ``x_sub``
      panels of ``n_x`` ≤ 12 Gauss nodes; the density there is interpolated by a
      polynomial and integrated against e^{ik₀λx} exactly (the weights by their power
      series for small k₀λh, by the moments' upward recurrence above), so x needs no
      resolution of the wave oscillation, at any speed.
    - depth: on each iso-v curve, Gauss–Legendre with ``n_u`` nodes on the u knot spans
      below u*, further cut at u*(1 − 2⁻ᵏ), k = 1…``n_grade``, which resolves e^{κζ}
      down to decay lengths 2^-``n_grade`` of the draught. A non-planarity
      x(u, v) − x(0, v) (zero on a planar net) enters to first order, so derivatives
      w.r.t. every control point are those of the exact integral.
    - κ: G_x is a Laplace transform of the density, smooth in log κ, with κG_x tending to
      the waterline slope as κ → ∞. With ``n_kappa`` > 0, κG_x is evaluated at
      ``n_kappa`` Chebyshev points of log κ over [k₀, k₀Λ²] and interpolated
      (barycentric form) to every λ node, so the exponentials cost ``n_kappa`` per
      depth node instead of one per λ node; ``n_kappa = 0`` evaluates G_x at every λ.
    - λ: t = √(λ²−1) (λ = sec θ, t = tan θ) turns λ²/√(λ²−1) dλ into λ dt, so the
      integrand is smooth at λ = 1. ``lambda_panels`` equal panels of 16 Gauss–Legendre
      nodes cover 0 ≤ t ≤ √(Λ²−1), Λ = ``lambda_max``·(1 + 4/(k₀L)), L the keel-line
      length. The integrand decays only like λ⁻⁵ (at ζ = 0 the depth factor does not act;
      |A| ≈ |Y_x| at the waterline ends/(k₀²λ³)), so the leading tail
      (Y_x,aft² + Y_x,fore²)/(4k₀⁴Λ⁴) is added. The bow–stern interference oscillates
      with period 2π/(k₀L) in λ: slower speeds need ``lambda_panels`` ∝ 1/Fn².

    **Accuracy** (float64, Fn = U/√(gL)). ``accuracy="high"`` (96 panels, Λ from 30,
    ``n_kappa = 0``, x_sub 4, n_x 8, n_grade 12, n_u 6): against an independent scipy
    quadrature of the closed-form Wigley amplitude ≤ 8e-9 relative for Fn 0.1–2.
    ``accuracy="default"`` (16 panels, Λ from 15, ``n_kappa = 32``, x_sub 3, n_x 8,
    n_grade 9, n_u 4) is within **1e-4** of ``"high"`` for Fn 0.15–1.0 on the Wigley
    hull and both presets (tests/test_michell.py); below Fn 0.15 use ``"high"``. Michell's
    theory itself is thin-ship, linear and inviscid (no sinkage, trim, breaking or
    viscous effects): good for trends and hull-form comparison, not for absolute
    resistance at low Fn.

    **Transom sterns.** Only the wetted hull surface is integrated; the transom face (the
    v = 0 iso-curve's plane) carries no sources. The centreplane source sheet is then open
    at an immersed transom, with net outflow U × (immersed transom area): the dry-transom
    model, in which the flow leaves the transom edge cleanly and the hollow behind it acts
    as part of the body. It is the same as the transom boundary term Y(x_T) e^{ik₀λx_T}
    of offsets-based Michell codes that integrate Y rather than Y_x by parts (e.g. the
    Filon code of Read 2009). It is meaningful only when the transom runs dry (high
    transom Froude numbers); at lower speeds it overestimates R_w. The force of the
    missing hydrostatic pressure on a dry transom, ρg∬(T − z) dA, is a separate term and
    is not included.

    ??? cite "References"

        - J. H. Michell, *The wave resistance of a ship*, Phil. Mag. (5) 45 (1898) 106–123.
        - E. O. Tuck, *The wave resistance formula of J.H. Michell (1898) and its
          significance to recent research in ship hydrodynamics*, J. Austral. Math. Soc.
          Ser. B 30 (1989) 365–377.
        - J. N. Newman, *Marine Hydrodynamics*, MIT Press (1977), ch. 6.
        - L. N. G. Filon, *On a quadrature formula for trigonometric integrals*, Proc. Roy.
          Soc. Edinburgh 49 (1928) 38–47.
        - J.-P. Berrut, L. N. Trefethen, *Barycentric Lagrange interpolation*, SIAM Review
          46 (2004) 501–517.
        - D. Read, *A drag estimate for concept-stage ship design optimization*, PhD
          thesis, University of Maine (2009).

    """
    surface, draught, u_knots = surface_draught_and_knots(surface_or_hull, draught, "michell")
    geometry, outer = _options(accuracy, lambda_panels=lambda_panels, lambda_max=lambda_max, n_kappa=n_kappa,
                               x_sub=x_sub, n_x=n_x, n_grade=n_grade, n_u=n_u)  # fmt: skip
    as_f = lambda a: jnp.asarray(a, dtype=float)
    return _michell(surface, as_f(speed), draught, as_f(rho), as_f(g), geometry, outer, u_knots)


def michell_curve(
    surface_or_hull,
    speeds: Float[ArrayLike, " n"],
    *,
    draught: Float[ArrayLike, ""] | None = None,
    rho: Float[ArrayLike, ""] = 1025.0,
    g: Float[ArrayLike, ""] = 9.80665,
    accuracy: str = "default",
    lambda_panels: int | None = None,
    lambda_max: float | None = None,
    n_kappa: int | None = None,
    x_sub: int | None = None,
    n_x: int | None = None,
    n_grade: int | None = None,
    n_u: int | None = None,
) -> MichellCurve:
    r"""Michell's wave resistance of one hull at many speeds: `michell` at each of ``speeds``.

    **Arguments:** as `michell`, with ``speeds`` a 1-D array of speeds [m/s] (each
    finite and positive, checked by `eqx.error_if`).

    **Returns:** a `MichellCurve`: the speeds, R_w [N] at each, Cw = R_w/(½ρU²S) and the
    wetted area S of both sides (`diffhull.hydrostatics`, transom excluded). Equal to
    `michell` at each speed (same quadrature); the speed-independent part — the surface
    evaluation, the waterline cut, the x and depth nodes and their weights, the tail's
    waterline slopes — is computed once, and the speeds are integrated in vectorised
    batches. Jit-compiled and differentiable as `michell`.

    """
    surface, draught, u_knots = surface_draught_and_knots(surface_or_hull, draught, "michell_curve")
    geometry, outer = _options(accuracy, lambda_panels=lambda_panels, lambda_max=lambda_max, n_kappa=n_kappa,
                               x_sub=x_sub, n_x=n_x, n_grade=n_grade, n_u=n_u)  # fmt: skip
    speeds = jnp.asarray(speeds, dtype=float)
    if speeds.ndim != 1 or speeds.shape[0] < 1:
        raise ValueError(
            f"speeds must be a non-empty 1-D array of speeds, got shape {speeds.shape}"
        )
    as_f = lambda a: jnp.asarray(a, dtype=float)
    rho = as_f(rho)
    rw = _michell_curve(surface, speeds, draught, rho, as_f(g), geometry, outer, u_knots)
    area = hydrostatics(surface_or_hull, draught).wetted_area  # a Hull: its static u knots
    return MichellCurve(speeds, rw, rw / (0.5 * rho * speeds**2 * area), area)


def _options(accuracy, **given) -> tuple:
    """The quadrature options: the ``accuracy`` preset, overridden by every given one,
    checked by name."""
    if accuracy not in MICHELL_ACCURACY:
        raise ValueError(
            f"accuracy must be one of {', '.join(map(repr, MICHELL_ACCURACY))}, got {accuracy!r}"
        )
    opts = {**MICHELL_ACCURACY[accuracy], **{k: v for k, v in given.items() if v is not None}}
    for name in ("lambda_panels", "x_sub", "n_x", "n_u"):
        val = opts[name]
        if not isinstance(val, int) or isinstance(val, bool) or val < 1:
            raise ValueError(f"{name} must be a positive int, got {val!r}")
    if opts["n_x"] > 12:  # the moment recurrence is stable for degrees below |b| = 12
        raise ValueError(f"n_x must be at most 12, got {opts['n_x']!r}")
    for name in ("n_grade", "n_kappa"):
        val = opts[name]
        if not isinstance(val, int) or isinstance(val, bool) or val < 0:
            raise ValueError(f"{name} must be a non-negative int, got {val!r}")
    val = opts["lambda_max"]
    if not (isinstance(val, (int, float)) and not isinstance(val, bool) and val > 1):
        raise ValueError(f"lambda_max must be a number > 1, got {val!r}")
    geometry = (opts["x_sub"], opts["n_x"], opts["n_grade"], opts["n_u"])
    return geometry, (
        opts["lambda_panels"],
        float(opts["lambda_max"]),
        opts["n_kappa"],
        opts["n_x"],
    )


_COS = tuple((-1) ** k / math.factorial(2 * k) for k in range(10))
_SIN = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(10))


_TWO_PI_HI = 6.28125  # 2π = _TWO_PI_HI + _TWO_PI_LO, the first exact in 9 bits (Cody & Waite)
_TWO_PI_LO = 1.9353071795864769253e-3


def _cis(x: Array) -> tuple[Array, Array]:
    """``(cos x, sin x)``: x reduced to r ∈ [−π, π] with 2π in two parts (Cody & Waite
    1980), the Taylor series of degree 19 at r/4 (remainder < 1e-18) and two double-angle
    steps; within 2e-15 for |x| ≤ 1e3, by multiply-adds only (in place of XLA:CPU's
    slower float64 ``cos``/``sin``)."""
    n = jnp.round(x / (2 * np.pi))
    a = 0.25 * ((x - n * _TWO_PI_HI) - n * _TWO_PI_LO)
    a2 = a * a
    c, s = _COS[-1], _SIN[-1]
    for ck, sk in zip(_COS[-2::-1], _SIN[-2::-1]):
        c, s = c * a2 + ck, s * a2 + sk
    s = s * a
    for _ in range(2):
        c, s = 2 * c * c - 1, 2 * s * c
    return c, s


def _filon_weights(b: Array, n: int) -> tuple[Array, Array]:
    """Real and imaginary parts of ``∫_{-1}^{1} l_j(s) e^{i b s} ds`` for the Lagrange
    polynomials l_j of the ``n`` Gauss–Legendre nodes: ``b.shape + (n,)``.

    With the moments m_k = ∫ s^k e^{ibs} ds: for |b| > b₀, the upward recurrence
    m_k = [e^{ib} − (−1)^k e^{−ib} − k m_{k−1}]/(ib), whose rounding grows like
    (n − 1)!/|b|^(n−1), so b₀ = ((n − 1)!)^(1/(n−1)) (3.4 for n = 8); for |b| ≤ b₀ the
    power series Σ_m (ib)^m/m! ∫ l_j s^m ds, to a remainder < 1e-17. Within 1e-13 of
    the exact integrals (tests/test_michell.py)."""
    switch = max(1.0, math.factorial(n - 1) ** (1.0 / max(n - 1, 1)))
    terms = next(m for m in range(1, 200) if switch**m / math.factorial(m) < 1e-17)
    sx = np.polynomial.legendre.leggauss(n)[0]
    lagrange = np.linalg.inv(sx[:, None] ** np.arange(n)[None])  # monomial coeffs = L @ values
    m, k = np.arange(terms)[:, None], np.arange(n)[None]
    integ = np.where((m + k) % 2 == 0, 2.0 / (m + k + 1), 0.0) @ lagrange  # ∫ l_j s^m ds
    sign = (-1.0) ** (m // 2)
    big = jnp.abs(b) > switch
    zero = (b == 0)[..., None]
    bs = jnp.where(big | (b == 0), 1.0, b)[..., None]  # the series' argument: small, non-zero
    mm = np.arange(terms)
    powers = jnp.abs(bs) ** mm * jnp.where(mm % 2 == 1, jnp.sign(bs), 1.0)  # b^m
    scale = np.array([1.0 / math.factorial(i) for i in mm])[:, None]
    small_re = jnp.where(zero, integ[0], powers @ (np.where(m % 2 == 0, sign, 0.0) * scale * integ))
    small_im = jnp.where(zero, 0.0, powers @ (np.where(m % 2 == 1, sign, 0.0) * scale * integ))
    bb = jnp.where(big, b, switch)  # keeps the unused branch (and its gradient) finite
    c, sn = _cis(bb)
    mr, mi = 2 * sn / bb, jnp.zeros_like(bb)
    re, im = [mr], [mi]
    for i in range(1, n):
        er, ei = (2 * c, 0.0) if i % 2 else (0.0, 2 * sn)  # e^{ib} - (-1)^i e^{-ib}
        tr, ti = er - i * mr, ei - i * mi
        mr, mi = ti / bb, -tr / bb  # (tr + i ti) / (i b)
        re.append(mr)
        im.append(mi)
    big = big[..., None]
    return (
        jnp.where(big, jnp.stack(re, -1) @ lagrange, small_re),
        jnp.where(big, jnp.stack(im, -1) @ lagrange, small_im),
    )


def _chebyshev_matrix(x: Array, n: int) -> Array:
    """``(len(x), n)``: the values at ``x`` ∈ [−1, 1] of the Lagrange polynomials of the
    ``n`` Chebyshev points cos(π(j + ½)/n) (barycentric form, Berrut & Trefethen 2004)."""
    j = np.arange(n)
    nodes, w = np.cos(np.pi * (j + 0.5) / n), (-1.0) ** j * np.sin(np.pi * (j + 0.5) / n)
    diff = x[:, None] - nodes
    on = jnp.abs(diff) < 1e-14
    r = w / jnp.where(on, 1.0, diff)
    r = jnp.where(jnp.any(on, 1, keepdims=True), on.astype(float), r)
    return r / jnp.sum(r, 1, keepdims=True)


@jax.custom_jvp
def _depth_sums(kap, wgt, wd, zeta):
    """``Σ_d w·exp(κ_c ζ)`` over the depth nodes for ``w = wgt`` and ``w = wd``: the
    depth-integrated density of each λ node ``c`` at each x node, ``(C, P, n_x)`` each.

    Its JVP computes the exponentials once and contracts them with every non-zero
    tangent term at once (one batched product): the tangent of Σ w e^{κζ} is
    Σ (ẇ + κ w ζ̇ + κ̇ w ζ) e^{κζ}, and a zero tangent (the speed's, under a gradient
    w.r.t. the control net) costs nothing."""
    e = jnp.exp(kap[:, None, None, None] * zeta)  # fused into the sums, not stored
    return jnp.sum(wgt * e, -1), jnp.sum(wd * e, -1)


def _depth_sums_jvp(primals, tangents):
    kap, wgt, wd, zeta = primals
    dk, dw, dwd, dz = (None if isinstance(t, SymbolicZero) else t for t in tangents)
    e = jnp.exp(kap[:, None, None, None] * zeta)
    out = jnp.einsum("cpjd,pjd->cpj", e, wgt), jnp.einsum("cpjd,pjd->cpj", e, wd)
    terms = []  # tangent terms linear in (dw, dwd, dz), contracted with e at once
    for v, dv in ((wgt, dw), (wd, dwd)):
        terms += [
            dv if dv is not None else jnp.zeros_like(v),
            v * dz if dz is not None else jnp.zeros_like(v),
        ]
    d_out = [jnp.zeros_like(out[0]), jnp.zeros_like(out[1])]
    if dw is not None or dwd is not None or dz is not None:
        sums = jnp.einsum("cpjd,tpjd->tcpj", e, jnp.stack(terms))
        k = kap[:, None, None]
        d_out = [sums[0] + k * sums[1], sums[2] + k * sums[3]]
    if dk is not None:  # the speed's tangent
        for i, v in enumerate((wgt, wd)):
            d_out[i] = d_out[i] + dk[:, None, None] * jnp.einsum("cpjd,pjd->cpj", e, v * zeta)
    return out, tuple(d_out)


_depth_sums.defjvp(_depth_sums_jvp, symbolic_zeros=True)


def _cut_params(coeffs: Array, knots, degree: int, target: Array) -> Array:
    """`_monotone_root` for a batch of coefficient rows ``(..., n)`` at one target."""
    flat = coeffs.reshape(-1, coeffs.shape[-1])
    out = jax.vmap(lambda cc: _monotone_root(cc, knots, degree, target))(flat)
    return out.reshape(coeffs.shape[:-1])


class _Nodes(eqx.Module):
    """The speed-independent part of A(λ): the x panels (centres ``xc``, half-widths
    ``xh``), the weights ``wgt`` of the depth nodes below every x node, ``wd = wgt·δ``
    (δ = x(u, v) − x(0, v), zero on a planar net), their heights ``zeta`` = z − T, the
    summed squared waterline-end slopes of the tail, the keel-line length and the
    largest non-planarity of the net."""

    xc: Float[Array, " p"]
    xh: Float[Array, " p"]
    wgt: Float[Array, "p n_x d"]
    wd: Float[Array, "p n_x d"]
    zeta: Float[Array, "p n_x d"]
    slopes: Float[Array, ""]
    length: Float[Array, ""]
    planar_gap: Float[Array, ""]


def _nodes(
    surface: BSplineSurface, draught, x_sub: int, n_x: int, n_grade: int, n_u: int, u_knots
) -> _Nodes:
    cp = surface.control_points
    ku, kv, pu, pv = surface.knots_u, surface.knots_v, surface.degree_u, surface.degree_v
    if u_knots is not None:
        ku = np.asarray(u_knots)  # static: the span-polynomial basis
    n_cu, n_cv = ku.shape[0] - pu - 1, kv.shape[0] - pv - 1
    keel_x = cp[0, :, 0]  # x(0, v), increasing; x(u, v) = x(0, v) for planar iso-v curves
    length = keel_x[-1] - keel_x[0]  # differentiated: Λ and the κ points move with it

    # x panels: the image of each v knot span, cut in x_sub; n_x Gauss nodes each
    xa = basis(kv, pv, kv[pv:n_cv]) @ keel_x
    xb = basis(kv, pv, kv[pv + 1 : n_cv + 1]) @ keel_x
    edges = xa[:, None] + (xb - xa)[:, None] * (np.arange(x_sub + 1) / x_sub)
    xc = 0.5 * (edges[:, 1:] + edges[:, :-1]).ravel()  # (P,)
    xh = 0.5 * (edges[:, 1:] - edges[:, :-1]).ravel()
    sx = np.polynomial.legendre.leggauss(n_x)[0]
    xi = xc[:, None] + xh[:, None] * sx  # (P, n_x)
    v = _monotone_root(keel_x, kv, pv, xi)

    # depth: 0 <= u <= u* on each iso-v curve, cut at the u knots and graded toward u*
    mv0, mv1 = basis(kv, pv, v), basis(kv, pv, v, 1)  # (P, n_x, n_cv)
    c = jnp.einsum("pjb,abk->pjak", mv0, cp)  # iso-v control polygons (P, n_x, n_cu, 3)
    cv = jnp.einsum("pjb,abk->pjak", mv1, cp)
    dxdv = mv1 @ keel_x
    us = _cut_params(c[..., 2], ku, pu, draught)  # (P, n_x)
    bnd = jnp.sort(
        jnp.concatenate(
            [
                jnp.zeros(us.shape + (1,)),
                jnp.minimum(ku[pu + 1 : n_cu], us[..., None]),
                us[..., None] * (1.0 - _GRADE ** np.arange(1, n_grade + 1)),
                us[..., None],
            ],
            -1,
        ),
        -1,
    )
    su, wu = np.polynomial.legendre.leggauss(n_u)
    half = 0.5 * (bnd[..., 1:] - bnd[..., :-1])
    u = (bnd[..., :-1] + half)[..., None] + half[..., None] * su  # (P, n_x, M, n_u)
    nu0, nu1 = basis(ku, pu, u), basis(ku, pu, u, 1)
    pt = jnp.einsum("pjmia,pjak->pjmik", nu0, c)
    s_u = jnp.einsum("pjmia,pjak->pjmik", nu1, c)
    s_v = jnp.einsum("pjmia,pjak->pjmik", nu0, cv)
    n_xc = s_u[..., 1] * s_v[..., 2] - s_u[..., 2] * s_v[..., 1]  # (S_u x S_v)_x
    shape = xi.shape + (-1,)
    wgt = (half[..., None] * wu * n_xc / dxdv[..., None, None]).reshape(shape)
    zeta = (pt[..., 2] - draught).reshape(shape)
    delta = (pt[..., 0] - xi[..., None, None]).reshape(shape)

    # the waterline slopes Y_x at the two ends, for the tail beyond lambda_max
    def end_slope(v_end):
        ce = jnp.einsum("j,ijk->ik", basis(kv, pv, v_end), cp)
        cve = jnp.einsum("j,ijk->ik", basis(kv, pv, v_end, 1), cp)
        ue = _monotone_root(ce[:, 2], ku, pu, draught)
        pu_, pv_ = basis(ku, pu, ue, 1) @ ce, basis(ku, pu, ue) @ cve
        nx_ = pu_[1] * pv_[2] - pu_[2] * pv_[1]
        dz = jnp.where(pu_[2] > 0, pu_[2], 1.0)
        return jnp.where(pu_[2] > 0, nx_ / (dz * (basis(kv, pv, v_end, 1) @ keel_x)), 0.0)

    slopes = end_slope(jnp.array(0.0)) ** 2 + end_slope(jnp.array(1.0)) ** 2
    planar_gap = jnp.max(jnp.abs(cp[..., 0] - keel_x[None]))
    return _Nodes(xc, xh, wgt, wgt * delta, zeta, slopes, length, planar_gap)


def _resistance(nodes: _Nodes, speed, rho, g, lambda_panels: int, lambda_max: float, n_kappa: int,
                n_x: int) -> Array:  # fmt: skip
    """R_w at one speed from the speed-independent nodes: the λ integral of |A|²λ dt."""
    k0 = g / speed**2
    lam_max = lambda_max * (1.0 + 4.0 / (k0 * nodes.length))
    t_max = jnp.sqrt(lam_max**2 - 1.0)
    st, wt = np.polynomial.legendre.leggauss(_T_NODES)
    tau = ((np.arange(lambda_panels)[:, None] + 0.5 * (st + 1.0)) / lambda_panels).ravel()
    wtau = np.tile(0.5 * wt, lambda_panels) / lambda_panels
    xc, xh = nodes.xc, nodes.xh
    if n_kappa:  # κ·G at Chebyshev points in log κ over [k0, k0 Λ²]
        w_lo, w_hi = jnp.log(k0), jnp.log(k0 * lam_max**2)
        cheb = np.cos(np.pi * (np.arange(n_kappa) + 0.5) / n_kappa)
        kap_k = jnp.exp(0.5 * (w_lo + w_hi) + 0.5 * (w_hi - w_lo) * cheb)
        h_r, h_i = (
            kap_k[:, None, None] * s for s in _depth_sums(kap_k, nodes.wgt, nodes.wd, nodes.zeta)
        )

    def integrand(t):  # |A|^2 lambda at a chunk of t
        lam = jnp.sqrt(1.0 + t**2)
        kap, q = k0 * lam**2, k0 * lam
        if n_kappa:
            interp = _chebyshev_matrix((2 * jnp.log(kap) - w_lo - w_hi) / (w_hi - w_lo), n_kappa)
            interp = interp / kap[:, None]
            gr, gi = jnp.einsum("ck,kpj->cpj", interp, h_r), jnp.einsum("ck,kpj->cpj", interp, h_i)
        else:
            gr, gi = _depth_sums(kap, nodes.wgt, nodes.wd, nodes.zeta)  # at the x nodes (C, P, n_x)
        gi = q[:, None, None] * gi
        lr, li = _filon_weights(q[:, None] * xh, n_x)  # (C, P, n_x)
        cr, ci = (a[..., None] for a in _cis(q[:, None] * xc))
        wr = xh[:, None] * (cr * lr - ci * li)  # Filon weights h e^{iqc} ∫ l_j e^{iqhs} ds
        wi = xh[:, None] * (cr * li + ci * lr)
        ar = jnp.sum(wr * gr - wi * gi, (-1, -2))
        ai = jnp.sum(wr * gi + wi * gr, (-1, -2))
        return (ar**2 + ai**2) * lam

    size = nodes.wgt.size if not n_kappa else nodes.xc.size * n_x * n_kappa
    if tau.size * size <= _DIRECT_ELEMS:  # all lambda nodes at once
        f = integrand(t_max * tau)
    else:  # chunks of lambda nodes, recomputed in the reverse pass
        chunk = max(1, min(tau.size, _CHUNK_ELEMS // size))
        pad = -tau.size % chunk
        tau, wtau = np.pad(tau, (0, pad)), np.pad(wtau, (0, pad))  # zero-weight padding
        f = jax.lax.map(jax.checkpoint(integrand), (t_max * tau).reshape(-1, chunk)).ravel()
    integral = t_max * jnp.sum(wtau * f)
    tail = nodes.slopes / (4.0 * k0**4 * lam_max**4)
    return 4.0 * rho * g**2 / (jnp.pi * speed**2) * (integral + tail)


def _checked(rw, speed, nodes: _Nodes, func: str):
    rw = eqx.error_if(
        rw,
        ~jnp.all(jnp.isfinite(speed) & (speed > 0)),
        f"{func}: speed must be finite and positive",
    )
    rw = eqx.error_if(
        rw,
        nodes.planar_gap > _PLANAR_TOL * nodes.length,
        f"{func}: the iso-v curves of the surface are not planar (x must depend on v only)",
    )
    return eqx.error_if(rw, ~jnp.all(jnp.isfinite(rw)), f"{func}: non-finite wave resistance")


def _resistance_batch(nodes: _Nodes, speeds, rho, g, outer) -> Array:
    """`_resistance` at each of ``speeds``, in `jax.lax.map` batches of speeds whose
    working set is at most `_BATCH_ELEMS` elements (all at once it outgrows the caches)."""
    lambda_panels, _, n_kappa, n_x = outer
    work = _T_NODES * lambda_panels * nodes.xc.size * n_x * (n_kappa or nodes.wgt.shape[-1])
    batch = max(1, min(speeds.shape[0], _BATCH_ELEMS // work))
    return jax.lax.map(lambda u: _resistance(nodes, u, rho, g, *outer), speeds, batch_size=batch)


@functools.partial(jax.custom_jvp, nondiff_argnums=(4,))
def _resistance_at(nodes: _Nodes, speed, rho, g, outer) -> Array:
    """`_resistance`, whose `jax.vmap` over the speed alone is `_resistance_batch` (a
    vmapped `michell` costs per speed what `michell_curve` does) and whose derivatives
    are `_resistance`'s (a `custom_vmap` alone has no reverse mode)."""
    return _batched_over_speeds(outer)(nodes, speed, rho, g)


@_resistance_at.defjvp
def _resistance_at_jvp(outer, primals, tangents):
    return jax.jvp(lambda *a: _resistance(*a, *outer), primals, tangents)


@functools.lru_cache(maxsize=16)
def _batched_over_speeds(outer):
    """`_resistance` for the quadrature ``outer``, with the batching rule of `_resistance_at`:
    speeds alone in `_resistance_batch`; densities or gravities too, one at a time; a
    batch of hulls as a plain vmap."""

    def plain(nodes, speed, rho, g):
        return _resistance(nodes, speed, rho, g, *outer)

    fun = jax.custom_batching.custom_vmap(plain)

    @fun.def_vmap
    def rule(axis_size, in_batched, nodes, speed, rho, g):
        if any(jax.tree_util.tree_leaves(in_batched[0])):
            axes = jax.tree_util.tree_map(lambda b: 0 if b else None, tuple(in_batched))
            return jax.vmap(plain, in_axes=axes)(nodes, speed, rho, g), True
        if in_batched[2] or in_batched[3]:
            args = tuple(x if b else jnp.broadcast_to(x, (axis_size,))
                         for x, b in zip((speed, rho, g), in_batched[1:]))  # fmt: skip
            return jax.lax.map(lambda a: plain(nodes, *a), args), True
        return _resistance_batch(nodes, speed, rho, g, outer), True

    return fun


@eqx.filter_jit
def _michell(surface: BSplineSurface, speed, draught, rho, g, geometry, outer, u_knots) -> Array:
    nodes = jax.lax.optimization_barrier(_nodes(surface, draught, *geometry, u_knots))
    return _checked(_resistance_at(nodes, speed, rho, g, outer), speed, nodes, "michell")


@eqx.filter_jit
def _michell_curve(
    surface: BSplineSurface, speeds, draught, rho, g, geometry, outer, u_knots
) -> Array:
    nodes = jax.lax.optimization_barrier(_nodes(surface, draught, *geometry, u_knots))
    return _checked(_resistance_batch(nodes, speeds, rho, g, outer), speeds, nodes, "michell_curve")
