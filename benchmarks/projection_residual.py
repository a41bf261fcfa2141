"""How far each sweep's projections are from exact foot points, on both presets.

    python benchmarks/projection_residual.py

After every sweep's ``projection_steps`` Newton steps, the size of the next Newton step
``|f / f'|`` on ``f = (C(t) − Q)·C'(t)`` (Eq. 20), the largest over the interior samples of
all stations (straight stations, which keep chord-length parameters, excluded). The fit
differentiates its foot points implicitly (at f = 0), which is exact where these are at
rounding level.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402
from diffhull import _fit  # noqa: E402
from diffhull._bspline import SpanPolynomials, clamped_uniform_knots  # noqa: E402


def residuals(stations, o: dh.DesignOptions) -> np.ndarray:
    sp = SpanPolynomials(clamped_uniform_knots(o.n_ctrl, o.fit_degree), o.fit_degree)

    def one(q, d0, d1, straight):
        t_chord = _fit.centripetal(q, exponent=1.0)
        t = jnp.where(straight, t_chord, _fit.centripetal(q))
        out = []
        for k in range(o.fit_iterations + 1):  # the sweeps, then the final projection
            ctrl = _fit._constrained_lsq(t, q, d0, d1, sp)
            t = _fit._project(t, q, ctrl, sp, o.projection_steps)
            f, df = _fit._orthogonality(t, q, ctrl, sp)
            out.append(jnp.where(straight, 0.0, jnp.max(jnp.abs(f / df)[1:-1])))
            t = jnp.where(straight, t_chord, t)
        return jnp.stack(out)

    return np.asarray(jax.jit(jax.vmap(one))(stations.points, stations.tangent_keel,
                                             stations.tangent_deck, stations.straight)).max(0)


def main():
    o = dh.DesignOptions()
    for name in ("patrol_boat", "sailing_ship"):
        r = residuals(dh.design(getattr(dh.presets, name)(), o).stations, o)
        print(f"{name}: next Newton step after sweep 1: {r[0]:.1e}, sweep 2: {r[1]:.1e}, "
              f"largest after that: {r[2:].max():.1e}")


if __name__ == "__main__":
    main()
