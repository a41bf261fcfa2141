"""What a `diffhull design` process spends its time on, stage by stage, in one fresh process.

    python benchmarks/cli_stages.py [--repo PATH] [--no-closure] [--sequential]

The command line's work done step by step (patrol boat, closure on unless told otherwise):
imports, design, hydrostatics, then each file of `write_outputs`. The design runs as the
command line runs it, with the hydrostatics' compilation and the writers' imports in a
background thread beside it (`_cli._design_then`), so the later steps find that work done
and the total is the command's own; ``--sequential`` (or a ``--repo`` without
`_design_then`) runs every step after the one before instead. Uses the same persistent
compilation cache as the command line (``DIFFHULL_CACHE_DIR``); run it twice to see the
warm-cache times. ``--repo`` imports diffhull from another checkout (for comparisons).
"""

import time

T0 = time.perf_counter()

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--repo", default=str(Path(__file__).resolve().parents[1]))
ap.add_argument("--no-closure", action="store_true")
ap.add_argument("--sequential", action="store_true", help="no background thread beside the design")
args = ap.parse_args()
sys.path.insert(0, args.repo)

from diffhull import _cli  # noqa: E402

_cli._compilation_cache()
import jax  # noqa: E402

import diffhull as dh  # noqa: E402
from diffhull import _cad, _iges, _mesh, _offsets, _output, _plots  # noqa: E402

times = {"imports": time.perf_counter() - T0}


def timed(name, fn):
    t = time.perf_counter()
    out = jax.block_until_ready(fn())
    times[name] = time.perf_counter() - t
    return out


opts = dh.DesignOptions(closure=not args.no_closure)
if args.sequential or not hasattr(_cli, "_design_then"):
    hull = timed("design", lambda: dh.design(dh.presets.patrol_boat(), opts))
else:
    hull = timed("design (+ beside it)", lambda: _cli._design_then(dh.presets.patrol_boat(), opts, _cli.WRITER_MODULES))
hydro = timed("hydrostatics", lambda: dh.hydrostatics(hull))
out = Path(tempfile.mkdtemp(prefix="diffhull-cli-stages-"))
timed("hull.igs", lambda: _iges.write_iges(hull.surface, out / "hull.igs", both_sides=True, labels=["HULL"]))
if timed("OCP import", _cad.have_occ):
    timed("hull.step", lambda: _cad.write_step(hull.surface, out / "hull.step", both_sides=True))
timed("hull.stl", lambda: _mesh.write_stl(hull, out / "hull.stl", n_u=48, n_v=240))
timed("offsets.csv", lambda: _offsets.write_offsets(hull, out / "offsets.csv"))
timed("lines.png", lambda: _plots.plot_lines(hull, out / "lines.png", hydrostatics=hydro) and None)
timed("hull.png", lambda: _plots.plot_hull(hull, out / "hull.png") and None)
timed("report.json", lambda: _output.report(hull, opts, hydro))
print("  ".join(f"{k} {v:.2f} s" for k, v in times.items()) + f"  total {time.perf_counter() - T0:.2f} s")
