"""Everything the main job writes for a designed hull, into a folder that appears only whole."""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ._paramfile import OPTION_FIELDS, params_toml
from ._params import PROFILE_FIELDS, SCALAR_FIELDS


def _versions() -> dict[str, str]:
    from ._version import __version__

    out = {"python": platform.python_version(), "diffhull": __version__}
    for pkg in ("jax", "jaxlib", "equinox", "optimistix", "lineax", "numpy",
                "matplotlib", "trimesh", "cadquery-ocp"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def params_dict(params) -> dict:
    """Parameters as plain floats and lists (profiles as ``{"x": [...], "value": [...]}``)."""
    out: dict = {name: float(getattr(params, name)) for name in SCALAR_FIELDS}
    for name in PROFILE_FIELDS:
        prof = getattr(params, name)
        out[name] = {"x": np.asarray(prof.x).tolist(), "value": np.asarray(prof.value).tolist()}
    return out


def report(hull, options, hydro) -> dict:
    """The contents of ``report.json``: parameters, options, surface hydrostatics (both
    sides) at the draught, the SAC/waterline constraint residuals, the surface's
    deviation from the targets, and the fit distances."""
    from ._bspline import curve_points
    from ._curves import area_and_moment
    p, c = hull.params, hull.curve_params
    sac, wl = hull.sac, hull.waterline
    sac_cp, wl_cp = np.asarray(sac.control_points), np.asarray(wl.control_points)
    a_s, m_s = (float(q) for q in area_and_moment(sac_cp, sac.knots, sac.degree))
    a_w, m_w = (float(q) for q in area_and_moment(wl_cp, wl.knots, wl.degree))
    # the SAC's maximum: the paper's is at its knot t = 0.5; a fair SAC's is the root of its
    # slope next to the largest value on a grid
    if sac_cp.shape[0] == 5:
        t_max = 0.5
    else:
        from scipy.optimize import brentq

        grid = np.linspace(0.0, 1.0, 20001)
        i = int(np.argmax(curve_points(sac.knots, sac.degree, sac_cp, grid)[:, 1]))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]

        def slope(t):
            return float(curve_points(sac.knots, sac.degree, sac_cp, t, deriv=1)[1])

        t_max = float(brentq(slope, lo, hi, xtol=1e-15)) if slope(lo) > 0 > slope(hi) else float(grid[i])
    curves = {
        "displacement": (float(c.displacement), a_s),
        "lcb": (float(c.lcb), m_s / a_s),
        "x_max": (float(c.x_max), float(curve_points(sac.knots, sac.degree, sac_cp, t_max)[0])),
        "awp": (float(c.awp), 2 * a_w),
        "lcf": (float(c.lcf), m_w / a_w),
    }
    h = hydro.as_dict()
    surface = {
        name: {"target": float(getattr(p, name)), "surface": h[name],
               "deviation": h[name] - float(getattr(p, name))}
        for name in ("displacement", "lcb", "awp", "lcf")
    }
    md = np.asarray(hull.fits.max_distance)
    return {
        "parameters": params_dict(p),
        "options": {name: getattr(options, name) for name in OPTION_FIELDS},
        "draught": float(p.draught),
        "hydrostatics": h,
        "units": "SI: m, m^2, m^3; angles in degrees; hydrostatics of both sides",
        "status": int(hull.status),
        "curve_constraints": {
            "note": "the SAC and waterline against the targets they were solved for "
                    "(the corrected ones when options.closure is on)",
            **{k: {"target": t, "achieved": a, "residual": a - t} for k, (t, a) in curves.items()},
        },
        "surface_vs_targets": surface,
        "curve_targets_after_closure": (
            {name: float(getattr(c, name)) for name in ("displacement", "lcb", "awp", "lcf")}
            if options.closure else None
        ),
        "fit": {
            "tolerance_m": options.tolerance,
            "n_ctrl": options.n_ctrl,
            "degree": options.fit_degree,
            "station_x_m": np.asarray(hull.stations.x).tolist(),
            "max_distance_m": md.tolist(),
            "largest_m": float(md.max()),
        },
        "surface": {
            "control_net": list(np.asarray(hull.surface.control_points).shape[:2]),
            "degree_u": hull.surface.degree_u,
            "degree_v": hull.surface.degree_v,
        },
        "versions": _versions(),
    }


def write_outputs(
    hull,
    options,
    out: str | Path,
    *,
    hydro=None,
    title: str = "",
    stl_resolution: tuple[int, int] = (48, 240),
    both_sides: bool = True,
) -> list[Path]:
    """Write hull.igs, hull.step (when OpenCASCADE is installed), hull.stl, offsets.csv,
    lines.png, hull.png, report.json and params.toml into ``out``.

    Files are written into a temporary folder beside ``out`` and moved into place only
    when all of them succeeded, so a failure leaves ``out`` as it was. Returns the paths.
    """
    return _write_outputs(hull, options, out, hydro=hydro, title=title, stl_resolution=stl_resolution,
                          both_sides=both_sides, step=_step_last)  # fmt: skip


def _step_in_process(surface, path: Path, both_sides: bool) -> bool:
    """Write hull.step through OpenCASCADE in this process; False when it is not installed."""
    from ._cad import have_occ, write_step

    if not have_occ():
        return False
    write_step(surface, path, both_sides=both_sides)
    return True


def _step_last(surface, path: Path, both_sides: bool):
    """hull.step written in this process when `_write_outputs` waits for it."""
    return lambda cancel=False: not cancel and _step_in_process(surface, path, both_sides)


def _write_outputs(hull, options, out, *, hydro, title, stl_resolution, both_sides, step) -> list[Path]:
    """`write_outputs`, with ``step(surface, path, both_sides)`` starting hull.step and
    returning ``wait(cancel=False)``, called once the other files are written (so that
    a STEP worker writes beside them) or with ``cancel=True`` when one failed."""
    from ._hydrostatics import hydrostatics
    from ._iges import write_iges
    from ._mesh import write_stl
    from ._offsets import write_offsets
    from ._plots import plot_hull, plot_lines

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {str(out)!r} exists and is not a folder")
    if hydro is None:
        hydro = hydrostatics(hull)
    parent = out.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".diffhull-", dir=parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; the result is an ordinary folder
    wait_for_step = None
    try:
        wait_for_step = step(hull.surface, tmp / "hull.step", both_sides)
        write_iges(hull.surface, tmp / "hull.igs", both_sides=both_sides, labels=["HULL"])
        write_stl(hull, tmp / "hull.stl", n_u=stl_resolution[0], n_v=stl_resolution[1])
        write_offsets(hull, tmp / "offsets.csv")
        plot_lines(hull, tmp / "lines.png", hydrostatics=hydro)
        plot_hull(hull, tmp / "hull.png")
        (tmp / "params.toml").write_text(params_toml(hull.params, options, title=title), encoding="utf-8")
        (tmp / "report.json").write_text(json.dumps(report(hull, options, hydro), indent=2) + "\n",
                                         encoding="utf-8")
        wait, wait_for_step = wait_for_step, None  # not cancelled if the STEP file itself fails
        wait()
        names = sorted(f.name for f in tmp.iterdir())
        if not out.exists():
            os.replace(tmp, out)
        else:
            for name in names:
                os.replace(tmp / name, out / name)
            tmp.rmdir()
    except BaseException:
        if wait_for_step is not None:
            wait_for_step(cancel=True)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / name for name in names]

