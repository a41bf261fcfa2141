"""STEP writing through OpenCASCADE, on plain arrays; importable without the package.

`diffhull._cad.write_step` calls `write_step_file` in process. The command line runs this
file as a separate process (`serve`), started before the design, so that OpenCASCADE's
import runs on another core instead of holding the design's interpreter; it therefore
imports only the standard library, NumPy and OCP.
"""

from __future__ import annotations

import io
import sys

import numpy as np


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


def occ_bspline_surface(control_points, knots_u, knots_v, degree_u: int, degree_v: int):
    """An OpenCASCADE ``Geom_BSplineSurface`` with these poles ``(n_u, n_v, 3)``, clamped
    knot vectors and degrees."""
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.OCP.collections import Array1_double, Array1_int, Array2_gp_Pnt

    cp = np.asarray(control_points, dtype=float)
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

    ku, mu = arrays(knots_u)
    kv, mv = arrays(knots_v)
    return Geom_BSplineSurface(poles, ku, kv, mu, mv, int(degree_u), int(degree_v))


def write_step_file(patches, path: str) -> None:
    """Write each patch ``(control_points, knots_u, knots_v, degree_u, degree_v)`` as a
    B-spline face to a STEP AP214 file in metres."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer
    from OCP.TopoDS import TopoDS_Compound

    compound = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(compound)
    for patch in patches:
        builder.Add(compound, BRepBuilderAPI_MakeFace(occ_bspline_surface(*patch), 1e-9).Face())
    quiet_occ()
    writer = STEPControl_Writer()
    # our numbers are metres; OpenCASCADE's session unit is mm unless told otherwise
    saved = {k: Interface_Static.CVal_s(k) for k in ("xstep.cascade.unit", "write.step.unit")}
    Interface_Static.SetCVal_s("xstep.cascade.unit", "M")
    Interface_Static.SetCVal_s("write.step.unit", "M")
    Interface_Static.SetCVal_s("write.step.schema", "AP214IS")
    try:
        writer.Transfer(compound, STEPControl_AsIs)
        status = writer.Write(str(path))
    finally:
        for k, v in saved.items():
            Interface_Static.SetCVal_s(k, v)
    if status != IFSelect_RetDone:
        raise OSError(f"OpenCASCADE could not write {str(path)!r}")


def pack(patches, path: str) -> bytes:
    """The request `serve` reads: the patches and the file to write, as one ``.npz``."""
    arrays = {"path": np.array(str(path)), "count": np.array(len(patches))}
    for i, (cp, ku, kv, pu, pv) in enumerate(patches):
        arrays.update({f"cp{i}": cp, f"ku{i}": ku, f"kv{i}": kv, f"deg{i}": np.array([pu, pv])})
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def serve() -> int:
    """Import OpenCASCADE, print ``ready``, read one `pack` request from stdin, write the
    file and print ``done`` (or the error to stderr, exit status 1)."""
    try:
        import OCP.STEPControl  # noqa: F401
    except ImportError as err:
        print(f"OpenCASCADE not importable: {err}", file=sys.stderr)
        return 1
    print("ready", flush=True)
    try:
        data = np.load(io.BytesIO(sys.stdin.buffer.read()))
        patches = [(data[f"cp{i}"], data[f"ku{i}"], data[f"kv{i}"], *map(int, data[f"deg{i}"]))
                   for i in range(int(data["count"]))]  # fmt: skip
        write_step_file(patches, str(data["path"]))
    except Exception as err:  # noqa: BLE001 - reported to the parent, which writes it in process
        print(f"{type(err).__name__}: {err}", file=sys.stderr)
        return 1
    print("done", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(serve())
