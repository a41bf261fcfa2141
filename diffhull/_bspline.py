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
    if isinstance(x, np.ndarray):  # put on the device as it is: no XLA program for the copy
        return jax.device_put(x if np.issubdtype(x.dtype, np.floating) else x.astype(float))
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

    Traced ``knots``: one Cox–de Boor recursion (NURBS Book Eq. 2.5), vectorised over
    every function at once from the span found by A2.1; derivative ``k`` applies Eq. 2.9
    ``k`` times to the degree ``p − k`` functions, so the lower degrees are shared. NumPy
    ``knots`` (static): the same functions from their span polynomials
    (`SpanPolynomials.basis`), with the derivative in ``t`` as the next basis derivative.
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


@functools.lru_cache(maxsize=64)
def _span_polynomials(knots: tuple, degree: int) -> SpanPolynomials:
    return SpanPolynomials(np.asarray(knots), degree)


def span_polynomials(knots: np.ndarray, degree: int) -> SpanPolynomials:
    """`SpanPolynomials` of a static knot vector, built once per vector and degree."""
    return _span_polynomials(tuple(float(x) for x in np.asarray(knots, dtype=float)), degree)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _static_basis_set(knots: tuple, degree: int, derivs: tuple[int, ...], t) -> tuple[Array, ...]:
    """The basis on static knots from its span polynomials (`SpanPolynomials.basis`),
    with the derivative in ``t`` given as the next basis derivative (Eq. 2.9): a reverse
    pass (the fit's sweeps) then costs one product per basis value."""
    return tuple(_span_polynomials(knots, degree).basis(t, derivs))


@_static_basis_set.defjvp
def _static_basis_set_jvp(knots, degree, derivs, primals, tangents):
    (t,), (dt,) = primals, tangents
    spline = _span_polynomials(knots, degree)
    slopes = spline.basis_product(t, tuple(r + 1 for r in derivs))
    dt = jnp.asarray(dt)[..., None]
    return _static_basis_set(knots, degree, derivs, t), tuple(s * dt for s in slopes)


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
    started from the span found by A2.1; derivatives by Eq. 2.9 applied ``deriv`` times;
    span polynomials for NumPy (static) knots (`basis_derivatives`, which gives several
    derivatives at once). ``degree`` and ``deriv`` are static Python ints.
    """
    return _basis_set(knots, degree, t, (deriv,))[0]


def span_basis(
    knots: Float[Array, " m"], degree: int, span: np.ndarray, t: Float[Array, " k"]
) -> tuple[Float[Array, "k p1"], Float[Array, "k p1"]]:
    """The ``degree + 1`` basis functions nonzero on knot span ``span`` (static indices,
    one per point, ``knots[span] ≤ t ≤ knots[span + 1]``) and their first derivatives at
    ``t``: ``N_{s−p} … N_s`` by A2.2 on the span's own ``2p`` knots, the derivative by
    Eq. 2.9 from the degree ``p − 1`` functions. For points whose span is known (nodes of
    a per-span quadrature) this touches ``p + 1`` functions instead of all of them, so its
    derivatives with respect to traced knots stay small. An empty span gives zeros."""
    p = degree
    span = np.asarray(span)
    left = [t - knots[span + 1 - j] for j in range(p + 1)]  # left[j] = t − U_{s+1−j}
    right = [knots[span + j] - t for j in range(p + 1)]  # right[j] = U_{s+j} − t
    funcs, lower = [jnp.ones_like(t)], None
    for j in range(1, p + 1):
        lower, saved, new = funcs, jnp.zeros_like(t), []
        for r in range(j):
            temp = _safe_div(funcs[r], right[r + 1] + left[j - r])
            new.append(saved + right[r + 1] * temp)
            saved = left[j - r] * temp
        funcs = new + [saved]
    if p == 0:
        return funcs[0][:, None], jnp.zeros_like(t)[:, None]
    # N'_{i,p} = p·N_{i,p−1}/(U_{i+p} − U_i) − p·N_{i+1,p−1}/(U_{i+p+1} − U_{i+1}), i = s−p … s
    slopes = []
    for j in range(p + 1):
        i = span - p + j
        a = _safe_div(p * lower[j - 1], knots[i + p] - knots[i]) if j > 0 else 0.0
        b = _safe_div(p * lower[j], knots[i + p + 1] - knots[i + 1]) if j < p else 0.0
        slopes.append(a - b)
    return jnp.stack(funcs, -1), jnp.stack(slopes, -1)


def span_placement(span: np.ndarray, degree: int, n: int) -> np.ndarray:
    """``(k, p + 1, n)`` 0/1 map of `span_basis`'s local functions ``N_{s−p} … N_s`` of
    each point's span ``s`` to the ``n`` global ones (a dense contraction, whose
    transpose XLA runs faster than a scatter)."""
    local = np.asarray(span)[:, None] - degree + np.arange(degree + 1)
    return (local[..., None] == np.arange(n)).astype(float)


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

    def basis(self, t: Float[ArrayLike, "..."], derivs=(0,)) -> list[Float[Array, "... n"]]:
        """``[N^(r)(t) for r in derivs]``, all ``n`` functions at ``t`` of any shape: each
        point gathers its span's row of the table of ``N_i^(r)``'s coefficients in ``w``
        (built in NumPy, one table per derivative) and runs Horner's rule. Equal to the
        Cox–de Boor recursion (`_basis_recursion`) to rounding, with far fewer operations
        to trace and to run. One table per derivative, not one gather shared by all:
        XLA fuses each gather into its own polynomial instead of materialising it."""
        t = jnp.asarray(t, float)
        row, w, _ = self._locate(t)
        w = w[..., None]
        out = []
        for r in derivs:
            coeffs = jnp.asarray(self._derivative_table(r))[row]  # (..., n, p + 1 − r)
            acc = jnp.zeros_like(coeffs[..., 0] * w)
            for k in range(coeffs.shape[-1] - 1, -1, -1):
                acc = acc * w + coeffs[..., k]
            out.append(acc)
        return out

    def basis_product(self, t: Float[ArrayLike, "..."], derivs=(0,)) -> list[Float[Array, "... n"]]:
        """`basis` as one matrix product: the features ``[span(t) = s]·w^k`` (one-hot span
        times powers of ``w``) against the stacked tables. More work than `basis`'s gathers,
        but where XLA would fuse those gathers into a reduction (the basis's tangent in
        a reverse pass) it runs them element by element, some 5× slower than this."""
        t = jnp.asarray(t, float)
        row, w, _ = self._locate(t)
        n_spans, n, p1 = self.table.shape
        one_hot = row[..., None] == np.arange(n_spans)
        powers = jnp.stack([w**k for k in range(p1)], axis=-1)
        features = jnp.where(one_hot[..., None], powers[..., None, :], 0.0).reshape(t.shape + (n_spans * p1,))
        tables = []
        for r in derivs:
            table = self._derivative_table(r).transpose(0, 2, 1)  # (n_spans, ≤ p + 1, n)
            d = np.zeros((n_spans, p1, n))
            d[:, : table.shape[1]] = table
            tables.append(d.reshape(n_spans * p1, n))
        return list(jnp.split(features @ np.concatenate(tables, axis=1), len(derivs), axis=-1))

    def local_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """Per knot span ``s = p … n − 1``: the ``w^k`` coefficients ``(n − p, p + 1, p + 1)`` of
        its ``p + 1`` nonzero functions ``N_{s−p} … N_s`` in the span's ``w``, and ``1/h``
        (both zero on an empty span)."""
        p, n = self.degree, self.table.shape[1]
        tables, inv_h = np.zeros((n - p, p + 1, p + 1)), np.zeros(n - p)
        for s in range(p, n):
            if self.knots[s + 1] > self.knots[s]:
                row = self.row_of_span[s]
                tables[s - p], inv_h[s - p] = self.table[row, s - p : s + 1], self.inv_width[row]
        return tables, inv_h

    def _derivative_table(self, r: int) -> np.ndarray:
        """``(n_spans, n, max(p + 1 − r, 1))``: the ``w^k`` coefficients of ``N_i^(r)`` in t."""
        n_spans, n, p1 = self.table.shape
        d = np.zeros((n_spans, n, max(p1 - r, 1)))
        for k in range(r, p1):  # d^r/dw^r of w^k, times h^-r for t
            fall = float(np.prod(np.arange(k - r + 1, k + 1)))
            d[:, :, k - r] = fall * self.table[:, :, k] * self.inv_width[:, None] ** r
        return d

    def _horner(self, coeffs, w, inv_h, r):
        """Derivative ``r`` in t of the polynomials whose ``w^k`` coefficients are ``coeffs[..., k]``."""
        p = self.degree
        acc = jnp.zeros_like(coeffs[..., 0] * w)
        for k in range(p, r - 1, -1):  # none when r > p: zero
            fall = float(np.prod(np.arange(k - r + 1, k + 1)))
            acc = acc * w + fall * coeffs[..., k]
        return acc * inv_h**r if r else acc

    def curve(
        self, control_points: Float[Array, "n dim"], t: Float[ArrayLike, " k"], derivs=(0,)
    ) -> list[Float[Array, "k dim"]]:
        """``[C^(r)(t) for r in derivs]`` of ``C = Σ N_i P_i`` at 1-D ``t``
        (`curve_components`, stacked along the last axis)."""
        return [jnp.stack(c, axis=-1) for c in self.curve_components(control_points, t, derivs)]

    def curve_components(
        self, control_points: Float[Array, "n dim"], t: Float[ArrayLike, "..."], derivs=(0,)
    ) -> list[list[Float[Array, "..."]]]:
        """``[[C_d^(r)(t) for d in range(dim)] for r in derivs]``: each coordinate of each
        derivative as its own array of ``t``'s shape.

        The control points are folded into each span's polynomial first; each point
        then gathers its span's ``p + 1`` coefficients per coordinate and runs Horner's
        rule on ``w`` (derivative ``r`` carries ``h^−r``). One array per coordinate
        rather than a trailing axis of length ``dim``: XLA's CPU code vectorises the
        sample axis then, some 3× faster for the fit's projections."""
        return self.evaluate_spans(self.span_coefficients(control_points), t, derivs)

    def span_coefficients(self, control_points: Float[Array, "n dim"]) -> Float[Array, "dim spans p1"]:
        """The control points folded into each span's polynomial: the ``w^k`` coefficients of
        each coordinate of ``C = Σ N_i P_i`` on each non-empty span."""
        return jnp.einsum("sik,id->dsk", self.table, control_points)

    def evaluate_spans(
        self, span_coeffs: Float[Array, "dim spans p1"], t: Float[ArrayLike, "..."], derivs=(0,)
    ) -> list[list[Float[Array, "..."]]]:
        """`curve_components` from `span_coefficients` computed once (e.g. outside a loop)."""
        t = jnp.asarray(t, float)
        row, w, inv_h = self._locate(t)
        coeffs = [span_coeffs[d][row] for d in range(span_coeffs.shape[0])]  # (..., p + 1) each
        return [[self._horner(c, w, inv_h, r) for c in coeffs] for r in derivs]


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
    each new array shape. A grid (``u`` of shape ``(a, 1)``, ``v`` of shape ``(1, b)``)
    evaluates each basis once per row and column. Not differentiable; equal to
    `evaluate` to rounding (tested)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    cp = np.asarray(surface.control_points)
    n_u, n_v, dim = cp.shape
    grid = u.ndim == 2 and v.ndim == 2 and u.shape[1] == 1 and v.shape[0] == 1
    if grid:  # u as a column, v as a row: each basis once per u and per v
        u_at, v_at = u[:, 0], v[0]
    else:
        u, v = np.broadcast_arrays(u, v)
        u_at, v_at = u.ravel(), v.ravel()
    nu = _basis_numpy(surface.knots_u, surface.degree_u, u_at, du)
    nv = _basis_numpy(surface.knots_v, surface.degree_v, v_at, dv)
    # contract v first (one matrix product), then u; np.einsum loops over these
    # contractions unoptimised, some 30× slower
    along_v = (nv @ cp.transpose(1, 0, 2).reshape(n_v, n_u * dim)).reshape(-1, n_u, dim)
    if grid:
        return np.tensordot(nu, along_v, axes=([1], [1]))
    return np.matmul(nu[:, None, :], along_v)[:, 0].reshape(u.shape + (3,))


def curve_points(knots, degree: int, control_points: ArrayLike, t: ArrayLike, deriv: int = 0) -> np.ndarray:
    """A B-spline curve (or its ``deriv``-th derivative) at ``t``, eagerly in NumPy, for the
    same reason as `surface_points`."""
    t = np.asarray(t, float)
    b = _basis_numpy(knots, degree, t.ravel(), deriv)
    cp = np.asarray(control_points)
    return (b @ cp).reshape(t.shape + cp.shape[1:])
