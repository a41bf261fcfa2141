"""STEP export through OpenCASCADE (the optional ``diffhull[cad]`` extra, ``cadquery-ocp``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._bspline import BSplineSurface
from ._iges import mirrored


def have_occ() -> bool:
    """True when OpenCASCADE's Python bindings (``cadquery-ocp``) are importable."""
    try:
        import OCP.STEPControl  # noqa: F401
    except ImportError:
        return False
    return True


def _require_occ():
    if not have_occ():
        raise ImportError(
            "STEP export needs OpenCASCADE: pip install 'diffhull[cad]' (the cadquery-ocp package)"
        )


def occ_surface(surface: BSplineSurface):
    """The surface as an OpenCASCADE ``Geom_BSplineSurface`` (same poles, knots, degrees)."""
    _require_occ()
    from ._step_worker import occ_bspline_surface

    return occ_bspline_surface(*_patch(surface))


def _patch(surface: BSplineSurface) -> tuple:
    return (np.asarray(surface.control_points, dtype=float), np.asarray(surface.knots_u, dtype=float),
            np.asarray(surface.knots_v, dtype=float), surface.degree_u, surface.degree_v)  # fmt: skip


def step_patches(surfaces: BSplineSurface | list[BSplineSurface], both_sides: bool) -> list[tuple]:
    """The faces `write_step` writes, as `_step_worker` patches: each surface and, with
    ``both_sides``, its mirror image in y = 0."""
    if isinstance(surfaces, BSplineSurface):
        surfaces = [surfaces]
    faces = []
    for s in surfaces:
        faces.append(_patch(s))
        if both_sides:
            faces.append(_patch(mirrored(s)))
    return faces


def write_step(
    surfaces: BSplineSurface | list[BSplineSurface], path: str | Path, *, both_sides: bool = True
) -> Path:
    """Write the surfaces (and, with ``both_sides``, their mirror images in y = 0) as
    B-spline faces to a STEP AP214 file in metres, through OpenCASCADE."""
    _require_occ()
    from ._step_worker import write_step_file

    path = Path(path)
    write_step_file(step_patches(surfaces, both_sides), str(path))
    return path
