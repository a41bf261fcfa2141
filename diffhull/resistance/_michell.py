"""Michell's (1898) thin-ship wave resistance, integrated on the B-spline surface itself."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._bspline import BSplineSurface, basis
from .._hydrostatics import _monotone_root, surface_and_draught

_T_NODES = 16  # Gauss–Legendre nodes per lambda panel
_GRADE = 0.5  # ratio of the graded depth panels toward the waterline
_B_SWITCH = 12.0  # Filon moments: fixed Gauss rule below |b| = 12, recurrence above
_N_MOMENT = 48
_PLANAR_TOL = 1e-6  # allowed |x(u, v) - x(0, v)| on the control net, relative to the length
_CHUNK_ELEMS = 1 << 21  # lambda nodes x quadrature nodes held at once


def michell(
    surface_or_hull,
    speed: Float[ArrayLike, ""],
    *,
    draught: Float[ArrayLike, ""] | None = None,
    rho: Float[ArrayLike, ""] = 1025.0,
    g: Float[ArrayLike, ""] = 9.80665,
    lambda_panels: int = 96,
    lambda_max: float = 30.0,
    x_sub: int = 4,
    n_x: int = 8,
    n_grade: int = 12,
    n_u: int = 6,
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
    - `lambda_panels`, `lambda_max`, `x_sub`, `n_x`, `n_grade`, `n_u`: the quadrature,
      static (see **Quadrature**).

    **Returns:** R_w [N], a scalar. Jit-compiled (new speeds, draughts and control points
    do not retrace), `jax.vmap`-able over speeds, differentiable w.r.t. the control net
    (so to the design parameters), the speed and the draught.

    **Formula** (Michell 1898, in the standard form of e.g. Tuck 1989 and Newman 1977,
    ch. 6, for a hull y = ±Y(x, z); R_w is the resistance of both sides together):

        R_w = (4ρg²/πU²) ∫₁^∞ |A(λ)|² λ²/√(λ²−1) dλ,
        A(λ) = ∬ Y_x exp(k₀λ²ζ + i k₀λx) dx dζ,   k₀ = g/U²,  ζ = z − T ≤ 0.

    On the surface Y_x dx dζ = −(S_u × S_v)_x du dv, so A is an integral over the immersed
    parameter domain 0 ≤ u ≤ u*(v), z(u*, v) = T (the waterline root of
    `diffhull.hydrostatics`): no offsets, no inversion of y(x, z). The constant and the
    two-sidedness are checked against published Michell coefficients of Wigley hulls
    (tests/test_michell.py).

    **Quadrature.**

    - λ: t = √(λ²−1) (λ = sec θ, t = tan θ) turns λ²/√(λ²−1) dλ into λ dt, so the
      integrand is smooth at λ = 1. ``lambda_panels`` equal panels of 16 Gauss–Legendre
      nodes cover 0 ≤ t ≤ √(Λ²−1), Λ = ``lambda_max``·(1 + 4/(k₀L)), L the keel-line
      length. The integrand decays only like λ⁻⁵ (at ζ = 0 the depth factor does not act;
      |A| ≈ |Y_x| at the waterline ends/(k₀²λ³)), so the leading tail
      (Y_x,aft² + Y_x,fore²)/(4k₀⁴Λ⁴) is added; what remains is ≲ 1e-8 of R_w on the
      Wigley hull (the untreated tail would be (Λ₀/Λ)⁴ of R_w, Λ₀ ≈ 0.8 at Fn 0.1 to 3.7
      at Fn 1). The rule needs about five nodes per period 2π/(k₀L) of the bow–stern
      interference, 16·``lambda_panels`` ≳ 0.8·``lambda_max``·(k₀L + 4): the defaults
      suffice for Fn = U/√(gL) ≥ 0.15 (on the Wigley hull still within 1e-8 at Fn 0.1, where
      that rule is not met; on the presets see below); for slower
      speeds raise ``lambda_panels`` ∝ 1/Fn².
    - x: Filon quadrature. Each v knot span's image under x(v) is cut into ``x_sub``
      panels of ``n_x`` ≤ 12 nodes; the depth-integrated density is interpolated there
      by a polynomial and integrated against e^{ik₀λx} exactly (moments by a 48-node
      Gauss rule for |k₀λh| ≤ 12, by their stable upward recurrence above), so x needs
      no resolution of the wave oscillation, at any speed.
    - depth: on each iso-v curve, Gauss–Legendre with ``n_u`` nodes on the u knot spans
      below u*, further cut at u*(1 − 2⁻ᵏ), k = 1…``n_grade``, which resolves e^{k₀λ²ζ}
      down to decay lengths 2^-``n_grade`` of the draught (k₀λ²T ≲ 1.6e4 by default). A
      non-planarity x(u, v) − x(0, v) (zero on a planar net) enters to first order, so
      derivatives w.r.t. every control point are those of the exact integral.

    **Accuracy** (defaults, float64). Against an independent scipy quadrature of the
    closed-form Wigley amplitude: ≤ 8e-9 relative for Fn 0.1–2. On the presets, against
    x_sub = 8, n_x = 10, n_u = 8, n_grade = 16, lambda_max = 60, lambda_panels = 384:
    patrol boat ≤ 7e-7 for Fn ≥ 0.15 (3e-6 at 0.1), sailing ship ≤ 9e-6 for Fn ≥ 0.15,
    ≤ 2e-6 for Fn ≥ 0.3 (6e-5 at 0.1); the x rule dominates (raise ``x_sub``). Michell's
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
        - D. Read, *A drag estimate for concept-stage ship design optimization*, PhD
          thesis, University of Maine (2009).
    """
    surface, draught = surface_and_draught(surface_or_hull, draught, "michell")
    counts = (("lambda_panels", lambda_panels), ("x_sub", x_sub), ("n_x", n_x), ("n_u", n_u))
    for name, val in counts:
        if not isinstance(val, int) or isinstance(val, bool) or val < 1:
            raise ValueError(f"{name} must be a positive int, got {val!r}")
    if n_x > 12:  # the moment recurrence is stable for degrees below |b| = 12
        raise ValueError(f"n_x must be at most 12, got {n_x!r}")
    if not isinstance(n_grade, int) or isinstance(n_grade, bool) or n_grade < 0:
        raise ValueError(f"n_grade must be a non-negative int, got {n_grade!r}")
    if not (isinstance(lambda_max, (int, float)) and lambda_max > 1):
        raise ValueError(f"lambda_max must be a number > 1, got {lambda_max!r}")
    as_f = lambda a: jnp.asarray(a, dtype=float)  # noqa: E731
    opts = (lambda_panels, float(lambda_max), x_sub, n_x, n_grade, n_u)
    return _michell(surface, as_f(speed), as_f(draught), as_f(rho), as_f(g), opts)


def _moments(b: Array, n: int) -> tuple[Array, Array]:
    """Real and imaginary parts of ``∫_{-1}^{1} s^k e^{i b s} ds``, k < n: ``b.shape + (n,)``.

    |b| ≤ 12: a 48-node Gauss rule (the Taylor remainder of e^{ibs} beyond its exact
    degree is < 1e-30). |b| > 12: the upward recurrence
    m_k = [e^{ib} − (−1)^k e^{−ib} − k m_{k−1}]/(ib), stable while k < |b|."""
    s, w = np.polynomial.legendre.leggauss(_N_MOMENT)
    sk = w[:, None] * s[:, None] ** np.arange(n)[None]  # (N, n)
    bs = b[..., None] * s
    small_re, small_im = jnp.cos(bs) @ sk, jnp.sin(bs) @ sk
    big = jnp.abs(b) > _B_SWITCH
    bb = jnp.where(big, b, _B_SWITCH)  # keeps the unused branch (and its gradient) finite
    c, sn = jnp.cos(bb), jnp.sin(bb)
    mr, mi = 2 * sn / bb, jnp.zeros_like(bb)
    re, im = [mr], [mi]
    for k in range(1, n):
        er, ei = (2 * c, 0.0) if k % 2 else (0.0, 2 * sn)  # e^{ib} - (-1)^k e^{-ib}
        tr, ti = er - k * mr, ei - k * mi
        mr, mi = ti / bb, -tr / bb  # (tr + i ti) / (i b)
        re.append(mr)
        im.append(mi)
    big = big[..., None]
    return (
        jnp.where(big, jnp.stack(re, -1), small_re),
        jnp.where(big, jnp.stack(im, -1), small_im),
    )


def _contract(e, a):
    return jnp.einsum("cpjd,pjd->cpj", e, a)


@jax.custom_jvp
def _depth_sums(kap, wgt, wd, zeta):
    """``Σ_d w·exp(κ_c ζ)`` over the depth nodes for ``w = wgt`` and ``w = wd``: the
    depth-integrated density of each λ node ``c`` at each x node, ``(C, P, n_x)`` each.
    Its JVP contracts the exponentials, computed once, with the tangents (``einsum``): XLA
    made the reverse pass of the elementwise form's AD more than 10× its forward, which
    dominated `michell`'s gradient (`benchmarks/compare_versions.py`)."""
    e = jnp.exp(kap[:, None, None, None] * zeta)  # fused into the sums, not stored
    return jnp.sum(wgt * e, -1), jnp.sum(wd * e, -1)


@_depth_sums.defjvp
def _depth_sums_jvp(primals, tangents):
    kap, wgt, wd, zeta = primals
    dk, dw, dwd, dz = tangents
    e = jnp.exp(kap[:, None, None, None] * zeta)
    k, dk = kap[:, None, None], dk[:, None, None]
    out = _contract(e, wgt), _contract(e, wd)
    d_out = tuple(_contract(e, dv) + k * _contract(e, v * dz) + dk * _contract(e, v * zeta)
                  for v, dv in ((wgt, dw), (wd, dwd)))  # fmt: skip
    return out, d_out


def _cut_params(coeffs: Array, knots: Array, degree: int, target: Array) -> Array:
    """`_monotone_root` for a batch of coefficient rows ``(..., n)`` at one target."""
    flat = coeffs.reshape(-1, coeffs.shape[-1])
    out = jax.vmap(lambda cc: _monotone_root(cc, knots, degree, target))(flat)
    return out.reshape(coeffs.shape[:-1])


@eqx.filter_jit
def _michell(surface: BSplineSurface, speed, draught, rho, g, opts) -> Array:
    lambda_panels, lambda_max, x_sub, n_x, n_grade, n_u = opts
    cp = surface.control_points
    ku, kv, pu, pv = surface.knots_u, surface.knots_v, surface.degree_u, surface.degree_v
    n_cu, n_cv = ku.shape[0] - pu - 1, kv.shape[0] - pv - 1
    keel_x = cp[0, :, 0]  # x(0, v), increasing; x(u, v) = x(0, v) for planar iso-v curves
    length = jax.lax.stop_gradient(keel_x[-1] - keel_x[0])

    # x panels: the image of each v knot span, cut in x_sub; n_x Gauss nodes each
    xa = basis(kv, pv, kv[pv:n_cv]) @ keel_x
    xb = basis(kv, pv, kv[pv + 1 : n_cv + 1]) @ keel_x
    edges = xa[:, None] + (xb - xa)[:, None] * (np.arange(x_sub + 1) / x_sub)
    xc = 0.5 * (edges[:, 1:] + edges[:, :-1]).ravel()  # (P,)
    xh = 0.5 * (edges[:, 1:] - edges[:, :-1]).ravel()
    sx = np.polynomial.legendre.leggauss(n_x)[0]
    lagrange = np.linalg.inv(sx[:, None] ** np.arange(n_x)[None])  # monomial coeffs = L @ values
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

    # lambda = sqrt(1 + t^2), 0 <= t <= t_max, 16-node Gauss panels
    k0 = g / speed**2
    lam_max = lambda_max * (1.0 + 4.0 / (k0 * length))
    t_max = jnp.sqrt(lam_max**2 - 1.0)
    st, wt = np.polynomial.legendre.leggauss(_T_NODES)
    tau = ((np.arange(lambda_panels)[:, None] + 0.5 * (st + 1.0)) / lambda_panels).ravel()
    wtau = np.tile(0.5 * wt, lambda_panels) / lambda_panels
    chunk = max(1, min(tau.size, _CHUNK_ELEMS // wgt.size))
    pad = -tau.size % chunk
    tau, wtau = np.pad(tau, (0, pad)), np.pad(wtau, (0, pad))  # zero-weight padding

    def integrand(t):  # |A|^2 lambda at a chunk of t
        lam = jnp.sqrt(1.0 + t**2)
        kap, q = k0 * lam**2, k0 * lam
        gr, gi = _depth_sums(kap, wgt, wgt * delta, zeta)  # at the x nodes (C, P, n_x)
        gi = q[:, None, None] * gi
        mr, mi = _moments(q[:, None] * xh, n_x)  # (C, P, n_x)
        lr, li = mr @ lagrange, mi @ lagrange
        cr, ci = jnp.cos(q[:, None] * xc)[..., None], jnp.sin(q[:, None] * xc)[..., None]
        wr = xh[:, None] * (cr * lr - ci * li)  # Filon weights h e^{iqc} ∫ l_j e^{iqhs} ds
        wi = xh[:, None] * (cr * li + ci * lr)
        ar = jnp.sum(wr * gr - wi * gi, (-1, -2))
        ai = jnp.sum(wr * gi + wi * gr, (-1, -2))
        return (ar**2 + ai**2) * lam

    f = jax.lax.map(jax.checkpoint(integrand), (t_max * tau).reshape(-1, chunk))
    integral = t_max * jnp.sum(wtau * f.ravel())

    # leading tail beyond lam_max from the waterline slopes Y_x at the two ends
    def end_slope(v_end):
        ce = jnp.einsum("j,ijk->ik", basis(kv, pv, v_end), cp)
        cve = jnp.einsum("j,ijk->ik", basis(kv, pv, v_end, 1), cp)
        ue = _monotone_root(ce[:, 2], ku, pu, draught)
        pu_, pv_ = basis(ku, pu, ue, 1) @ ce, basis(ku, pu, ue) @ cve
        nx_ = pu_[1] * pv_[2] - pu_[2] * pv_[1]
        dz = jnp.where(pu_[2] > 0, pu_[2], 1.0)
        return jnp.where(pu_[2] > 0, nx_ / (dz * (basis(kv, pv, v_end, 1) @ keel_x)), 0.0)

    slopes = end_slope(jnp.array(0.0)) ** 2 + end_slope(jnp.array(1.0)) ** 2
    tail = slopes / (4.0 * k0**4 * lam_max**4)
    rw = 4.0 * rho * g**2 / (jnp.pi * speed**2) * (integral + tail)

    planar_gap = jnp.max(jnp.abs(cp[..., 0] - keel_x[None]))
    rw = eqx.error_if(
        rw,
        ~(jnp.isfinite(speed) & (speed > 0)),
        "michell: speed must be finite and positive",
    )
    rw = eqx.error_if(
        rw,
        planar_gap > _PLANAR_TOL * length,
        "michell: the iso-v curves of the surface are not planar (x must depend on v only)",
    )
    return eqx.error_if(rw, ~jnp.isfinite(rw), "michell: non-finite wave resistance")
