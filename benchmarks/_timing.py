"""Shared timing helper of the benchmark scripts."""

from __future__ import annotations

import time

import jax


def best(fn, repeat: int = 5) -> float:
    """Fastest of ``repeat`` warm calls of ``fn`` (results blocked on), seconds."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        out.append(time.perf_counter() - t)
    return min(out)
