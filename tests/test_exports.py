"""CAD/CFD exports read back by independent programs: OpenCASCADE (IGES, STEP) and trimesh (STL)."""

import csv

import jax
import numpy as np
import pytest
import scipy.optimize

import diffhull as dh

OCP = pytest.importorskip("OCP", reason="cadquery-ocp (the test extra) reads IGES and STEP")


def _occ_faces(path, kind):
    from OCP.BRep import BRep_Tool
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Reader
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    Interface_Static.SetCVal_s("xstep.cascade.unit", "MM")  # OCC's default: files are converted to mm
    reader = IGESControl_Reader() if kind == "iges" else STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    shape = reader.OneShape()
    faces = []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        face = TopoDS.Face(ex.Current())
        faces.append((face, BRep_Tool.Surface_s(face), BRepCheck_Analyzer(face).IsValid()))
        ex.Next()
    return faces, BRepCheck_Analyzer(shape).IsValid()


def _compare(occ_surface, ours, mirror=False):
    uu, vv = np.linspace(0, 1, 9), np.linspace(0, 1, 13)
    pts = np.asarray(ours.evaluate(uu[:, None], vv[None, :]))
    if mirror:
        pts = pts * np.array([1.0, -1.0, 1.0])
    got = np.array([[[c for c in (lambda P: (P.X(), P.Y(), P.Z()))(occ_surface.Value(u, v))] for v in vv] for u in uu])
    return np.max(np.abs(got / 1000.0 - pts))  # OCC works in mm: our metres arrive ×1000


@pytest.mark.parametrize("kind", ["iges", "step"])
def test_cad_export_read_by_opencascade(preset_hull, tmp_path, kind):
    path = tmp_path / ("hull.igs" if kind == "iges" else "hull.step")
    if kind == "iges":
        dh.write_iges(preset_hull.surface, path)
    else:
        dh.write_step(preset_hull.surface, path)
    faces, shape_valid = _occ_faces(path, kind)
    assert shape_valid
    assert len(faces) == 2  # starboard and its mirror image
    for k, (face, surf, valid) in enumerate(faces):
        assert valid
        assert surf.DynamicType().Name() == "Geom_BSplineSurface"
        assert surf.UDegree() == preset_hull.surface.degree_u and surf.VDegree() == preset_hull.surface.degree_v
        assert surf.NbUPoles() == preset_hull.surface.control_points.shape[0]
        assert surf.Bounds() == (0.0, 1.0, 0.0, 1.0)  # the U/V ranges were written and read
        assert _compare(surf, preset_hull.surface, mirror=(k == 1)) <= 1e-9


def test_iges_one_side_and_structure(patrol_hull, tmp_path):
    path = dh.write_iges(patrol_hull.surface, tmp_path / "one.igs", both_sides=False)
    lines = path.read_text().splitlines()
    assert all(len(line) == 80 for line in lines)
    sections = [line[72] for line in lines]
    assert sections == sorted(sections, key="SGDPT".index)  # Start, Global, Directory, Parameter, Terminate
    glob = "".join(line[:72].rstrip() for line in lines if line[72] == "G")
    assert glob.startswith("1H,,1H;,")  # the delimiters, as Hollerith strings
    fields = [None, None] + glob[len("1H,,1H;,"):].rstrip(";").split(",")  # 0-based: field n is [n - 1]
    assert fields[13] == "6" and fields[14] == "1HM"  # units flag 6 and name: metres
    assert fields[22] == "11"  # version flag 11: IGES 5.3
    faces, valid = _occ_faces(path, "iges")
    assert valid and len(faces) == 1


def test_stl_closed_outward_and_displacement(preset_hull, tmp_path):
    import trimesh

    path = dh.write_stl(preset_hull, tmp_path / "hull.stl")
    mesh = trimesh.load(path, file_type="stl")  # trimesh's reader, from the file
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # consistent winding with positive volume: the normals point outwards
    # and every normal points away from the centreplane on the sides
    side = np.abs(mesh.face_normals[:, 1]) > 0.9
    assert np.all(np.sign(mesh.face_normals[side, 1]) == np.sign(mesh.triangles_center[side, 1]))
    draught = float(preset_hull.params.draught)
    below = mesh.slice_plane([0.0, 0.0, draught], [0.0, 0.0, -1.0], cap=True)
    assert below.is_watertight
    disp = float(dh.hydrostatics(preset_hull).displacement)
    assert abs(below.volume - disp) <= 1e-3 * disp


def test_stl_file_is_trimesh_binary_stl_of_the_mesh(patrol_hull, tmp_path):
    """`write_stl` writes (without trimesh) what trimesh's exporter writes for `hull_mesh`."""
    import trimesh

    mesh = dh.hull_mesh(patrol_hull, n_u=12, n_v=40)
    ours = dh.write_stl(patrol_hull, tmp_path / "ours.stl", n_u=12, n_v=40).read_bytes()
    theirs = trimesh.exchange.stl.export_stl(mesh)
    row = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])
    assert len(ours) == len(theirs) == 84 + row.itemsize * len(mesh.faces)
    assert ours[80:84] == theirs[80:84]  # the triangle count
    a, b = np.frombuffer(ours[84:], row), np.frombuffer(theirs[84:], row)
    np.testing.assert_array_equal(a["vertices"], b["vertices"])
    np.testing.assert_allclose(a["normal"], b["normal"], atol=1e-6)
    assert not a["attr"].any()


def test_stl_resolution_is_settable(patrol_hull):
    coarse = dh.hull_mesh(patrol_hull, n_u=12, n_v=40)
    fine = dh.hull_mesh(patrol_hull, n_u=24, n_v=80)
    assert coarse.is_watertight and fine.is_watertight
    assert len(fine.faces) > 3 * len(coarse.faces)
    with pytest.raises(ValueError, match="n_u=1"):
        dh.hull_mesh(patrol_hull, n_u=1)


def test_offsets_table_on_the_surface(patrol_hull, tmp_path):
    path = dh.write_offsets(patrol_hull, tmp_path / "offsets.csv")
    with path.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0][0].startswith("station x [m]") and "waterline z [m]" in rows[0][0]
    z = np.array([float(c) for c in rows[0][1:]])
    x = np.array([float(r[0]) for r in rows[1:]])
    np.testing.assert_allclose(x, np.asarray(patrol_hull.stations.x), atol=1e-4)
    s, sv = patrol_hull.surface, np.asarray(patrol_hull.station_v)
    T = float(patrol_hull.params.draught)
    evaluate = jax.jit(lambda u, v: s.evaluate(u, v))  # one program for the many points of brentq
    checked = 0
    for i, row in enumerate(rows[1:]):
        for k, cell in enumerate(row[1:]):
            zk = z[k]
            zs = lambda u: float(evaluate(u, sv[i])[2]) - zk  # noqa: E731
            if cell == "":
                # the station does not reach this height (or starts above it)
                assert zs(0.0) > 0 or zs(1.0) < 0
                continue
            u = scipy.optimize.brentq(zs, 0.0, 1.0, xtol=1e-14)
            assert abs(float(cell) - float(evaluate(u, sv[i])[1])) <= 0.6e-4  # written to 0.1 mm
            checked += 1
    assert checked > 50
    # at the design waterline the offsets are the stations' analytic half-breadths, to the fit tolerance
    k = int(np.argmin(np.abs(z - T)))
    y_t = np.array([float(r[1 + k]) for r in rows[1:]])
    np.testing.assert_allclose(y_t, np.asarray(patrol_hull.stations.halfbreadth), atol=2e-3)
