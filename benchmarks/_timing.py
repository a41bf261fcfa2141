"""Shared helpers of the benchmark scripts: timing, batches and the hydrostatics fields
whose Jacobians they time."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp

FIELDS = ("displacement", "lcb", "awp", "lcf", "vcb", "kmt", "wetted_area", "cb", "cp", "cm")
"""Ten hydrostatics fields: the outputs of the forward and reverse-mode cases."""


def best(fn, repeat: int = 5) -> float:
    """Fastest of ``repeat`` warm calls of ``fn`` (results blocked on), seconds."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        out.append(time.perf_counter() - t)
    return min(out)


def copies(tree, n: int):
    """``n`` copies of the pytree ``tree`` stacked on a new leading axis (a batch for
    `jax.vmap`)."""
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), tree)
