"""The fit's projection kernel, two ways, side by side: the full Cox–de Boor basis and
its derivatives (`basis_derivatives`, what the fit used before) against the span
polynomials (`SpanPolynomials.curve`, what it uses now), on the stations of a batch.

    python benchmarks/fit_kernels.py [--batch 100] [--preset sailing_ship]

Prints the warm time of ``projection_steps`` Newton steps for every sample of every
station of the batch, the whole fit stage, and the largest difference of the results.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
from _timing import best

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402
from diffhull import _fit  # noqa: E402
from diffhull._bspline import SpanPolynomials, basis_derivatives, clamped_uniform_knots  # noqa: E402
from diffhull._sac import solve_sac  # noqa: E402
from diffhull._stations import build_stations  # noqa: E402
from diffhull._waterline import solve_waterline  # noqa: E402


class _CoxDeBoor(SpanPolynomials):
    """The same kernel through the full basis: ``[N^(r)] @ P``."""

    def curve(self, control_points, t, derivs=(0,)):
        b = basis_derivatives(self.knots, self.degree, t, max(derivs))
        return [b[r] @ control_points for r in derivs]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--preset", default="sailing_ship")
    args = ap.parse_args()
    p, o = getattr(dh.presets, args.preset)(), dh.DesignOptions()
    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (args.batch,) + jnp.shape(x)), p)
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


if __name__ == "__main__":
    main()
