"""B-spline kernels: basis functions, curves and tensor-product surfaces.

Notation follows Piegl & Tiller, *The NURBS Book* (2nd ed.): a degree-``p`` basis on a
knot vector ``U = (u_0, ..., u_{n+p})`` has ``n`` functions ``N_{i,p}``.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float


def _as_float(x) -> Array:
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(float)


def _safe_div(num: Array, den: Array) -> Array:
    """``num / den`` with the NURBS-Book convention ``0/0 = 0`` (repeated knots)."""
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0)


def find_span(knots: Float[Array, " m"], degree: int, t: Float[Array, "..."]) -> Array:
    """Knot span index of ``t`` (A2.1), by ``searchsorted`` and a clip.

    ``t`` equal to the last knot falls into the last non-empty span, as in A2.1.
    """
    n = knots.shape[0] - degree - 1
    # knot vectors are short: comparing with every knot beats a binary search on CPU
    span = jnp.searchsorted(knots, t, side="right", method="compare_all") - 1
    return jnp.clip(span, degree, n - 1)


def _reciprocal(num, den):
    """``num / den`` with ``0/0 = 0`` (repeated knots); in NumPy when ``den`` is static."""
    if isinstance(den, np.ndarray):
        ok = den != 0
        return np.where(ok, num / np.where(ok, den, 1.0), 0.0)
    return _safe_div(jnp.asarray(num, den.dtype), den)


def basis_derivatives(
    knots: Float[ArrayLike, " m"], degree: int, t: Float[ArrayLike, "..."], n_deriv: int
) -> list[Float[Array, "... n"]]:
    """``[N, N', …, N^(n_deriv)]``: all basis functions and derivatives at ``t`` (A2.3).

    One Cox–de Boor recursion (NURBS Book Eq. 2.5), vectorised over every function at
    once from the span found by A2.1; derivative ``k`` applies Eq. 2.9 ``k`` times to
    the degree ``p − k`` functions, so the lower degrees are shared. With NumPy
    ``knots`` (static), the reciprocal knot differences are constants.
    """
    return _basis_set(knots, degree, t, tuple(range(n_deriv + 1)))


def _basis_set(knots, degree: int, t, derivs: tuple[int, ...]) -> list[Array]:
    if not isinstance(degree, int) or degree < 0:
        raise ValueError(f"degree must be a non-negative int, got {degree!r}")
    if isinstance(knots, np.ndarray) and not isinstance(knots, jax.Array):
        k = tuple(float(x) for x in np.asarray(knots, dtype=float))
        return list(_static_basis_set(k, degree, derivs, jnp.asarray(t, dtype=float)))
    k = _as_float(knots)
    return _basis_recursion(k, degree, jnp.asarray(t, dtype=k.dtype), derivs)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _static_basis_set(knots: tuple, degree: int, derivs: tuple[int, ...], t) -> tuple[Array, ...]:
    """`_basis_recursion` on static knots, with the derivative in ``t`` given as the next
    basis derivative (Eq. 2.9) rather than traced through the recursion: a reverse pass
    (the fit's sweeps) then costs one product per basis value."""
    return tuple(_basis_recursion(np.asarray(knots), degree, t, derivs))


@_static_basis_set.defjvp
def _static_basis_set_jvp(knots, degree, derivs, primals, tangents):
    (t,), (dt,) = primals, tangents
    wanted = tuple(sorted(set(derivs) | {r + 1 for r in derivs}))
    value = dict(zip(wanted, _static_basis_set(knots, degree, wanted, t)))
    dt = jnp.asarray(dt)[..., None]
    return tuple(value[r] for r in derivs), tuple(value[r + 1] * dt for r in derivs)


def _basis_recursion(k, degree: int, t, derivs: tuple[int, ...]) -> list[Array]:
    m = k.shape[0]
    span = find_span(jnp.asarray(k), degree, t)
    big_n = (span[..., None] == jnp.arange(m - 1)).astype(t.dtype)  # degree 0, (..., m-1)
    tt = t[..., None]
    lower = [big_n]
    for d in range(1, degree + 1):
        left = (tt - k[: m - d - 1]) * _reciprocal(1.0, k[d : m - 1] - k[: m - d - 1])
        right = (k[d + 1 :] - tt) * _reciprocal(1.0, k[d + 1 :] - k[1 : m - d])
        big_n = left * big_n[..., :-1] + right * big_n[..., 1:]
        lower.append(big_n)
    out = []
    for r in derivs:
        if r > degree:
            out.append(jnp.zeros(t.shape + (m - degree - 1,), k.dtype))
            continue
        b = lower[degree - r]
        for d in range(degree - r + 1, degree + 1):
            a = _reciprocal(float(d), k[d : m - 1] - k[: m - d - 1])
            c = _reciprocal(float(d), k[d + 1 :] - k[1 : m - d])
            b = a * b[..., :-1] - c * b[..., 1:]
        out.append(b)
    return out


def basis(
    knots: Float[ArrayLike, " m"], degree: int, t: Float[ArrayLike, "..."], deriv: int = 0
) -> Float[Array, "... n"]:
    """All ``n`` basis functions ``N_{i,p}`` (or their ``deriv``-th derivatives) at ``t``.

    Cox–de Boor recursion (NURBS Book Eq. 2.5) vectorised over every function at once,
    started from the span found by A2.1; derivatives by Eq. 2.9 applied ``deriv`` times.
    ``degree`` and ``deriv`` are static Python ints, so the recursion unrolls. See
    `basis_derivatives` for several derivatives at once.
    """
    return _basis_set(knots, degree, t, (deriv,))[0]


class SpanPolynomials:
    """The basis of a static knot vector as one polynomial per knot span.

    On span ``[u_s, u_{s+1})`` of width ``h`` each ``N_{i,p}`` is a degree-``p``
    polynomial in the local coordinate ``w = (t − u_s)/h`` (NURBS Book §2.2); its
    coefficients are built once in NumPy by running the Cox–de Boor recursion
    (Eq. 2.5) on polynomials. A curve is then evaluated by a gather of its span's
    coefficients and Horner's rule in ``w``: no recursion on traced values and small
    intermediates, where the same curve is evaluated many times (the fit's
    projections). Equal to `basis` to rounding (tested). A trace-time constant, not
    a pytree: its arrays are NumPy.

    Attributes: ``table`` ``(n_spans, n, p + 1)``, the coefficient of ``w^k`` of
    ``N_i`` on each non-empty span; ``row_of_span``, the table row of each knot-span
    index (`find_span` never returns an empty span); ``left`` and ``inv_width`` of
    each span.
    """

    def __init__(self, knots, degree: int):
        k = np.asarray(knots, dtype=float)
        m = k.shape[0]
        n = m - degree - 1
        spans = [s for s in range(degree, n) if k[s + 1] > k[s]]
        table = np.zeros((len(spans), n, degree + 1))
        poly = np.polynomial.polynomial
        for j, s in enumerate(spans):
            h = k[s + 1] - k[s]
            funcs = {s: np.ones(1)}
            for d in range(1, degree + 1):
                new = {}
                for i in range(s - d, s + 1):
                    acc = np.zeros(1)
                    den = k[i + d] - k[i]
                    if i in funcs and den > 0:
                        acc = poly.polyadd(acc, poly.polymul([(k[s] - k[i]) / den, h / den], funcs[i]))
                    den = k[i + d + 1] - k[i + 1]
                    if i + 1 in funcs and den > 0:
                        lin = [(k[i + d + 1] - k[s]) / den, -h / den]
                        acc = poly.polyadd(acc, poly.polymul(lin, funcs[i + 1]))
                    new[i] = acc
                funcs = new
            for i, c in funcs.items():
                table[j, i, : c.shape[0]] = c
        self.table = table
        self.row_of_span = np.zeros(m - 1, dtype=np.int32)
        self.row_of_span[spans] = np.arange(len(spans), dtype=np.int32)
        self.left = k[spans]
        self.inv_width = 1.0 / (k[np.asarray(spans) + 1] - k[spans])
        self.knots = k
        self.degree = degree

    def _locate(self, t):
        row = jnp.asarray(self.row_of_span)[find_span(jnp.asarray(self.knots), self.degree, t)]
        inv_h = jnp.asarray(self.inv_width)[row]
        return row, (t - jnp.asarray(self.left)[row]) * inv_h, inv_h

    def curve(
        self, control_points: Float[Array, "n dim"], t: Float[ArrayLike, " k"], derivs=(0,)
    ) -> list[Float[Array, "k dim"]]:
        """``[C^(r)(t) for r in derivs]`` of ``C = Σ N_i P_i`` at 1-D ``t``.

        The control points are folded into each span's polynomial first; each point
        then gathers its span's ``(p + 1)·dim`` coefficients and runs Horner's rule on
        ``w`` (derivative ``r`` carries ``h^−r``)."""
        t = jnp.asarray(t, float)
        p = self.degree
        row, w, inv_h = self._locate(t)
        span_coeffs = jnp.einsum("sik,id->skd", self.table, control_points)
        coeffs = span_coeffs[row]  # (k, p + 1, dim)
        out = []
        for r in derivs:
            acc = jnp.zeros_like(coeffs[:, 0])
            for k in range(p, r - 1, -1):
                fall = float(np.prod(np.arange(k - r + 1, k + 1)))
                acc = acc * w[:, None] + fall * coeffs[:, k]
            out.append(acc * (inv_h**r)[:, None] if r else acc)
        return out


def clamped_uniform_knots(n_ctrl: int, degree: int) -> np.ndarray:
    """Clamped knot vector on [0, 1] with uniformly spaced interior knots."""
    if n_ctrl < degree + 1:
        raise ValueError(
            f"n_ctrl must be at least degree + 1 = {degree + 1}, got n_ctrl={n_ctrl}"
        )
    interior = np.linspace(0.0, 1.0, n_ctrl - degree + 1)[1:-1]
    return np.concatenate([np.zeros(degree + 1), interior, np.ones(degree + 1)])


def averaged_knots(params: Float[Array, " n"], degree: int) -> Float[Array, " m"]:
    """Clamped knots by averaging the parameters (NURBS Book Eq. 9.8), for interpolation."""
    n = params.shape[0]
    inner = [jnp.mean(params[j : j + degree]) for j in range(1, n - degree)]
    zeros = jnp.zeros(degree + 1, params.dtype)
    ones = jnp.ones(degree + 1, params.dtype)
    if inner:
        return jnp.concatenate([zeros, jnp.stack(inner), ones])
    return jnp.concatenate([zeros, ones])


class BSplineCurve(eqx.Module):
    """A non-rational B-spline curve ``C(t) = Σ N_{i,p}(t) P_i`` (NURBS Book Eq. 3.1)."""

    control_points: Float[Array, "n dim"] = eqx.field(converter=_as_float)
    knots: Float[Array, " m"] = eqx.field(converter=_as_float)
    degree: int = eqx.field(static=True)

    def __check_init__(self):
        n, m = self.control_points.shape[-2], self.knots.shape[-1]
        if m != n + self.degree + 1:
            raise ValueError(
                f"knots must have n_ctrl + degree + 1 = {n + self.degree + 1} entries, got {m}"
            )

    def evaluate(self, t: Float[ArrayLike, "..."], deriv: int = 0) -> Float[Array, "... dim"]:
        """Point (or ``deriv``-th derivative) at parameters ``t``."""
        return basis(self.knots, self.degree, t, deriv) @ self.control_points


class BSplineSurface(eqx.Module):
    """Tensor-product B-spline surface ``S(u, v) = Σ_i Σ_j N_i(u) M_j(v) P_ij``.

    **Arguments:**

    - `control_points`: shape ``(n_u, n_v, 3)`` in (x, y, z).
    - `knots_u`, `knots_v`: clamped knot vectors on [0, 1] of lengths
      ``n_u + degree_u + 1`` and ``n_v + degree_v + 1``.
    - `degree_u`, `degree_v`: static Python ints.

    For hulls, ``u`` runs along a station (keel to deck) and ``v`` along the length
    (aft to fore); the surface is the starboard side (y ≥ 0) of a symmetric hull.
    """

    control_points: Float[Array, "n_u n_v 3"] = eqx.field(converter=_as_float)
    knots_u: Float[Array, " mu"] = eqx.field(converter=_as_float)
    knots_v: Float[Array, " mv"] = eqx.field(converter=_as_float)
    degree_u: int = eqx.field(static=True)
    degree_v: int = eqx.field(static=True)

    def __check_init__(self):
        shape = self.control_points.shape
        if len(shape) != 3 or shape[-1] != 3:
            raise ValueError(f"control_points must have shape (n_u, n_v, 3), got {shape}")
        n_u, n_v = shape[0], shape[1]
        for name, knots, n, p in (
            ("knots_u", self.knots_u, n_u, self.degree_u),
            ("knots_v", self.knots_v, n_v, self.degree_v),
        ):
            if knots.shape[-1] != n + p + 1:
                raise ValueError(
                    f"{name} must have {n + p + 1} entries (n + degree + 1), got {knots.shape[-1]}"
                )

    def evaluate(
        self,
        u: Float[ArrayLike, "..."],
        v: Float[ArrayLike, "..."],
        du: int = 0,
        dv: int = 0,
    ) -> Float[Array, "... 3"]:
        """Point or partial derivative ``∂^(du+dv) S / ∂u^du ∂v^dv`` at broadcast ``(u, v)``."""
        u, v = jnp.broadcast_arrays(jnp.asarray(u, float), jnp.asarray(v, float))
        nu = basis(self.knots_u, self.degree_u, u, du)
        nv = basis(self.knots_v, self.degree_v, v, dv)
        return jnp.einsum("...i,...j,ijk->...k", nu, nv, self.control_points)

    def normal(self, u: Float[ArrayLike, "..."], v: Float[ArrayLike, "..."]) -> Float[Array, "... 3"]:
        """Unnormalised normal ``S_u × S_v``."""
        return jnp.cross(self.evaluate(u, v, du=1), self.evaluate(u, v, dv=1))


def _basis_numpy(knots, degree: int, t: np.ndarray, deriv: int) -> np.ndarray:
    """All basis functions (or a derivative) at ``t`` in NumPy: SciPy's `BSpline` with the
    identity as coefficients (one vector-valued spline, so one de Boor pass per point)."""
    from scipy.interpolate import BSpline as _SciPyBSpline

    k = np.asarray(knots, dtype=float)
    n = k.shape[0] - degree - 1
    return _SciPyBSpline(k, np.eye(n), degree, extrapolate=True)(t, nu=deriv)


def surface_points(
    surface: BSplineSurface, u: ArrayLike, v: ArrayLike, du: int = 0, dv: int = 0
) -> np.ndarray:
    """`BSplineSurface.evaluate` for eager NumPy use (exports, plots, offsets), evaluated
    by SciPy, so that a process writing files neither traces nor compiles JAX code for
    each new array shape. Not differentiable; equal to `evaluate` to rounding (tested)."""
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    nu = _basis_numpy(surface.knots_u, surface.degree_u, u.ravel(), du)
    nv = _basis_numpy(surface.knots_v, surface.degree_v, v.ravel(), dv)
    cp = np.asarray(surface.control_points)
    # contract v first, then u: a three-operand einsum would loop over n·i·j·k unoptimised
    along_v = np.einsum("nj,ijk->nik", nv, cp)
    return np.einsum("ni,nik->nk", nu, along_v).reshape(u.shape + (3,))


def curve_points(knots, degree: int, control_points: ArrayLike, t: ArrayLike, deriv: int = 0) -> np.ndarray:
    """A B-spline curve (or its ``deriv``-th derivative) at ``t``, eagerly in NumPy, for the
    same reason as `surface_points`."""
    t = np.asarray(t, float)
    b = _basis_numpy(knots, degree, t.ravel(), deriv)
    cp = np.asarray(control_points)
    return (b @ cp).reshape(t.shape + cp.shape[1:])
