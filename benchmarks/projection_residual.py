"""How far the fit's reported foot points are from exact ones, on both presets.

    python benchmarks/projection_residual.py

The fit reports each sample's foot point on its fitted curve: ``projection_steps`` Newton
steps on ``f = (C(t) − Q)·C'(t)`` (Eq. 20) from the anchored fit's parameter. Printed: the
size of the next Newton step ``|f / f'|``, the largest over the interior samples of all
stations (straight stations excluded: every sample lies on the curve). The distances are
differentiated as exact foot points (at f = 0), which they are where this is at rounding
level.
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


def main():
    o = dh.DesignOptions()
    sp = SpanPolynomials(clamped_uniform_knots(o.n_ctrl, o.fit_degree), o.fit_degree)
    for preset in ("patrol_boat", "sailing_ship"):
        hull = dh.design(getattr(dh.presets, preset)(), o)
        st, fits = hull.stations, hull.fits

        def next_step(t, q, ctrl):
            f, df = _fit._orthogonality(t, q, ctrl, sp)
            return jnp.abs(f / df)[1:-1]

        steps = jax.vmap(next_step)(fits.params, st.points, fits.control_points[..., 1:])
        curved = ~np.asarray(st.straight)
        print(f"{preset}: next Newton step of the reported foot points ≤ "
              f"{float(np.max(np.asarray(steps)[curved])):.1e} (parameter units)")  # fmt: skip


if __name__ == "__main__":
    main()
