"""The design and hydrostatics programs, exported once and reused by later processes.

`run` calls a jitted function; inside `enabled(folder)` and on concrete inputs it first
looks in ``folder`` for that function's program serialised by `jax.export` for the same
static options, input shapes and dtypes, diffhull source, JAX version and platform.
Deserialising one costs a fraction of a second where tracing and lowering the design
costs seconds, and the compilation of the deserialised program then hits JAX's
persistent compilation cache. A missing, stale or unreadable entry is traced and
exported again, silently (the reason goes to the ``diffhull._programs`` logger at DEBUG
level); anything that cannot be exported runs as the plain jitted function. Results are
those of the jitted function, bit for bit with XLA:CPU's default flags (tested; with its
older kernel emitters, ``--xla_cpu_use_fusion_emitters=false``, they differ at round-off).
"""

from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import importlib
import importlib.metadata
import json
import logging
import os
import tempfile
import threading
from pathlib import Path

import equinox as eqx
import jax
import jaxlib
from jax import export as jax_export

_MAGIC = b"diffhull exported program 1\n"
_LOG = logging.getLogger(__name__)
_FOLDER: Path | None = None
_COMPILED: dict[str, object] = {}
_LOCKS: dict[str, threading.Lock] = {}
_GUARD = threading.Lock()
_REGISTERED: set[type] = set()


@contextlib.contextmanager
def enabled(folder: str | os.PathLike):
    """Within the block, `run` and `prepare` keep exported programs in ``folder``
    (created when the first one is written)."""
    global _FOLDER
    before, _FOLDER = _FOLDER, Path(folder)
    try:
        yield
    finally:
        _FOLDER = before


def run(name: str, jitted, *args):
    """``jitted(*args)``, through the exported program of ``name`` where `enabled`.

    ``jitted`` is a pure jitted function (e.g. `equinox.filter_jit`) of ``args``: pytrees
    whose array leaves are the dynamic inputs and whose other leaves are static options.
    Traced arguments, or no `enabled` folder, call ``jitted`` directly."""
    compiled = _program(name, jitted, args) if _usable(args) else None
    if compiled is not None:
        try:
            return compiled(eqx.filter(args, eqx.is_array))
        except Exception as err:  # noqa: BLE001 - e.g. a changed calling convention: the plain call decides
            _LOG.debug("%s: the exported program failed, the plain call runs: %r", name, err)
    return jitted(*args)


def prepare(name: str, jitted, *args) -> bool:
    """Load or export, and compile, the program `run` would call for these ``args``,
    without running it. Returns whether one is ready (False outside `enabled`)."""
    return _usable(args) and _program(name, jitted, args) is not None


def _usable(args) -> bool:
    return _FOLDER is not None and not any(
        isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(args)
    )


def _program(name: str, jitted, args):
    """The compiled call of the exported program, or None where none can be had."""
    folder = _FOLDER
    dyn, static = eqx.partition(args, eqx.is_array)
    key = _key(name, args, dyn, static)
    digest = hashlib.sha256(key.encode()).hexdigest()[:40]
    if digest in _COMPILED:
        return _COMPILED[digest]
    with _GUARD:
        lock = _LOCKS.setdefault(digest, threading.Lock())
    with lock:
        if digest not in _COMPILED:
            path = folder / f"{name}-{digest}.jaxexport"
            compiled = _compile(_load(path, key), dyn)
            if compiled is None:
                _LOG.debug("%s: tracing and exporting", path.name)
                exported = _export(jitted, dyn, static)
                compiled = _compile(exported, dyn)
                if compiled is not None:
                    _save(path, key, exported)
            _COMPILED[digest] = compiled
    return _COMPILED[digest]


def _key(name: str, args, dyn, static) -> str:
    """Everything the program depends on, as text: the entry's identity."""
    from ._version import __version__

    leaves = jax.tree_util.tree_leaves(dyn)
    device = jax.devices()[0]
    return json.dumps(
        {
            "program": name,
            "structure": str(jax.tree_util.tree_structure(args)),
            "static": repr(jax.tree_util.tree_leaves(static)),
            "inputs": [[list(x.shape), str(x.dtype), bool(getattr(x, "weak_type", False))] for x in leaves],
            "diffhull": __version__,
            "source": _source_hash(),
            "jax": jax.__version__,
            "jaxlib": jaxlib.__version__,
            "libraries": _library_versions(),
            "x64": bool(jax.config.jax_enable_x64),
            "platform": device.platform,
            "device": device.device_kind,
        },
        sort_keys=True,
    )


@functools.cache
def _library_versions() -> dict[str, str | None]:
    """The installed versions of what the traced code is built from, besides JAX and
    diffhull (from their metadata: optimistix and lineax are imported only to trace).
    Do not modify the result (it is cached)."""

    def version(name):
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return None

    return {name: version(name) for name in ("equinox", "optimistix", "lineax", "numpy")}


@functools.cache
def _source_hash() -> str:
    """SHA-256 of diffhull's own source files, so an edited checkout never reuses a
    program exported from other code."""
    root = Path(__file__).parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _export(jitted, dyn, static):
    """Trace, lower and export ``jitted`` on the dynamic leaves; None if it cannot be."""
    try:
        _register(dyn)
        exported = jax_export.export(jax.jit(lambda d: jitted(*eqx.combine(d, static))))(dyn)
        _register(exported.out_tree)
        return exported
    except Exception as err:  # noqa: BLE001 - not exportable: the plain jitted call
        _LOG.debug("not exportable: %r", err)
        return None


def _compile(exported, dyn):
    if exported is None:
        return None
    try:
        if jax.tree_util.tree_structure(((dyn,), {})) != exported.in_tree:
            _LOG.debug("the entry's calling convention differs from the arguments'")
            return None
        return jax.jit(exported.call).lower(dyn).compile()
    except Exception as err:  # noqa: BLE001 - a stale or damaged entry: traced again
        _LOG.debug("compiling the entry failed: %r", err)
        return None


def _save(path: Path, key: str, exported) -> None:
    """Write the entry atomically (a temporary file renamed over it); best effort."""
    try:
        payload = bytes(exported.serialize())
        types = sorted(f"{t.__module__}:{t.__qualname__}" for t in _types(exported))
        header = json.dumps({"key": key, "types": types, "sha256": hashlib.sha256(payload).hexdigest()})
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(_MAGIC + header.encode() + b"\n" + payload)
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    except Exception as err:  # noqa: BLE001 - an unwritable cache only costs the next run the tracing
        _LOG.debug("%s: not written: %r", path.name, err)


def _load(path: Path, key: str):
    """The entry's `jax.export.Exported` if it is whole and was exported for ``key``."""
    try:
        blob = path.read_bytes()
        if not blob.startswith(_MAGIC):
            _LOG.debug("%s: not an entry", path.name)
            return None
        header, _, payload = blob[len(_MAGIC):].partition(b"\n")
        meta = json.loads(header)
        if meta["key"] != key or hashlib.sha256(payload).hexdigest() != meta["sha256"]:
            _LOG.debug("%s: %s", path.name, "another key" if meta["key"] != key else "checksum differs")
            return None
        for name in meta["types"]:
            module, _, qualname = name.partition(":")
            if not module.startswith("diffhull."):
                _LOG.debug("%s: a type outside diffhull, %s", path.name, name)
                return None
            cls = importlib.import_module(module)
            for part in qualname.split("."):
                cls = getattr(cls, part)
            _register_type(cls)
        return jax_export.deserialize(bytearray(payload))
    except Exception as err:  # noqa: BLE001 - missing, unreadable or damaged: traced again
        _LOG.debug("%s: not loaded: %r", path.name, err)
        return None


def _node_types(treedef):
    """The node type of every node of ``treedef``, depth first (with repeats)."""
    data = treedef.node_data()
    if data is not None:
        yield data[0]
    for child in treedef.children():
        yield from _node_types(child)


def _types(exported) -> set[type]:
    """The custom pytree node types of the exported program's inputs and outputs."""
    return {t for treedef in (exported.in_tree, exported.out_tree) for t in _node_types(treedef)
            if t not in (tuple, list, dict, type(None))}


def _register(tree_or_treedef) -> None:
    """Register the `equinox.Module` node types in a pytree (or treedef) for
    `jax.export`'s serialisation of its calling convention."""
    treedef = (
        tree_or_treedef
        if isinstance(tree_or_treedef, jax.tree_util.PyTreeDef)
        else jax.tree_util.tree_structure(tree_or_treedef)
    )
    for t in _node_types(treedef):
        if isinstance(t, type) and issubclass(t, eqx.Module):
            _register_type(t)


class _Empty(eqx.Module):
    pass


def _missing():
    """Equinox's marker for absent wrapper fields, as it appears in a Module's aux data."""
    return jax.tree_util.tree_structure(_Empty()).node_data()[1][0]


def _register_type(cls: type) -> None:
    """Serialise a Module's aux data (equinox's marker, then its static fields) as the
    Python literal of the static fields; refuse anything that is not a literal."""
    with _GUARD:
        if cls in _REGISTERED:
            return
        missing = _missing()

        def serialize(aux) -> bytes:
            if aux[0] is not missing:
                raise ValueError(f"{cls.__qualname__}: wrapper fields are not exported")
            text = repr(tuple(aux[1:]))
            if ast.literal_eval(text) != tuple(aux[1:]):
                raise ValueError(f"{cls.__qualname__}: static fields {text} are not Python literals")
            return text.encode()

        def deserialize(data: bytes):
            return (missing, *ast.literal_eval(data.decode()))

        with contextlib.suppress(ValueError):  # already registered elsewhere: theirs serves
            jax_export.register_pytree_node_serialization(
                cls, serialized_name=f"{cls.__module__}.{cls.__qualname__}",
                serialize_auxdata=serialize, deserialize_auxdata=deserialize,
            )
        _REGISTERED.add(cls)
