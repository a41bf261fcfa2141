"""The package's import graph points down the pipeline: no module imports one that imports it."""

import ast
import pathlib

import diffhull

ROOT = pathlib.Path(diffhull.__file__).parent


def _edges() -> dict[str, set[str]]:
    """Every relative import (module level and inside functions) of every module."""
    mods = {}
    for f in ROOT.rglob("*.py"):
        parts = f.with_suffix("").relative_to(ROOT.parent).parts
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    edges = {}
    for name, f in mods.items():
        pkg = name if f.name == "__init__.py" else name.rsplit(".", 1)[0]
        out = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                subs = {f"{target}.{a.name}" for a in node.names} & mods.keys()
                # `from . import presets` imports the submodule; any other name comes from target
                out |= subs
                if len(subs) < len(node.names):
                    out |= {target} & mods.keys()
        edges[name] = out
    return edges


def test_import_graph_has_no_cycle():
    edges = _edges()
    # the package __init__ files re-export the API and are imported by nothing inside
    inits = {"diffhull", "diffhull.resistance"}
    assert not any(inits & (out - {name}) for name, out in edges.items() if name not in inits)
    state, cycle = {}, []

    def visit(n, path):
        state[n] = "open"
        for m in sorted(edges[n] - inits):
            if state.get(m) == "open":
                cycle.append(path[path.index(m):] + [m])
            elif m not in state:
                visit(m, path + [m])
        state[n] = "done"

    for n in sorted(edges.keys() - inits):
        if n not in state:
            visit(n, [n])
    assert not cycle, " ; ".join(" -> ".join(c) for c in cycle)


def test_the_check_finds_a_cycle(tmp_path, monkeypatch):
    """The walk itself: a two-module cycle in a scratch package is reported."""
    pkg = tmp_path / "diffhull"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "_a.py").write_text("def f():\n    from ._b import g\n")
    (pkg / "_b.py").write_text("from ._a import f\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", pkg)
    import pytest

    with pytest.raises(AssertionError, match="_a -> diffhull._b -> diffhull._a|_b -> diffhull._a -> diffhull._b"):
        test_import_graph_has_no_cycle()


def test_solver_libraries_are_imported_only_to_trace():
    """``import diffhull`` leaves optimistix and lineax unimported (a command line that runs
    exported programs never needs them), and the exported programs' key names their
    versions whether or not they are imported."""
    import subprocess
    import sys

    code = """if True:
        import sys
        import equinox as eqx
        import diffhull as dh
        from diffhull import _programs
        print(sorted(m for m in ("optimistix", "lineax") if m in sys.modules))
        args = (dh.presets.patrol_boat(), dh.DesignOptions())
        before = _programs._key("stages", args, *eqx.partition(args, eqx.is_array))
        import optimistix, lineax
        after = _programs._key("stages", args, *eqx.partition(args, eqx.is_array))
        print(before == after, '"optimistix": null' in before)
    """
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[:2] == ["[]", "True False"]
