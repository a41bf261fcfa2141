"""Hydrostatics measured on the B-spline surface itself, cut exactly at the waterplane."""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._bspline import (
    BSplineSurface,
    basis,
    basis_derivatives,
    clamped_uniform_knots,
    span_basis,
    span_placement,
    span_polynomials,
)
from ._roots import bracketed_newton

_FIELDS = (
    ("displacement", "m^3", "volume of displacement, both sides"),
    ("lcb", "m", "longitudinal centre of buoyancy, from x = 0"),
    ("vcb", "m", "vertical centre of buoyancy KB, from the baseline"),
    ("awp", "m^2", "waterplane area, both sides"),
    ("lcf", "m", "longitudinal centre of flotation, from x = 0"),
    ("bmt", "m", "transverse metacentric radius I_T / V"),
    ("bml", "m", "longitudinal metacentric radius I_L / V (about the LCF)"),
    ("kmt", "m", "transverse metacentre above the baseline, KB + BMt"),
    ("kml", "m", "longitudinal metacentre above the baseline, KB + BMl"),
    ("wetted_area", "m^2", "wetted hull surface, both sides, transom excluded"),
    ("lwl", "m", "waterline length measured on the surface"),
    ("bwl", "m", "waterline breadth measured on the surface"),
    ("midship_area", "m^2", "immersed section area at x = x_aft + lwl/2, both sides"),
    ("cb", "-", "block coefficient V / (lwl bwl T)"),
    ("cp", "-", "prismatic coefficient V / (midship_area lwl)"),
    ("cm", "-", "midship coefficient midship_area / (bwl T)"),
    ("cwp", "-", "waterplane coefficient awp / (lwl bwl)"),
    ("draught", "m", "waterplane height above the baseline"),
)


class Hydrostatics(eqx.Module):
    """Hydrostatic particulars of a symmetric hull at one draught (SI, x from the aft
    end of the waterline, z from the baseline). ``print`` shows a table; `as_dict`
    gives plain floats for JSON."""

    displacement: Float[Array, "..."]
    lcb: Float[Array, "..."]
    vcb: Float[Array, "..."]
    awp: Float[Array, "..."]
    lcf: Float[Array, "..."]
    bmt: Float[Array, "..."]
    bml: Float[Array, "..."]
    kmt: Float[Array, "..."]
    kml: Float[Array, "..."]
    wetted_area: Float[Array, "..."]
    lwl: Float[Array, "..."]
    bwl: Float[Array, "..."]
    midship_area: Float[Array, "..."]
    cb: Float[Array, "..."]
    cp: Float[Array, "..."]
    cm: Float[Array, "..."]
    cwp: Float[Array, "..."]
    draught: Float[Array, "..."]

    def as_dict(self) -> dict[str, float]:
        return {name: float(getattr(self, name)) for name, _, _ in _FIELDS}

    def __str__(self) -> str:
        lines = [f"{'quantity':<14}{'value':>14}  {'unit':<5} meaning"]
        for name, unit, meaning in _FIELDS:
            lines.append(f"{name:<14}{float(getattr(self, name)):>14.6f}  {unit:<5} {meaning}")
        return "\n".join(lines)


N_V, N_U = 24, 8
"""`hydrostatics`' default quadrature: nodes per v span and per u span."""


def _inside(coeffs, target):
    """Whether ``target`` lies strictly between the end values of increasing ``coeffs``:
    where `_monotone_root` is a root, not an end it was clipped to."""
    return (target > coeffs[0]) & (target < coeffs[-1])


def _bracketed_root(coeffs, knots, degree, target, iterations=50):
    """`_monotone_root` before its last step: the gradient-stopped root of safeguarded Newton
    (`bracketed_newton`)."""
    cs = jax.lax.stop_gradient(coeffs)
    tg = jax.lax.stop_gradient(target)
    ks = knots if isinstance(knots, np.ndarray) else jax.lax.stop_gradient(knots)

    if isinstance(ks, np.ndarray):  # static knots: the curve's span polynomials, folded once
        spline = span_polynomials(ks, degree)
        span_coeffs = spline.span_coefficients(cs[:, None])

        def fun(u):
            (z,), (dz,) = spline.evaluate_spans(span_coeffs, u, (0, 1))
            return z - tg, dz
    else:

        def fun(u):
            b0, b1 = basis_derivatives(ks, degree, u, 1)
            return b0 @ cs - tg, b1 @ cs

    u0 = jnp.clip((tg - cs[0]) / (cs[-1] - cs[0]), 0.0, 1.0)
    return bracketed_newton(fun, u0, iterations)


def _monotone_root(coeffs, knots, degree, target, root=None):
    """u in [0, 1] with Σ N_i(u) c_i = target for increasing c (clipped at the ends).

    Safeguarded Newton (`_bracketed_root`, or its result ``root`` if given), then one Newton
    step from the gradient-stopped root for the implicit-function derivative."""
    u = _bracketed_root(coeffs, knots, degree, target) if root is None else root
    inside = _inside(coeffs, target)
    d = basis(knots, degree, u, 1) @ coeffs
    step = (basis(knots, degree, u) @ coeffs - target) / jnp.where(inside & (d > 0), d, 1.0)
    return jnp.where(inside, u - step, u)


def _roots(c, d, knots, degree: int):
    """`_bracketed_root` of every iso-v curve ``c`` ``(n_q, n, 3)``'s z at the draught ``d``,
    in one loop."""
    return jax.vmap(lambda a: _bracketed_root(a[:, 2], knots, degree, d))(c)


def _span_rule(knots: Array, degree: int, n: int):
    """Gauss–Legendre nodes, ``n`` per knot span of a clamped vector (empty spans get
    zero weight), as arrays so that traced knots work."""
    g, w = np.polynomial.legendre.leggauss(n)
    n_ctrl = knots.shape[0] - degree - 1
    a, b = knots[degree:n_ctrl, None], knots[degree + 1 : n_ctrl + 1, None]
    return (0.5 * (b - a) * g + 0.5 * (a + b)).ravel(), (0.5 * (b - a) * w).ravel()


def hydrostatics(
    surface_or_hull, draught: Float[ArrayLike, ""] | None = None, *, n_v: int = N_V, n_u: int = N_U
) -> Hydrostatics:
    """Hydrostatics of the surface below the waterplane z = ``draught``.

    The surface is the starboard side (y ≥ 0) of a hull symmetric about y = 0, with u
    running up each iso-v curve (z increasing from the keel, y = 0 at u = 0) and v
    aft to fore; the waterline runs from v = 0 to v = 1 and a transom, if any, lies
    in the plane of the v = 0 curve. With a `Hull`, ``draught`` defaults to its design
    draught.

    **Method.** Volume and its moments by the divergence theorem with fields
    ``(0, y, 0)``, ``(0, x·y, 0)``, ``(0, z·y, 0)``: ``V/2 = ∬ y·(S_u × S_v)_y du dv``
    over the immersed part of the surface (the centreplane, waterplane and transom
    add nothing). On each iso-v curve the immersed part is ``0 ≤ u ≤ u*(v)`` with
    ``z(u*, v) = draught`` found by a safeguarded Newton root find (implicit-function
    derivatives), so the waterplane cut is exact, not a staircase. In u, Gauss–
    Legendre with ``n_u`` nodes on each knot span truncated at u* (exact for the
    polynomial integrands when ``n_u ≥ (3·degree_u + degree_v)/2``); in v, ``n_v``
    nodes per knot span of the smooth but non-polynomial integrals. Waterplane
    moments integrate along the cut curve, ``AWP/2 = ∫ y dx``. The midship section is
    the iso-v curve whose keel point is at x = x_aft + lwl/2 (exact when iso-v curves
    are planar, as for lofted stations). Accuracy: on the biquadratic Wigley patch, a box
    barge and a V prism every field matches its closed form to ≤ 1e-10 relative
    (tests/test_hydrostatics.py). On a lofted hull the cut u*(v) crosses u-knots inside
    v spans, so convergence in ``n_v`` is algebraic: on the sailing-ship preset, against
    ``n_v=64, n_u=16``, the largest relative error of any field is 2.3e-5 (BMl) with
    ``n_v=12``, 8e-8 with the default ``n_v=24`` and 1.1e-8 with ``n_v=32``; on the
    patrol boat 9e-8 already with ``n_v=12``.

    **Derivatives.** With a `Hull` (its u knots static) the immersed and waterplane
    integrals of each iso-v curve carry their explicit Jacobian (`_iso_v`), the exact
    derivative of the same quadrature, so a reverse-mode Jacobian of many fields costs one
    Jacobian evaluation rather than a reverse pass per field; a bare surface is
    differentiated by plain autodiff (tested equal to rounding).
    """
    surface, d, u_knots = surface_draught_and_knots(surface_or_hull, draught, "hydrostatics")
    from ._programs import run

    return run("hydrostatics", _surface_hydrostatics, surface, d, n_v, n_u, u_knots)


def warm_up(options, n_v: int = N_V, n_u: int = N_U) -> None:
    """Compile `hydrostatics` of a `Hull` designed with ``options`` (``n_v``, ``n_u`` as
    there) without a hull: its surface's shapes and u knots follow from the options.
    Inside `_programs.enabled`, the exported program that `hydrostatics` will call."""
    from ._loft import loft_degree
    from ._params import DesignOptions

    if not isinstance(options, DesignOptions):
        raise TypeError(f"options must be a DesignOptions, got {type(options).__name__}")
    n_cu, n_cv, pu = options.n_ctrl, options.n_stations, options.fit_degree
    pv = loft_degree(options.loft_degree, n_cv)
    surface = BSplineSurface(
        control_points=jnp.zeros((n_cu, n_cv, 3)), knots_u=jnp.asarray(clamped_uniform_knots(n_cu, pu)),
        knots_v=jnp.asarray(clamped_uniform_knots(n_cv, pv)), degree_u=pu, degree_v=pv,
    )
    from ._programs import prepare

    args = (surface, jnp.zeros(()), n_v, n_u, _fit_u_knots(surface))
    if not prepare("hydrostatics", _surface_hydrostatics, *args):
        _surface_hydrostatics.lower(*args).compile()


def _fit_u_knots(surface: BSplineSurface) -> tuple[float, ...] | None:
    """A `Hull`'s u knots, which are the station fit's clamped uniform knots by
    construction, as a static tuple: the u basis then has constant knot reciprocals and
    the integrals their explicit Jacobian (`_iso_v_static`). Concrete knots are checked;
    if they differ, ``None`` (traced knots)."""
    k = clamped_uniform_knots(surface.control_points.shape[0], surface.degree_u)
    concrete = not isinstance(surface.knots_u, jax.core.Tracer)
    if concrete and not np.array_equal(np.asarray(surface.knots_u), k):
        return None
    return tuple(k.tolist())


def surface_and_draught(surface_or_hull, draught, func: str):
    """``(surface, draught)`` of a `Hull` (draught defaulting to its design draught) or of a
    bare `BSplineSurface` (draught required)."""
    from ._hull import Hull

    if isinstance(surface_or_hull, Hull):
        return surface_or_hull.surface, surface_or_hull.params.draught if draught is None else draught
    if isinstance(surface_or_hull, BSplineSurface):
        if draught is None:
            raise ValueError(f"draught is required when {func}() is given a bare BSplineSurface")
        return surface_or_hull, draught
    raise TypeError(f"expected a Hull or a BSplineSurface, got {type(surface_or_hull).__name__}")


def surface_draught_and_knots(surface_or_hull, draught, func: str):
    """`surface_and_draught` (``func`` names the caller in its errors) with the draught as a
    float array, and the u knots to compile for: a `Hull`'s static fit knots
    (`_fit_u_knots`), ``None`` for a bare surface. Returns ``(surface, draught, u_knots)``."""
    surface, draught = surface_and_draught(surface_or_hull, draught, func)
    u_knots = _fit_u_knots(surface) if surface is not surface_or_hull else None
    return surface, jnp.asarray(draught, dtype=float), u_knots


def _integrands(pt, p_u, p_v):
    """The immersed-surface integrands ``f = (y·N_y, x·y·N_y, z·y·N_y, |N|)`` at points with
    coordinates ``pt = (x, y, z)`` and tangents ``p_u``, ``p_v`` (each a triple of arrays of
    one shape; ``N = S_u × S_v``), and their nonzero partial derivatives: ``{(o, a, k):
    ∂f_o/∂a_k}`` for ``a`` in ``"puv"`` (``pt``, ``p_u``, ``p_v``)."""
    (x, y, z), (ux, uy, uz), (vx, vy, vz) = pt, p_u, p_v
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    size = jnp.sqrt(nx**2 + ny**2 + nz**2 + 1e-300)
    ydn = y * ny
    ex, ey, ez = nx / size, ny / size, nz / size
    d = {(0, "p", 1): ny, (1, "p", 0): ydn, (1, "p", 1): x * ny, (2, "p", 1): z * ny, (2, "p", 2): ydn}
    for o, m in enumerate((y, x * y, z * y)):  # ∂N_y/∂S_u = (−v_z, 0, v_x), ∂N_y/∂S_v = (u_z, 0, −u_x)
        d |= {(o, "u", 0): -m * vz, (o, "u", 2): m * vx, (o, "v", 0): m * uz, (o, "v", 2): -m * ux}
    # ∂|N|/∂S_u = S_v × N/|N|, ∂|N|/∂S_v = N/|N| × S_u
    d |= {(3, "u", 0): vy * ez - vz * ey, (3, "u", 1): vz * ex - vx * ez, (3, "u", 2): vx * ey - vy * ex}
    d |= {(3, "v", 0): ey * uz - ez * uy, (3, "v", 1): ez * ux - ex * uz, (3, "v", 2): ex * uy - ey * ux}
    return [ydn, x * ydn, z * ydn, size], d


def _immersed(pt, p_u, p_v, w):
    """``Σ w·f`` of `_integrands`' four values (arrays with trailing axis 3), without their
    derivatives."""
    f, _ = _integrands(*(tuple(jnp.moveaxis(a, -1, 0)) for a in (pt, p_u, p_v)))
    return [jnp.sum(w * a) for a in f]


def _cut_point(c, cv, d, knots, degree: int, n_deriv: int = 1, root=None):
    """Where the iso-v curve with control points ``c`` (v-derivatives ``cv``) crosses the
    waterplane: ``u*`` with ``z(u*) = d`` (`_monotone_root`, from ``root`` if given), the
    basis there (derivatives 0 … ``n_deriv``), ``S``, ``S_u``, ``S_v`` and whether u* is an
    inner root with ``z_u > 0``."""
    us = _monotone_root(c[:, 2], knots, degree, d, root)
    b = basis_derivatives(knots, degree, us, n_deriv)
    p, p_u, p_v = b[0] @ c, b[1] @ c, b[0] @ cv
    return us, b, p, p_u, p_v, _inside(c[:, 2], d) & (p_u[2] > 0)


def _cut_tangent(p_u, p_v, inside):
    """The waterline's tangent ``dS/dv = S_u·du*/dv + S_v`` along the cut, with
    ``du*/dv = −z_v / z_u`` (zero where not ``inside``: u* clipped to an end)."""
    du = jnp.where(inside, -p_v[2] / jnp.where(inside, p_u[2], 1.0), 0.0)
    return p_u * du + p_v


def _waterline_integrands(p_w, p_u, p_v, inside):
    """Waterplane integrands ``(y, x·y, x²·y, y³/3)·dx/dv`` at the cut point ``p_w`` of an
    iso-v curve (`_cut_tangent`)."""
    x, y, dx = p_w[0], p_w[1], _cut_tangent(p_u, p_v, inside)[0]
    return jnp.stack([y * dx, x * y * dx, x**2 * y * dx, y**3 / 3 * dx])


def _span_points(c, n_spans: int, degree: int):
    """``(n_spans, p + 1, ...)``: the control points ``c[s], …, c[s + p]`` of the
    functions nonzero on each knot span of a clamped vector, by static slices."""
    return jnp.stack([c[s : s + degree + 1] for s in range(n_spans)])


def _combine(b, c_loc):
    """``Σ_j b[..., j]·c_loc[..., j, :, …]`` (``b`` ``(..., p + 1)``, ``c_loc`` ``(..., p + 1,
    *point)``), unrolled: the products of a few local basis functions with their control
    points, which XLA fuses into the consumer rather than running as a batched matrix
    product of tiny matrices."""
    k = c_loc.ndim - b.ndim
    return sum(b[(..., j) + (None,) * k] * c_loc[(..., j) + (slice(None),) * k] for j in range(b.shape[-1]))


class _URule(NamedTuple):
    """The u side of the quadrature: knots (NumPy or traced), degree, and ``n`` Gauss–
    Legendre nodes per knot span."""

    knots: Any
    degree: int
    n: int

    def nodes(self):
        return np.polynomial.legendre.leggauss(self.n)

    def spans(self):
        n = self.knots.shape[0] - self.degree - 1
        return self.knots[self.degree : n], self.knots[self.degree + 1 : n + 1]


def _iso_v(c, cv, root, d, rule: _URule, jacobian: bool = False):
    """Per iso-v curve (control points ``c``, their v-derivatives ``cv``, `_roots`' ``root``
    of its waterplane crossing): the immersed integrals in u of `_integrands` and the
    waterplane integrands (8 values); with ``jacobian``, also their derivatives with
    respect to ``c``, ``cv`` (``(8, 3, n)`` each) and ``d`` (``(8,)``), the exact
    derivative of the same quadrature.

    The immersed part is ``0 ≤ u ≤ u*`` with ``z(u*) = d`` (`_monotone_root`): Gauss–
    Legendre nodes on each knot span below the one u* lies in (fixed nodes, the same for
    every curve) and on that span truncated at u*. The derivative adds to the direct
    terms ``Σ w·(f_S·N_i + f_{S_u}·N_i′)`` those of u*: ``∂u*/∂c_{i,z} = −N_i(u*)/z_u``,
    ``∂u*/∂d = 1/z_u``, which move the nodes and weights of the span that u* cuts."""
    ku, pu, (ua, ub), (g, gw) = rule.knots, rule.degree, rule.spans(), rule.nodes()
    us, (b0, b1, b2), p_w, p_u, p_v, inside = _cut_point(c, cv, d, ku, pu, 2, root)
    wl = _waterline_integrands(p_w, p_u, p_v, inside)
    # the whole spans below u*: fixed nodes, and on each only its p + 1 basis functions
    n_spans, n_u = ua.shape[0], g.shape[0]
    u = (0.5 * (ua + ub))[:, None] + (0.5 * (ub - ua))[:, None] * g[None]  # (n_spans, n_u)
    w = jnp.where(ub <= us, 0.5 * (ub - ua), 0.0)[:, None] * gw[None]
    span = np.repeat(np.arange(pu, pu + n_spans), n_u)
    loc0, loc1 = (b.reshape(n_spans, n_u, -1) for b in span_basis(ku, pu, span, u.ravel()))
    c_loc, cv_loc = (_span_points(a, n_spans, pu) for a in (c, cv))
    pt, pu_, pv_ = (_combine(b, a[:, None]) for b, a in ((loc0, c_loc), (loc1, c_loc), (loc0, cv_loc)))
    # the span u* lies in (none when u* = 1), from its left end to u*
    cut = (ua <= us) & (us < ub)
    ua_cut = jnp.sum(jnp.where(cut, ua, 0.0))
    half = jnp.sum(jnp.where(cut, 0.5 * (us - ua), 0.0))
    u_cut, w_cut = ua_cut + half * (1 + g), half * gw
    if jacobian or not isinstance(ku, np.ndarray):
        n0, n1, n2 = basis_derivatives(ku, pu, u_cut, 2)
        p, p_s, q = n0 @ c, n1 @ c, n0 @ cv
    else:  # the forward on static knots: the cut span's own p + 1 polynomials
        tab, inv_h = span_polynomials(ku, pu).local_tables()
        sel = cut[:, None, None]
        t_cut, c_cut, cv_cut = (jnp.sum(jnp.where(sel, a, 0.0), 0) for a in (tab, c_loc, cv_loc))
        h_inv = jnp.sum(jnp.where(cut, inv_h, 0.0))
        x = half * (1 + g) * h_inv  # (n_u,): the cut nodes in the span's local coordinate
        powers = jnp.stack([x**m for m in range(pu + 1)], -1)
        slopes = jnp.stack([m * x ** (m - 1) * h_inv if m else jnp.zeros_like(x) for m in range(pu + 1)], -1)
        l0, l1 = powers @ t_cut.T, slopes @ t_cut.T  # (n_u, p + 1)
        p, p_s, q = (_combine(b, a[None]) for b, a in ((l0, c_cut), (l1, c_cut), (l0, cv_cut)))
    if not jacobian:
        values = [a + b for a, b in zip(_immersed(pt, pu_, pv_, w), _immersed(p, p_s, q, w_cut))]
        return jnp.concatenate([jnp.stack(values), wl])
    comps = [tuple(jnp.moveaxis(v, -1, 0)) for v in (pt, pu_, pv_, p, p_s, q)]
    f, df = _integrands(*comps[:3])
    f_cut, dg = _integrands(*comps[3:])
    values = jnp.concatenate([jnp.stack([jnp.sum(w * a) + w_cut @ b for a, b in zip(f, f_cut)]), wl])
    # ∂/∂u* of the quadrature: only the span that u* cuts moves (its nodes and weights)
    rate = {"p": p_s, "u": n2 @ c, "v": n1 @ cv}  # d/du of S, S_u, S_v
    f_s = [sum(v * rate[a][:, k] for (o_, a, k), v in dg.items() if o_ == o) for o in range(4)]
    quad_us = jnp.stack([0.5 * ((1 + g) * w_cut) @ a + 0.5 * gw @ b for a, b in zip(f_s, f_cut)])
    # the direct terms: each partial at the nodes against N_i (for S, S_v) or N_i′ (for S_u),
    # the whole spans' (constant) local functions placed among all n
    place = span_placement(np.arange(pu, pu + n_spans), pu, c.shape[0])  # (n_spans, p + 1, n)
    rows = {}
    for key, v in df.items():
        whole, cut_basis = (loc1, n1) if key[1] == "u" else (loc0, n0)
        rows[key] = jnp.einsum("sg,sgj,sji->i", w * v, whole, place) + (w_cut * dg[key]) @ cut_basis
    zero = jnp.zeros(c.shape[0])
    quad_c, quad_cv = (jnp.stack([jnp.stack([sum(rows.get((o, a, k), zero) for a in of) for k in range(3)])
                                  for o in range(4)]) for of in ("pu", "v"))
    # the waterplane integrands through the cut point and its tangents there
    h_p, h_u, h_v = jax.jacfwd(_waterline_integrands, (0, 1, 2))(p_w, p_u, p_v, inside)
    wl_us = h_p @ p_u + h_u @ (b2 @ c) + h_v @ (b1 @ cv)
    wl_c = h_p[..., None] * b0 + h_u[..., None] * b1
    wl_cv = h_v[..., None] * b0
    d_c = jnp.concatenate([quad_c, wl_c])
    d_cv = jnp.concatenate([quad_cv, wl_cv])
    d_us = jnp.concatenate([quad_us, wl_us])
    inv = jnp.where(inside, 1.0 / jnp.where(inside, p_u[2], 1.0), 0.0)  # ∂u*/∂d
    d_c = d_c.at[:, 2].add(-d_us[:, None] * (b0 * inv)[None])
    return values, d_c, d_cv, d_us * inv


CURVES_PER_CHUNK = 48
"""`hydrostatics` evaluates `_iso_v` on this many iso-v curves at a time (vectorised within a
chunk, a loop over chunks), so that the quadrature's intermediates, times any batch of
designs it is vmapped over, stay small enough for the cache."""


def _over_curves(fn, *args):
    """``jax.vmap(fn)(*args)`` over the leading axis, `CURVES_PER_CHUNK` curves at a time."""
    return jax.lax.map(lambda x: fn(*x), args, batch_size=CURVES_PER_CHUNK)


@functools.partial(jax.custom_jvp, nondiff_argnums=(3,))
def _iso_v_static(c, cv, d, key: tuple):
    """`_iso_v` over a batch of iso-v curves ``(n_q, n, 3)`` for the static u rule
    ``key = (knots, degree, n_u)``, differentiated by its explicit Jacobian: the tangent
    is one contraction with the per-curve Jacobians, so a reverse-mode Jacobian of many
    outputs costs one Jacobian evaluation, not a reverse pass each."""
    rule = _URule(np.asarray(key[0]), *key[1:])
    return _over_curves(lambda a, b, r: _iso_v(a, b, r, d, rule), c, cv, _roots(c, d, rule.knots, rule.degree))


@_iso_v_static.defjvp
def _iso_v_static_jvp(key, primals, tangents):
    rule = _URule(np.asarray(key[0]), *key[1:])
    c, cv, d = primals
    dc, dcv, dd = tangents
    roots = _roots(c, d, rule.knots, rule.degree)
    values, j_c, j_cv, j_d = _over_curves(lambda a, b, r: _iso_v(a, b, r, d, rule, jacobian=True), c, cv, roots)
    tangent = jnp.einsum("voki,vik->vo", j_c, dc) + jnp.einsum("voki,vik->vo", j_cv, dcv) + j_d * dd
    return values, tangent


@eqx.filter_jit
def _surface_hydrostatics(surface: BSplineSurface, d: Array, n_v: int, n_u: int, u_knots=None) -> Hydrostatics:
    cp = surface.control_points
    ku, kv, pu, pv = surface.knots_u, surface.knots_v, surface.degree_u, surface.degree_v
    if u_knots is not None:
        ku = np.asarray(u_knots)
    vq, vw = _span_rule(kv, pv, n_v)
    g, gw = np.polynomial.legendre.leggauss(n_u)
    n_cu = ku.shape[0] - pu - 1
    ua, ub = ku[pu:n_cu], ku[pu + 1 : n_cu + 1]

    def iso(v, dv=0):
        return jnp.einsum("j,ijk->ik", basis(kv, pv, v, dv), cp)  # (n_u, 3)

    def cut(v):
        """The waterline point ``S(u*(v), v)`` and its tangent along the cut (`_cut_point`,
        `_cut_tangent`)."""
        _, _, p, p_u, p_v, inside = _cut_point(iso(v), iso(v, 1), d, ku, pu)
        return p, _cut_tangent(p_u, p_v, inside)

    n_cv = kv.shape[0] - pv - 1
    span = np.repeat(np.arange(pv, n_cv), n_v)  # vq's knot spans, in order
    # per v span: its n_v nodes' p + 1 local functions against those control-point columns
    cp_loc = _span_points(jnp.swapaxes(cp, 0, 1), n_cv - pv, pv)  # (n_spans, p + 1, n_u, 3)
    loc = (b.reshape(n_cv - pv, n_v, pv + 1) for b in span_basis(kv, pv, span, vq))
    c_q, cv_q = (jnp.einsum("snj,sjik->snik", b, cp_loc).reshape(-1, cp.shape[0], 3) for b in loc)
    if u_knots is not None:  # static u knots: the explicit Jacobian
        acc = _iso_v_static(c_q, cv_q, d, (tuple(u_knots), pu, n_u))
    else:
        roots = _roots(c_q, d, ku, pu)
        acc = _over_curves(lambda a, b, r: _iso_v(a, b, r, d, _URule(ku, pu, n_u)), c_q, cv_q, roots)
    acc = acc * vw[:, None]
    vol, mx, mz, wet, a_w, m_w, i_w, it_w = jnp.sum(acc, axis=0)
    volume = 2 * vol
    lcb = mx / vol
    vcb = mz / vol
    awp = 2 * a_w
    lcf = m_w / a_w
    i_t = 2 * it_w
    i_l = 2 * i_w - awp * lcf**2
    vs = jnp.linspace(0.0, 1.0, 201)
    # the waterline sampled (gradient-stopped) only to find its widest point
    wl = jax.lax.stop_gradient(jax.vmap(lambda v: cut(v)[0])(vs))

    # waterline breadth: the largest cut half-breadth, refined by Newton on dy/dv = 0
    def refine(_, v):
        dy, h = jax.jvp(lambda v: cut(v)[1][1], (v,), (jnp.ones_like(v),))  # dy/dv, d²y/dv²
        vn = v - dy / jnp.where(h < 0, h, -1.0)
        return jnp.clip(jnp.where(h < 0, vn, v), 0.0, 1.0)

    # dy/dv = 0 at v_b, so v_b's own derivative adds nothing to bwl's (envelope theorem)
    v0 = jax.lax.stop_gradient(vs[jnp.argmax(wl[:, 1])])
    v_b = jax.lax.stop_gradient(jax.lax.fori_loop(0, 8, refine, v0))
    # the ends, the refined widest point and the widest sample, differentiably
    ends_and_widest = jax.vmap(lambda v: cut(v)[0])(jnp.stack([vs[0], vs[-1], v_b, v0]))
    x_aft, x_fore = ends_and_widest[0, 0], ends_and_widest[1, 0]
    lwl = x_fore - x_aft
    bwl = 2 * jnp.max(ends_and_widest[2:, 1])

    # midship section: iso-v curve with keel point at x_aft + lwl/2
    xm = x_aft + 0.5 * lwl
    v_m = _monotone_root(cp[0, :, 0], kv, pv, xm)
    c = iso(v_m)
    um = _monotone_root(c[:, 2], ku, pu, d)
    hi = jnp.clip(um, ua, ub)
    half = 0.5 * (hi - ua)
    u = (ua + half)[:, None] + half[:, None] * g[None]
    w = half[:, None] * gw[None]
    y_m = basis(ku, pu, u) @ c[:, 1]
    zu_m = basis(ku, pu, u, 1) @ c[:, 2]
    midship = 2 * jnp.sum(w * y_m * zu_m)

    return Hydrostatics(
        displacement=volume,
        lcb=lcb,
        vcb=vcb,
        awp=awp,
        lcf=lcf,
        bmt=i_t / volume,
        bml=i_l / volume,
        kmt=vcb + i_t / volume,
        kml=vcb + i_l / volume,
        wetted_area=2 * wet,
        lwl=lwl,
        bwl=bwl,
        midship_area=midship,
        cb=volume / (lwl * bwl * d),
        cp=volume / (midship * lwl),
        cm=midship / (bwl * d),
        cwp=awp / (lwl * bwl),
        draught=d,
    )
