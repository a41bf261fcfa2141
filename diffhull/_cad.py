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


def quiet_occ() -> None:
    """Keep OpenCASCADE's translators from printing their progress to stdout (warnings
    and failures still show)."""
    from OCP.Message import Message, Message_Gravity

    for printer in Message.DefaultMessenger_s().Printers():
        printer.SetTraceLevel(Message_Gravity.Message_Warning)


def _distinct(knots: np.ndarray) -> tuple[list[float], list[int]]:
    values, mults = [], []
    for k in knots:
        if values and k == values[-1]:
            mults[-1] += 1
        else:
            values.append(float(k))
            mults.append(1)
    return values, mults


def occ_surface(surface: BSplineSurface):
    """The surface as an OpenCASCADE ``Geom_BSplineSurface`` (same poles, knots, degrees)."""
    _require_occ()
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.OCP.collections import Array1_double, Array1_int, Array2_gp_Pnt

    cp = np.asarray(surface.control_points, dtype=float)
    n_u, n_v = cp.shape[:2]
    poles = Array2_gp_Pnt(1, n_u, 1, n_v)
    for i in range(n_u):
        for j in range(n_v):
            poles.SetValue(i + 1, j + 1, gp_Pnt(*map(float, cp[i, j])))

    def arrays(knots):
        vals, mults = _distinct(np.asarray(knots, dtype=float))
        a, m = Array1_double(1, len(vals)), Array1_int(1, len(vals))
        for k, (v, mu) in enumerate(zip(vals, mults)):
            a.SetValue(k + 1, v)
            m.SetValue(k + 1, mu)
        return a, m

    ku, mu = arrays(surface.knots_u)
    kv, mv = arrays(surface.knots_v)
    return Geom_BSplineSurface(poles, ku, kv, mu, mv, surface.degree_u, surface.degree_v)


def write_step(
    surfaces: BSplineSurface | list[BSplineSurface], path: str | Path, *, both_sides: bool = True
) -> Path:
    """Write the surfaces (and, with ``both_sides``, their mirror images in y = 0) as
    B-spline faces to a STEP AP214 file in metres, through OpenCASCADE."""
    _require_occ()
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer
    from OCP.TopoDS import TopoDS_Compound

    if isinstance(surfaces, BSplineSurface):
        surfaces = [surfaces]
    faces = []
    for s in surfaces:
        faces.append(s)
        if both_sides:
            faces.append(mirrored(s))
    compound = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(compound)
    for s in faces:
        builder.Add(compound, BRepBuilderAPI_MakeFace(occ_surface(s), 1e-9).Face())
    quiet_occ()
    writer = STEPControl_Writer()
    # our numbers are metres; OpenCASCADE's session unit is mm unless told otherwise
    saved = {k: Interface_Static.CVal_s(k) for k in ("xstep.cascade.unit", "write.step.unit")}
    Interface_Static.SetCVal_s("xstep.cascade.unit", "M")
    Interface_Static.SetCVal_s("write.step.unit", "M")
    Interface_Static.SetCVal_s("write.step.schema", "AP214IS")
    try:
        writer.Transfer(compound, STEPControl_AsIs)
        path = Path(path)
        status = writer.Write(str(path))
    finally:
        for k, v in saved.items():
            Interface_Static.SetCVal_s(k, v)
    if status != IFSelect_RetDone:
        raise OSError(f"OpenCASCADE could not write {str(path)!r}")
    return path
