"""Sweeps: many designs in memory-bounded chunks, sharded across devices, failures masked."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jaxtyping import ArrayLike, Float

from ._design import design
from ._errors import STATUS
from ._hydrostatics import Hydrostatics, _FIELDS, hydrostatics as _hydrostatics
from ._params import PROFILE_FIELDS, SCALAR_FIELDS, DesignOptions, HullParameters


class SweepResult(eqx.Module):
    """Per-design results of `sweep`, as NumPy arrays with a leading design axis.

    Rows whose ``status`` is not 0 (`STATUS.successful`) are failed designs: their
    numbers are NaN. `to_dict` gives flat columns for ``pandas.DataFrame``.
    """

    status: np.ndarray
    max_fit_distance: np.ndarray
    hydrostatics: Hydrostatics | None
    objective: np.ndarray | None
    gradient: HullParameters | None

    def to_dict(self) -> dict[str, np.ndarray]:
        out = {"status": self.status, "max_fit_distance": self.max_fit_distance}
        if self.hydrostatics is not None:
            out.update({name: np.asarray(getattr(self.hydrostatics, name)) for name, _, _ in _FIELDS})
        if self.objective is not None:
            out["objective"] = self.objective
        if self.gradient is not None:
            for path, leaf in jax.tree_util.tree_flatten_with_path(self.gradient)[0]:
                leaf = np.asarray(leaf)
                name = "d_objective/d" + jax.tree_util.keystr(path).lstrip(".")
                if leaf.ndim == 1:
                    out[name] = leaf
                else:
                    for k in range(leaf.shape[1]):
                        out[f"{name}[{k}]"] = leaf[:, k]
        return out


def _batch_size(params_batch: HullParameters) -> int:
    sizes = {np.shape(getattr(params_batch, name))[:1] for name in SCALAR_FIELDS}
    if len(sizes) != 1 or sizes == {()}:
        raise ValueError(
            "params_batch must be a HullParameters whose every scalar field has the same "
            f"leading (design) axis; got leading shapes {sorted(sizes)}"
        )
    n = sizes.pop()[0]
    for name in PROFILE_FIELDS:
        for part in ("x", "value"):
            shape = np.shape(getattr(getattr(params_batch, name), part))
            if len(shape) != 2 or shape[0] != n:
                raise ValueError(f"params_batch.{name}.{part} must have shape ({n}, n_nodes), got {shape}")
    return n


def sweep(
    params_batch: HullParameters,
    options: DesignOptions | None = None,
    *,
    hydrostatics: bool = True,
    objective: Callable | None = None,
    gradient: bool = False,
    chunk_size: int | None = None,
    progress: bool = True,
    devices=None,
) -> SweepResult:
    """Design every member of a batch (leading axis of every leaf of ``params_batch``).

    - `hydrostatics`: also measure each surface (`diffhull.hydrostatics`).
    - `objective`: ``objective(hull, hydrostatics) -> scalar``, e.g. a resistance; with
      `gradient`, its gradient w.r.t. every float parameter too (reverse mode).
    - `chunk_size`: designs per step (memory bound; default 64 per device), rounded up
      to a multiple of the number of devices; the last chunk is padded, so there is one
      compilation.
    - `devices`: default ``jax.devices()``; each chunk is sharded over them along the
      design axis with `jax.sharding.NamedSharding`. On a CPU split into several devices
      (``--xla_force_host_platform_device_count``) XLA:CPU (jax 0.10.2) deadlocks when two
      devices run the design at once with more than about 16 default-size designs each
      (measured on 2 devices: 16 per device finish, 18 hang, even with
      ``--xla_cpu_multi_thread_eigen=false``); keep one CPU device (its thread pool spans the cores).
    - `progress`: a `tqdm` progress bar when there is more than one chunk.

    Failed designs do not stop the sweep: their ``status`` says why and their numbers are NaN.
    """
    if options is None:
        options = DesignOptions()
    if not isinstance(params_batch, HullParameters):
        raise TypeError(f"params_batch must be a HullParameters, got {type(params_batch).__name__}")
    if gradient and objective is None:
        raise ValueError("gradient=True needs an objective(hull, hydrostatics) to differentiate")
    n = _batch_size(params_batch)
    devices = list(jax.devices() if devices is None else devices)
    n_dev = len(devices)
    if chunk_size is None:
        chunk_size = 64 * n_dev
    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise ValueError(f"chunk_size={chunk_size!r}; allowed: int >= 1")
    chunk_size = -(-min(chunk_size, max(n, 1)) // n_dev) * n_dev
    sharding = NamedSharding(Mesh(np.array(devices), ("design",)), PartitionSpec("design"))
    run = _chunk_fn(options, hydrostatics, objective, gradient)

    host = jax.tree_util.tree_map(np.asarray, params_batch)
    starts = range(0, n, chunk_size)
    if progress and len(starts) > 1:
        from tqdm.auto import tqdm

        starts = tqdm(starts, unit="chunk", desc=f"diffhull sweep ({n} designs)")
    pieces = []
    for s in starts:
        idx = np.arange(s, s + chunk_size)
        idx = np.where(idx < n, idx, s)  # pad with the chunk's first design
        chunk = jax.device_put(jax.tree_util.tree_map(lambda x: x[idx], host), sharding)
        try:
            out = run(chunk)
        except eqx.EquinoxRuntimeError:
            # no successful design in the chunk to stand in for the failed ones: keep the
            # statuses (the objective's error is real if some design succeeded)
            base = _chunk_fn(options, False, None, False)(chunk)
            if np.any(np.asarray(base["status"]) == STATUS.successful):
                raise
            out = _all_failed(base, run, chunk)
        keep = min(chunk_size, n - s)
        pieces.append(jax.tree_util.tree_map(lambda x: np.asarray(x)[:keep], out))
    res = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *pieces)
    return SweepResult(
        status=res["status"],
        max_fit_distance=res["max_fit_distance"],
        hydrostatics=res.get("hydrostatics"),
        objective=res.get("objective"),
        gradient=res.get("gradient"),
    )


def _all_failed(base, run, chunk):
    """Outputs of ``run`` for a chunk whose designs all failed: NaN, with their statuses."""
    shapes = eqx.filter_eval_shape(run, chunk)
    out = jax.tree_util.tree_map(
        lambda s: np.full(s.shape, np.nan) if jnp.issubdtype(s.dtype, jnp.floating) else np.zeros(s.shape, s.dtype),
        shapes,
    )
    out["status"] = np.asarray(base["status"])
    return out


@functools.lru_cache(maxsize=32)
def _chunk_fn(options, with_hydro, objective, with_grad):
    """The jitted per-chunk function (cached: repeated sweeps do not retrace).

    The hydrostatics, the objective and its gradient are evaluated on a *sanitised* chunk,
    whose failed rows are replaced by the chunk's first successful design, so that a
    failed design's NaN or nonsense surface cannot trip an objective's own checks
    (`eqx.error_if`); their results are then masked with NaN."""

    def run(ps):
        hulls = jax.vmap(lambda p: design(p, options, throw=False))(ps)
        ok = hulls.status == STATUS.successful
        first = jnp.argmax(ok)

        def rows_ok(a):  # ok, broadcast along a's trailing axes
            return ok.reshape(ok.shape + (1,) * (a.ndim - 1))

        def safe(tree):
            return jax.tree_util.tree_map(lambda a: jnp.where(rows_ok(a), a, a[first]), tree)

        out = {"status": hulls.status, "max_fit_distance": hulls.max_fit_distance}
        good = safe(hulls)
        if with_hydro or (objective is not None and not with_grad):
            hydro = jax.vmap(_hydrostatics)(good)
            if with_hydro:
                out["hydrostatics"] = hydro
        if objective is not None:
            if with_grad:
                def f(q):
                    h = design(q, options, throw=False)
                    return objective(h, _hydrostatics(h))

                out["objective"], out["gradient"] = jax.vmap(jax.value_and_grad(f))(safe(ps))
            else:
                out["objective"] = jax.vmap(objective)(good, hydro)

        def nan(x):
            if not jnp.issubdtype(x.dtype, jnp.floating):
                return x
            return jnp.where(rows_ok(x), x, jnp.nan)

        return {k: (v if k == "status" else jax.tree_util.tree_map(nan, v)) for k, v in out.items()}

    return eqx.filter_jit(run)


def batch(base: HullParameters, **columns: Float[ArrayLike, " n"]) -> HullParameters:
    """A batch of designs for `sweep` (or `jax.vmap` of `design`): every field of ``base``
    repeated along a new leading axis, and the scalar fields named in ``columns`` one value
    per design. ``dh.batch(p, lcb=[9.44, 9.5], x_max=[9.0, 9.1])`` is two designs; every
    column is 1-D, all of one length n ≥ 1."""
    if not isinstance(base, HullParameters):
        raise TypeError(f"base must be a HullParameters, got {type(base).__name__}")
    if not columns:
        raise ValueError("batch() needs at least one column, e.g. batch(base, lcb=[9.44, 9.5])")
    values = {}
    for name, column in columns.items():
        if name not in SCALAR_FIELDS:
            raise ValueError(f"column {name!r} is not a scalar field of HullParameters; allowed: {', '.join(SCALAR_FIELDS)}")
        values[name] = jnp.asarray(column, dtype=float)
        if values[name].ndim != 1 or values[name].shape[0] < 1:
            raise ValueError(f"column {name!r} has shape {values[name].shape}; allowed: 1-D with at least one value")
    lengths = {name: v.shape[0] for name, v in values.items()}
    n = next(iter(lengths.values()))
    if any(size != n for size in lengths.values()):
        raise ValueError(f"columns of different lengths: {lengths}; allowed: all of one length")
    tiled = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(jnp.asarray(x), (n,) + jnp.shape(x)), base)
    return dataclasses.replace(tiled, **values)


def design_of_experiments(
    base: HullParameters,
    ranges: dict[str, tuple[float, float]],
    n: int,
    *,
    method: str = "sobol",
    seed: int = 0,
) -> HullParameters:
    """A batch of ``n`` designs around ``base``: each named scalar field drawn over its
    ``(low, high)`` range by a scrambled Sobol sequence (``method="sobol"``) or a Latin
    hypercube (``"lhs"``) from `scipy.stats.qmc`; the other fields are ``base``'s."""
    from scipy.stats import qmc

    for name, rng in ranges.items():
        if name not in SCALAR_FIELDS:
            raise ValueError(f"ranges key {name!r} is not a scalar field of HullParameters; allowed: {', '.join(SCALAR_FIELDS)}")
        lo, hi = rng
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"ranges[{name!r}] = {rng!r}; allowed: finite (low, high) with low < high")
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"n={n!r}; allowed: int >= 1")
    names = list(ranges)
    if method == "sobol":
        unit = qmc.Sobol(len(names), scramble=True, seed=seed).random(n)
    elif method == "lhs":
        unit = qmc.LatinHypercube(len(names), seed=seed).random(n)
    else:
        raise ValueError(f"method={method!r}; allowed: 'sobol', 'lhs'")
    lows = np.array([ranges[k][0] for k in names])
    highs = np.array([ranges[k][1] for k in names])
    values = qmc.scale(unit, lows, highs)
    return batch(base, **{k: values[:, i] for i, k in enumerate(names)})
