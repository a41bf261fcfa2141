"""Wall time of the optimisation study (`examples/optimise_patrol_boat.py`) with this working
tree against a git revision running its own copy of the example, in fresh processes,
interleaved round by round.

    python benchmarks/michell_study.py [--base 328ad0c] [--rounds 2] [--full]

The revision's ``diffhull/`` and ``examples/`` are extracted (``git archive``) into a
temporary folder and run from there, so each side runs the study as that version wrote it
(328ad0c: Michell with its ``lambda_panels=24`` override; now: the default quadrature).
``DIFFHULL_QUICK=1`` (3 SLSQP iterations, a 4 × 4 sweep) unless ``--full``. Prints each
run's wall time, the SLSQP summary line and the optimum's R_T line, then the best time of
each side and their ratio base ÷ new.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = "examples/optimise_patrol_boat.py"


def _run(root: Path, quick: bool) -> tuple[float, list[str]]:
    env = {**os.environ, "PYTHONPATH": str(root), "MPLBACKEND": "Agg"}
    if quick:
        env["DIFFHULL_QUICK"] = "1"
    t = time.perf_counter()
    res = subprocess.run(
        [sys.executable, str(root / EXAMPLE)],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t
    if res.returncode:
        raise RuntimeError(f"{root / EXAMPLE} failed:\n{res.stderr[-3000:]}")
    keep = [
        ln
        for ln in res.stdout.splitlines()
        if " iterations, " in ln or ln.startswith(("optimum", "R_T change"))
    ]
    return wall, keep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", default="328ad0c")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument(
        "--full", action="store_true", help="the full study (30 iterations, 12 x 12 sweep)"
    )
    ap.add_argument(
        "--new",
        default=str(ROOT),
        help="folder holding the new diffhull/ and examples/ (this tree)",
    )
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="diffhull-study-") as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.base, "diffhull", "examples"],
                                 check=True, capture_output=True)  # fmt: skip
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        sides = {"base": Path(tmp), "new": Path(args.new)}
        times: dict[str, list[float]] = {k: [] for k in sides}
        for r in range(args.rounds):
            for tag, root in sides.items():
                wall, lines = _run(root, not args.full)
                times[tag].append(wall)
                print(
                    f"round {r + 1} {tag}: {wall:.1f} s",
                    *("    " + ln for ln in lines),
                    sep="\n",
                    flush=True,
                )
    b, n = min(times["base"]), min(times["new"])
    print(
        f"base = {args.base}, new = {args.new}, {'full' if args.full else 'DIFFHULL_QUICK=1'}: "
        f"best of {args.rounds}: base {b:.1f} s, new {n:.1f} s, base/new {b / n:.2f}"
    )


if __name__ == "__main__":
    main()
