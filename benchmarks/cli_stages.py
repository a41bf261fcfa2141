"""What a `diffhull design` process spends its time on, stage by stage, cold and warm.

    python benchmarks/cli_stages.py [--base PATH] [--rounds N] [--no-closure]
    python benchmarks/cli_stages.py --one [--repo PATH] [--no-closure] [--sequential]

Without ``--one``: for each round, for this checkout and (with ``--base``) another one,
a fresh process on an empty cache folder (cold), then another on the cache it left
(warm), each reporting its stages; then, interleaved, the warm command itself
(``diffhull design``, its wall time from outside) beside the bare start-up
``python -c "import jax, jax.numpy as jnp; jnp.zeros(3).block_until_ready(); import
matplotlib"``. Prints the median of the rounds of every stage and the ratio of the warm
command to the bare start-up.

``--one`` runs one process's stages as this checkout's command line does them (patrol
boat, closure on unless told otherwise): imports, the design with the hydrostatics'
compilation and the writers' imports in a thread beside it (`_cli._beside_the_design`,
joined once the files are written; ``--sequential`` or a ``--repo`` without it runs every
step after the one before) and the STEP process started before it (`_cli._StepProcess`,
where the checkout has it, writing beside the other files where its call returns a
wait), hydrostatics, then each file of `write_outputs`; inside `_programs.enabled` where
the checkout has it, with the command line's cache folder (``DIFFHULL_CACHE_DIR``).
``--repo`` imports diffhull from another checkout. The headline ratio times each
checkout's own command.
"""

import time

T0 = time.perf_counter()

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve()
BARE = "import jax, jax.numpy as jnp; jnp.zeros(3).block_until_ready(); import matplotlib"


def one(args) -> None:
    """The stages of one process, printed as one JSON line."""
    sys.path.insert(0, args.repo)
    from diffhull import _cli

    cache = _cli._compilation_cache()
    import jax

    import diffhull as dh
    from diffhull import _cad, _iges, _mesh, _offsets, _output, _plots  # noqa: F401 - timed as imports

    times = {"imports": time.perf_counter() - T0}

    def timed(name, fn):
        t = time.perf_counter()
        out = jax.block_until_ready(fn())
        times[name] = time.perf_counter() - t
        return out

    step = _cli._StepProcess() if hasattr(_cli, "_StepProcess") else None  # as the command starts it
    try:
        with tempfile.TemporaryDirectory(prefix="diffhull-cli-stages-") as folder:
            _stages_of_one(args, dh, _cli, cache, step, timed, Path(folder))
    finally:
        if step is not None:
            step.close()
    times["total"] = time.perf_counter() - T0
    print(json.dumps(times))


def _stages_of_one(args, dh, _cli, cache, step, timed, out) -> None:
    import contextlib

    from diffhull import _cad, _iges, _mesh, _offsets, _output, _plots

    programs = contextlib.nullcontext()
    if cache and hasattr(_cli, "PROGRAMS"):
        from diffhull import _programs

        programs = _programs.enabled(os.path.join(cache, _cli.PROGRAMS))
    opts = dh.DesignOptions(closure=not args.no_closure)
    beside = None
    with programs:
        if not args.sequential and hasattr(_cli, "_beside_the_design"):  # as the command runs it,
            beside = _cli._beside_the_design(opts, _cli.WRITER_MODULES)  # joined after the files
        hull = timed("design", lambda: dh.design(dh.presets.patrol_boat(), opts))
        hydro = timed("hydrostatics", lambda: dh.hydrostatics(hull))
    wait = None
    if step is not None:  # where step returns its wait (the worker writes beside the others)
        wait = timed("hull.step", lambda: step(hull.surface, out / "hull.step", True))
    elif timed("OCP import", _cad.have_occ):
        timed("hull.step", lambda: _cad.write_step(hull.surface, out / "hull.step", both_sides=True))
    timed("hull.igs", lambda: _iges.write_iges(hull.surface, out / "hull.igs", both_sides=True, labels=["HULL"]))
    timed("hull.stl", lambda: _mesh.write_stl(hull, out / "hull.stl", n_u=48, n_v=240))
    timed("offsets.csv", lambda: _offsets.write_offsets(hull, out / "offsets.csv"))
    timed("lines.png", lambda: _plots.plot_lines(hull, out / "lines.png", hydrostatics=hydro) and None)
    timed("hull.png", lambda: _plots.plot_hull(hull, out / "hull.png") and None)
    timed("report.json", lambda: _output.report(hull, opts, hydro))
    if callable(wait):
        timed("hull.step wait", wait)
    if beside is not None:
        timed("thread join", beside.join)


def _stages(repo, cache, no_closure):
    env = dict(os.environ, DIFFHULL_CACHE_DIR=cache)
    cmd = [sys.executable, str(HERE), "--one", "--repo", repo] + (["--no-closure"] if no_closure else [])
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _wall(cmd, env, cwd) -> float:
    """Wall time of ``cmd``, run in ``cwd``: not a checkout, whose package ``python -c``
    would import ahead of ``PYTHONPATH``."""
    t = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, check=True)
    return time.perf_counter() - t


def compare(args) -> None:
    trees = {"this checkout": str(HERE.parents[1])}
    if args.base:
        trees = {"base": str(Path(args.base).resolve()), **trees}
    runs = {(name, kind): [] for name in trees for kind in ("cold", "warm")}
    command = {name: [] for name in trees}
    bare = []
    tmp = tempfile.TemporaryDirectory(prefix="diffhull-cli-bench-")
    work = Path(tmp.name)
    flags = ["--no-closure"] if args.no_closure else []
    for r in range(args.rounds):
        for i, (name, repo) in enumerate(trees.items()):
            cache = str(work / f"cache-{r}-{i}")
            runs[name, "cold"].append(_stages(repo, cache, args.no_closure))
            runs[name, "warm"].append(_stages(repo, cache, args.no_closure))
            env = dict(os.environ, DIFFHULL_CACHE_DIR=cache, PYTHONPATH=repo)
            cli = [sys.executable, "-c", "import sys; from diffhull import _cli; sys.exit(_cli.console() if hasattr(_cli, 'console') else _cli.main())",
                   "design", "--out", str(work / "out"), *flags]
            bare.append(_wall([sys.executable, "-c", BARE], env, work))
            command[name].append(_wall(cli, env, work))
        print(f"round {r + 1}: bare {bare[-1]:.2f} s, warm command "
              + ", ".join(f"{n} {command[n][-1]:.2f} s" for n in trees), flush=True)
    stages = list(dict.fromkeys(k for v in runs.values() for t in v for k in t))
    cols = list(runs)
    print("\nmedian of", args.rounds, "rounds, seconds (one process each; the design with its beside-thread)")
    print(f"{'stage':<14}" + "".join(f"{n[:14] + ' ' + k:>22}" for n, k in cols))
    for s in stages:
        print(f"{s:<14}" + "".join(
            f"{statistics.median(t.get(s, float('nan')) for t in runs[c]):>22.2f}" for c in cols))
    b = statistics.median(bare)
    print(f"\nbare start-up ({BARE!r}): {b:.2f} s")
    for n in trees:
        c = statistics.median(command[n])
        print(f"warm 'diffhull design', {n}: {c:.2f} s = {c / b:.2f} x the bare start-up")
    tmp.cleanup()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--one", action="store_true", help="one process's stages, as JSON")
    ap.add_argument("--repo", default=str(HERE.parents[1]))
    ap.add_argument("--base", help="another checkout to compare with")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-closure", action="store_true")
    ap.add_argument("--sequential", action="store_true", help="no background thread beside the design")
    args = ap.parse_args()
    one(args) if args.one else compare(args)


if __name__ == "__main__":
    main()
