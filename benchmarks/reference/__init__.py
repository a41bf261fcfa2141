"""An independent NumPy/SciPy reference implementation of the diffhull pipeline.

``reference_design(params, options)`` runs SAC → waterline → stations → fits → loft
with MINPACK (``scipy.optimize.fsolve``) for the two 2×2 systems, NumPy KKT solves for
the station fits and ``scipy.linalg.solve`` for the loft; no JAX inside. See
`benchmarks.reference.pipeline` for what is shared with diffhull on purpose.

``time_reference_design(params, options, repeat)`` is the timing helper for
``benchmarks/run.py``: the median wall time (``time.perf_counter``) of ``repeat`` calls.

Timing note: the reference's linear algebra is many tiny LAPACK/BLAS calls (21 KKT
systems of size 28 per sweep, one 21×21 loft solve). With OpenBLAS's default thread
pool these were about twice as slow on a shared 2-core machine as with
``OPENBLAS_NUM_THREADS=1`` (set before NumPy is imported); state which was used.
"""

from __future__ import annotations

import time

from .pipeline import (
    RefOptions as RefOptions,
    RefParams as RefParams,
    as_numpy as as_numpy,
    as_options as as_options,
    fair_sequential as fair_sequential,
    reference_design as reference_design,
)


def time_reference_design(
    params, options=None, repeat: int = 5, convert_each_call: bool = True
) -> float:
    """Median seconds of one `reference_design` call over ``repeat`` calls (after one
    warm-up call). With ``convert_each_call=False`` the parameters are converted to
    floats once, outside the timed calls (the conversion of a JAX pytree costs ~0.1 ms)."""
    import statistics

    opts = as_options(options)
    p = params if convert_each_call else as_numpy(params)
    reference_design(p, opts)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        reference_design(p, opts)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


__all__ = [
    "RefOptions",
    "RefParams",
    "as_numpy",
    "as_options",
    "fair_sequential",
    "reference_design",
    "time_reference_design",
]
