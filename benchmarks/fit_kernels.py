"""The fit's kernels, each two ways, side by side on the stations of a batch.

    python benchmarks/fit_kernels.py [--batch 100] [--preset sailing_ship]

1. Projection: the full Cox–de Boor basis and its derivatives (`_basis_recursion`,
   what the fit used before) against the span polynomials
   (`SpanPolynomials.curve_components`, what it uses now): warm time of ``projection_steps`` Newton steps for every sample,
   and of the whole fit stage.
2. Least squares and the basis's derivative in t: QR of the interior basis with the
   derivative traced through the Cox–de Boor recursion (first) and the Gram matrix with a
   Cholesky solve and the basis's custom JVP, differentiated by AD through the
   factorisation (second) or through its optimality conditions (`_fit._lsq`, now): warm
   time of the fit stage and of the gradient of its control points (a sum of squares)
   w.r.t. the samples.

Each prints the largest difference of the results.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from _timing import best, copies

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402
from diffhull import _fit  # noqa: E402
from diffhull import _bspline  # noqa: E402
from diffhull._bspline import SpanPolynomials, basis, clamped_uniform_knots  # noqa: E402
from diffhull._sac import solve_sac  # noqa: E402
from diffhull._stations import build_stations  # noqa: E402
from diffhull._waterline import solve_waterline  # noqa: E402


class _CoxDeBoor(SpanPolynomials):
    """The same kernel through the full basis from the Cox–de Boor recursion: ``[N^(r)] @ P``."""

    def curve_components(self, control_points, t, derivs=(0,)):
        b = _bspline._basis_recursion(np.asarray(self.knots), self.degree, jnp.asarray(t, float),
                                      tuple(range(max(derivs) + 1)))
        return [[b[r] @ control_points[:, d] for d in range(control_points.shape[-1])] for r in derivs]


def _qr_lsq(t, points, d0, d1, spline):
    """The fit's least squares before: one QR of the interior basis B eliminates the
    interior points, then α, γ from the 2-column problem on B's orthogonal complement."""
    a = basis(spline.knots, spline.degree, t)
    n_ctrl = a.shape[-1]
    q0, qn = points[0], points[-1]
    rhs = points - (a[:, :2].sum(-1, keepdims=True) * q0) - (a[:, -2:].sum(-1, keepdims=True) * qn)
    q, r = jnp.linalg.qr(a[:, 2 : n_ctrl - 2])

    def perp(v):
        return v - q @ (q.T @ v)

    col_a, col_g = a[:, 1], -a[:, -2]
    m = jnp.stack([(perp(col_a)[:, None] * d0).reshape(-1), (perp(col_g)[:, None] * d1).reshape(-1)], -1)
    qm, rm = jnp.linalg.qr(m)
    alpha, gamma = jax.scipy.linalg.solve_triangular(rm, qm.T @ perp(rhs).reshape(-1))
    rest = rhs - alpha * col_a[:, None] * d0 - gamma * col_g[:, None] * d1
    interior = jax.scipy.linalg.solve_triangular(r, q.T @ rest)
    return jnp.concatenate([q0[None], (q0 + alpha * d0)[None], interior, (qn - gamma * d1)[None], qn[None]], 0)


def _ad_lsq(t, points, d0, d1, spline):
    """The fit's least squares differentiated by AD through its Cholesky factorisation
    (before `_fit._lsq` had its own JVP)."""
    return _fit._lsq_solve(basis(spline.knots, spline.degree, t), points, d0, d1)[0]


def _traced_basis_set(knots, degree, t, derivs):
    """`_bspline._basis_set` without the custom JVP: AD through the recursion."""
    return _bspline._basis_recursion(np.asarray(knots, float), degree, jnp.asarray(t, float), derivs)


def compare_lsq(st, o, span, repeat=3):
    args = (st.points, st.tangent_keel, st.tangent_deck, st.straight)

    def make_fit():  # a new function per variant: jit's trace cache is keyed on the function
        return lambda q, a, b, s: jax.vmap(jax.vmap(lambda *x: _fit.fit_station(*x, span, o)[0]))(q, a, b, s)

    variants = {"QR, traced derivative": (_qr_lsq, _traced_basis_set),
                "Cholesky, AD through it": (_ad_lsq, _bspline._basis_set),
                "Cholesky, its own JVP": (_fit._constrained_lsq, _bspline._basis_set)}  # fmt: skip
    saved = _fit._constrained_lsq, _bspline._basis_set
    compiled = {}
    try:
        for name, (lsq, basis_set) in variants.items():
            _fit._constrained_lsq, _bspline._basis_set = lsq, basis_set  # read at trace time
            fit = make_fit()
            fwd = jax.jit(fit).lower(*args).compile()
            grad = jax.jit(jax.grad(lambda q: jnp.sum(fit(q, *args[1:]) ** 2))).lower(args[0]).compile()
            compiled[name] = (fwd, grad)
    finally:
        _fit._constrained_lsq, _bspline._basis_set = saved
    times = {name: [] for name in compiled}
    for _ in range(repeat):  # interleaved, so that a slow spell of the machine hits both
        for name, (fwd, grad) in compiled.items():
            times[name].append((best(lambda: fwd(*args), 1), best(lambda: grad(args[0]), 1)))
    rows = {}
    for name, (fwd, grad) in compiled.items():
        tf, tg = np.min(times[name], axis=0)
        rows[name] = (fwd(*args), grad(args[0]), tf, tg)
        print(f"{name:22s} fit stage {tf * 1e3:8.1f} ms   gradient {tg * 1e3:8.1f} ms   ({tg / tf:.1f}× the fit)")
    *before, (name_b, (cb, gb, fb, gtb)) = rows.items()
    for name_a, (ca, ga, fa, gta) in before:
        print(f"{name_a} ÷ {name_b}: fit stage {fa / fb:.2f}×, gradient {gta / gtb:.2f}×; "
              f"max |Δ control point| {float(jnp.max(jnp.abs(ca - cb))):.1e} m, "
              f"max |Δ gradient| / max |gradient| {float(jnp.max(jnp.abs(ga - gb)) / jnp.max(jnp.abs(ga))):.1e}")  # fmt: skip


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--preset", default="sailing_ship")
    args = ap.parse_args()
    p, o = getattr(dh.presets, args.preset)(), dh.DesignOptions()
    batch = copies(p, args.batch)
    sac = jax.vmap(lambda q: solve_sac(q, o))(batch)
    wl = jax.vmap(lambda q: solve_waterline(q, o))(batch)
    st = jax.vmap(lambda q, s, w: build_stations(q, s, w, o))(batch, sac, wl)
    knots = clamped_uniform_knots(o.n_ctrl, o.fit_degree)
    pts = st.points.reshape(-1, *st.points.shape[2:])
    d0, d1 = st.tangent_keel.reshape(-1, 2), st.tangent_deck.reshape(-1, 2)
    t0 = jax.vmap(_fit.centripetal)(pts)
    span = SpanPolynomials(knots, o.fit_degree)
    ctrl = jax.jit(jax.vmap(lambda t, q, a, b: _fit._constrained_lsq(t, q, a, b, span)))(t0, pts, d0, d1)
    out = {}
    for name, spline in (("Cox–de Boor basis", _CoxDeBoor(knots, o.fit_degree)), ("span polynomials", span)):
        proj = jax.jit(jax.vmap(lambda t, q, c: _fit._project(t, q, c, spline, o.projection_steps)))
        fit = jax.jit(
            jax.vmap(
                jax.vmap(lambda q, a, b, s: _fit.fit_station(q, a, b, s, spline, o)[0])
            )
        )
        args_fit = (st.points, st.tangent_keel, st.tangent_deck, st.straight)
        out[name] = (proj(t0, pts, ctrl), fit(*args_fit))
        tp = best(lambda: proj(t0, pts, ctrl))
        tf = best(lambda: fit(*args_fit), repeat=3)
        print(f"{name:18s} projection {tp * 1e3:8.1f} ms   fit stage {tf * 1e3:8.1f} ms"
              f"   ({args.batch} hulls, {pts.shape[0]} stations)")  # fmt: skip
        out[name] += (tp, tf)
    (a, fa, pa, sa), (b, fb, pb, sb) = out.values()
    print(f"ratio Cox–de Boor ÷ span polynomials: projection {pa / pb:.2f}×, fit stage {sa / sb:.2f}×")
    print(f"max |Δt| {float(jnp.max(jnp.abs(a - b))):.1e}, max |Δ control point| "
          f"{float(jnp.max(jnp.abs(fa - fb))):.1e} m")  # fmt: skip
    print("least squares and basis derivative:")
    compare_lsq(st, o, span)


if __name__ == "__main__":
    main()
