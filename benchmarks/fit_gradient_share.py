"""Where the reverse-mode Jacobian of 10 hydrostatics fields spends its time: the design
(through the fit's implicit derivative) or the hydrostatics of the surface.

    python benchmarks/fit_gradient_share.py

Sailing ship, default options, warm jit, best of 5, in one process: design + hydrostatics
forward, the design's surface net forward, 10 reverse passes (VJPs, vmapped) of the
design's net (what a jacrev of 10 fields costs in the design), and the jacrev of the 10
fields w.r.t. all parameters.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from _timing import FIELDS, best

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import diffhull as dh  # noqa: E402
from diffhull._design import _design  # noqa: E402

jax.config.update("jax_enable_x64", True)


def _best(f, *a):
    """`best` of ``f(*a)`` jitted, after a first call that compiles it."""
    f = jax.jit(f)
    jax.block_until_ready(f(*a))
    return best(lambda: f(*a))


def main():
    p, o = dh.presets.sailing_ship(), dh.DesignOptions()

    def hyd(q):
        h = dh.hydrostatics(_design(q, o), q.draught)
        return jnp.stack([getattr(h, n) for n in FIELDS])

    def net(q):
        return _design(q, o).surface.control_points

    shape = net(p).shape
    cot = jnp.asarray(np.random.default_rng(0).standard_normal((len(FIELDS),) + shape))
    t_fwd = _best(hyd, p)
    t_net = _best(net, p)
    t_vjp = _best(lambda q: jax.vmap(jax.vjp(net, q)[1])(cot), p)
    t_rev = _best(jax.jacrev(hyd), p)
    print(f"design + hydrostatics forward {1e3 * t_fwd:.2f} ms; design alone {1e3 * t_net:.2f} ms; "
          f"10 VJPs of the design's net {1e3 * t_vjp:.1f} ms ({t_vjp / t_fwd:.1f}× the forward); "
          f"jacrev of 10 fields {1e3 * t_rev:.1f} ms ({t_rev / t_fwd:.1f}× the forward)")  # fmt: skip


if __name__ == "__main__":
    main()
