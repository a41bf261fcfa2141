"""diffhull: design a hull from its Table 1 parameters and write it for CAD, CFD and review.

  diffhull design                         the patrol-boat preset, written to ./diffhull-out/
  diffhull params --preset sailing-ship   a commented parameter file to edit
  diffhull design --params my.toml --out my-hull
  diffhull hydrostatics my.toml --draught 0.8 0.9 1.0
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import threading
import time

import numpy as np

PRESETS = {"patrol-boat": "patrol_boat", "sailing-ship": "sailing_ship"}


def _err(msg: str) -> None:
    print(f"diffhull: error: {msg}", file=sys.stderr)


def _inputs(args):
    """(params, options, title) from --params FILE or --preset; options per the flags."""
    from . import presets
    from ._paramfile import _load
    from ._params import DesignOptions

    if getattr(args, "params", None):
        params, options, explicit = _load(args.params)
        title = str(args.params)
    else:
        name = args.preset or "patrol-boat"
        params, options, explicit = getattr(presets, PRESETS[name])(), DesignOptions(), set()
        title = f"preset {name}"
    changes = {}
    if getattr(args, "n_stations", None) is not None:
        changes["n_stations"] = args.n_stations
    if getattr(args, "n_ctrl", None) is not None:
        changes["n_ctrl"] = args.n_ctrl
    if getattr(args, "curves", None) is not None:
        changes["curves"] = args.curves
    if getattr(args, "sections", None) is not None:
        changes["sections"] = args.sections
    closure = getattr(args, "closure", None)
    if closure is not None:
        changes["closure"] = closure
    elif "closure" not in explicit and hasattr(args, "closure"):
        changes["closure"] = True  # the CLI closes on the surface unless told otherwise
    try:
        options = dataclasses.replace(options, **changes)
    except ValueError as err:
        from ._errors import ParameterError

        raise ParameterError(str(err)) from None
    return params, options, title


def _summary(hull, options, hydro) -> str:
    from ._output import report

    r = report(hull, options, hydro)
    out = [f"{'target':<14}{'unit':<6}{'given':>12}{'on surface':>16}{'deviation':>13}"]
    units = {"displacement": "m^3", "lcb": "m", "awp": "m^2", "lcf": "m"}
    for name, row in r["surface_vs_targets"].items():
        dev = row["deviation"]
        dev_s = f"{dev / row['target']:+.1e} rel" if name in ("displacement", "awp") else f"{dev * 1000:+.3f} mm"
        out.append(f"{name:<14}{units[name]:<6}{row['target']:>12.6g}{row['surface']:>16.8g}{dev_s:>13}")
    cc = r["curve_constraints"]
    worst = max(abs(v["residual"]) / max(abs(v["target"]), 1e-300) for k, v in cc.items() if k != "note")
    out.append(f"SAC/waterline constraints (Disp, LCB, XMAX, AWP, LCF): largest relative residual {worst:.1e}")
    out.append(f"closure: {'on' if options.closure else 'off (--closure to make the surface meet the targets)'}")
    md = np.asarray(hull.fits.max_distance) * 1000
    out.append(
        f"station fits: {md.size} stations, degree {options.fit_degree}, {options.n_ctrl} control points, "
        f"largest distance {md.max():.3f} mm (tolerance {options.tolerance * 1000:g} mm)"
    )
    out.append("")
    out.append(str(hydro))
    return "\n".join(out)


WRITER_MODULES = ("scipy.interpolate", "matplotlib.figure", "matplotlib.backends.backend_agg",
                  "matplotlib.collections")
"""What `write_outputs` imports, in the order it needs them, besides OpenCASCADE (`_StepProcess`)."""


class _StepProcess:
    """hull.step written by a separate process (`_step_worker.serve`), started before the
    design so that OpenCASCADE's import runs on another core; where it cannot start or
    fails, the file is written in this process instead (whose error, if any, is the one
    the user sees)."""

    def __init__(self):
        import importlib.util
        import os
        import subprocess

        self.proc = self.started = None
        if importlib.util.find_spec("OCP") is None:
            return
        worker = os.path.join(os.path.dirname(__file__), "_step_worker.py")
        try:  # -P: the worker's folder (diffhull/) is not put on the path
            self.proc = subprocess.Popen([sys.executable, "-P", worker], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
        except OSError:
            self.proc = None

    def __call__(self, surface, path, both_sides: bool):
        """Start writing hull.step: the worker gets the patches (sent from a thread, so
        this returns at once) and writes while this process goes on. Returns
        ``wait(cancel=False) -> bool``, which waits for the worker and writes the file in
        this process where the worker did not, True when the file was written;
        ``cancel=True`` stops the worker and returns False (the caller discards the
        folder)."""
        import subprocess

        from ._cad import step_patches
        from ._output import _step_in_process, _step_last
        from ._step_worker import pack

        proc, self.proc = self.proc, None
        if proc is None:
            return _step_last(surface, path, both_sides)
        self.started = proc
        request, answer = pack(step_patches(surface, both_sides), path), []

        def talk():
            try:
                out, _ = proc.communicate(request, timeout=300)
                answer.append(proc.returncode == 0 and out.split()[-1:] == [b"done"])
            except (OSError, ValueError, subprocess.TimeoutExpired):
                pass

        thread = threading.Thread(target=talk, name="diffhull-step", daemon=True)
        thread.start()

        def wait(cancel: bool = False) -> bool:
            if cancel and proc.poll() is None:
                proc.kill()
            thread.join()
            _stop(proc)
            if cancel:
                return False
            return answer == [True] or _step_in_process(surface, path, both_sides)

        return wait

    def close(self) -> None:
        """Stop the worker, whether or not it was given work."""
        for proc in (self.proc, self.started):
            if proc is not None:
                _stop(proc)
        self.proc = self.started = None


def _stop(proc) -> None:
    """End a worker (if it still runs) and close its pipes."""
    if proc.poll() is None:
        proc.kill()
    for pipe in (proc.stdin, proc.stdout, proc.stderr):
        if pipe is not None:
            pipe.close()
    proc.wait()


def _beside_the_design(options, modules=()) -> threading.Thread:
    """Start, in a background thread, what the command needs after the design: compile the
    surface hydrostatics for ``options``' surface shape, then import ``modules``. XLA
    compiles with the GIL released, so this runs on the second core while the design
    compiles; the later calls find the work done. Best effort: errors are left to them."""
    import importlib

    from ._hydrostatics import warm_up

    def run():
        try:
            warm_up(options)
        except Exception:  # noqa: BLE001 - the real call reports it
            pass
        for name in modules:
            try:
                importlib.import_module(name)
            except Exception:  # noqa: BLE001 - e.g. OpenCASCADE not installed
                pass

    thread = threading.Thread(target=run, name="diffhull-beside-the-design", daemon=True)
    thread.start()
    return thread


def _design_then(params, options, modules=()):
    """The design, with `_beside_the_design` running beside it."""
    from ._design import design

    thread = _beside_the_design(options, modules)
    try:
        return design(params, options)
    finally:
        thread.join()


def _design_cmd(args) -> int:
    from ._design import design
    from ._hydrostatics import hydrostatics
    from ._output import _write_outputs

    params, options, title = _inputs(args)
    t0 = time.perf_counter()
    step = _StepProcess()
    beside = _beside_the_design(options, WRITER_MODULES)  # joined at the end: its imports
    try:  # overlap the writing too (a writer importing a module meanwhile waits for it)
        hull = design(params, options)
        hydro = hydrostatics(hull)
        files = _write_outputs(
            hull, options, args.out, hydro=hydro, title=title, both_sides=not args.one_side,
            stl_resolution=tuple(args.stl_resolution), step=step,
        )
    finally:
        step.close()
        beside.join()
    print(f"diffhull design: {title}, {time.perf_counter() - t0:.1f} s")
    print(_summary(hull, options, hydro))
    print("")
    print(f"wrote {len(files)} files to {args.out}/: " + ", ".join(f.name for f in files))
    if not any(f.name == "hull.step" for f in files):
        print("(hull.step not written: pip install 'diffhull[cad]' for STEP export)")
    return 0


def _hydro_cmd(args) -> int:
    from ._hydrostatics import hydrostatics

    params, options, title = _inputs(args)
    hull = _design_then(params, options)
    draughts = args.draught or [float(params.draught)]
    for d in draughts:
        if not np.isfinite(d) or d <= 0:
            from ._errors import ParameterError

            raise ParameterError(f"--draught {d!r}: must be a finite number > 0 (m)")
    results = [hydrostatics(hull, d) for d in draughts]
    if args.json:
        print(json.dumps([h.as_dict() for h in results], indent=2))
    else:
        for d, h in zip(draughts, results):
            print(f"hydrostatics of the surface at draught {d:g} m ({title}, both sides)")
            print(h)
            print("")
    return 0


def _params_cmd(args) -> int:
    from . import presets
    from ._paramfile import params_toml
    from ._params import DesignOptions

    params = getattr(presets, PRESETS[args.preset])()
    sys.stdout.write(params_toml(params, DesignOptions(closure=True), title=f"preset {args.preset}"))
    return 0


def _compilation_cache() -> str | None:
    """JAX's persistent compilation cache, so that a second `diffhull` process reuses the
    first one's XLA compilations: ``$DIFFHULL_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/diffhull/jax`` (``~/.cache/diffhull/jax``); ``DIFFHULL_CACHE_DIR=off``
    turns it off. One already set in JAX's configuration is kept. Returns the folder in
    use, or None."""
    import os

    import jax

    path = os.environ.get("DIFFHULL_CACHE_DIR")
    if path is None:
        root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = os.path.join(root, "diffhull", "jax")
    if path.lower() == "off":
        return None
    if jax.config.jax_compilation_cache_dir:
        return jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", path)
    # every compilation: at JAX's default 1 s threshold some 160 small ones (exports,
    # closure pieces) were recompiled by each process, about 9 s of a warm run
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return path


PROGRAMS = "diffhull-programs"
"""The folder, inside the compilation cache's, of the exported design and hydrostatics
programs (`_programs`): a repeated command deserialises them instead of tracing."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="diffhull", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="{design,hydrostatics,params}")

    def inputs(p, file_positional=False):
        g = p.add_mutually_exclusive_group()
        g.add_argument("--preset", choices=sorted(PRESETS), help="a built-in example (default patrol-boat)")
        if file_positional:
            g.add_argument("params", nargs="?", metavar="FILE.toml", help="parameter file (see `diffhull params`)")
        else:
            g.add_argument("--params", metavar="FILE.toml", help="parameter file (see `diffhull params`)")
        p.add_argument("--n-stations", type=int, help="number of stations (default 21 or the file's)")
        p.add_argument("--n-ctrl", type=int, help="control points per station (default 9 or the file's)")
        p.add_argument("--curves", choices=("paper", "fair"),
                       help="SAC and waterline: the paper's 2x2 solves, or fairness-optimal curves "
                       "under the same constraints (a far wider design space); default the file's or paper")
        p.add_argument("--sections", choices=("auto", "eq17", "flat"),
                       help="stations under water: Eq. (17), or Eq. (17) with bottoms flattening from the "
                            "keel where a station is fuller than q_max; default the file's or auto "
                            "(eq17 with --curves paper, flat with --curves fair)")
        p.add_argument("--closure", action=argparse.BooleanOptionalAction, default=None,
                       help="correct the design so the surface meets displacement, LCB, AWP, LCF "
                            "(default on, unless the file's [options] says closure = false)")

    d = sub.add_parser("design", help="design a hull and write IGES, STEP, STL, offsets, plots, report",
                       description="Design a hull and write hull.igs, hull.step (with diffhull[cad]), "
                                   "hull.stl, offsets.csv, lines.png, hull.png, params.toml, report.json.")
    inputs(d)
    d.add_argument("--out", default="diffhull-out", metavar="DIR", help="output folder (default ./diffhull-out)")
    d.add_argument("--one-side", action="store_true", help="IGES/STEP: the starboard surface only")
    d.add_argument("--stl-resolution", type=int, nargs=2, default=[48, 240], metavar=("NU", "NV"),
                   help="STL grid along the stations and along the length (default 48 240)")
    d.set_defaults(func=_design_cmd)

    h = sub.add_parser("hydrostatics", help="print the surface hydrostatics of a design",
                       description="Design the hull of FILE.toml (or --preset) and print the "
                                   "hydrostatics of its surface at one or more draughts.")
    inputs(h, file_positional=True)
    h.add_argument("--draught", type=float, nargs="+", metavar="D", help="draughts in m (default the design draught)")
    h.add_argument("--json", action="store_true", help="print JSON instead of tables")
    h.set_defaults(func=_hydro_cmd)

    pp = sub.add_parser("params", help="print a commented TOML parameter file of a preset",
                        description="Print a complete, commented parameter file; edit it and run "
                                    "`diffhull design --params FILE.toml`.")
    pp.add_argument("--preset", choices=sorted(PRESETS), default="patrol-boat")
    pp.set_defaults(func=_params_cmd)

    args = parser.parse_args(argv)
    import contextlib
    import os

    from . import _programs
    from ._errors import DesignError, ParameterError

    cache = _compilation_cache()
    programs = _programs.enabled(os.path.join(cache, PROGRAMS)) if cache else contextlib.nullcontext()
    try:
        with programs:
            return args.func(args)
    except ParameterError as err:
        _err(str(err))
        return 2
    except DesignError as err:
        _err(f"design failed ({type(err).__name__}): {err}")
        return 1
    except OSError as err:
        _err(str(err))
        return 1


def console() -> None:
    """The ``diffhull`` command: `main`, then the process ends without tearing down the
    interpreter (destroying XLA's compiled programs and the imported libraries is slow;
    every file is written and closed by then)."""
    import os

    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    console()
