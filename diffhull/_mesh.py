"""A closed triangle mesh of the whole hull (both sides, deck, transom) for STL."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._bspline import BSplineSurface, surface_points


def _quads(a, b, c, d, flip=None):
    """Two triangles per quad (a, b, c, d), each index array of the same shape; split
    along a–c, or along b–d where ``flip`` (so that the port side mirrors the starboard)."""
    if flip is None:
        flip = np.zeros(np.shape(a), dtype=bool)
    t1 = np.where(flip[..., None], np.stack([a, b, d], -1), np.stack([a, b, c], -1)).reshape(-1, 3)
    t2 = np.where(flip[..., None], np.stack([b, c, d], -1), np.stack([a, c, d], -1)).reshape(-1, 3)
    return np.concatenate([t1, t2])


def _closed_mesh(surface_or_hull, n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (V, 3), faces (F, 3))`` of `hull_mesh`, in NumPy alone."""
    from ._hull import Hull

    surface = surface_or_hull.surface if isinstance(surface_or_hull, Hull) else surface_or_hull
    if not isinstance(surface, BSplineSurface):
        raise TypeError(f"expected a Hull or a BSplineSurface, got {type(surface).__name__}")
    for name, n in (("n_u", n_u), ("n_v", n_v)):
        if not isinstance(n, int) or n < 2:
            raise ValueError(f"{name}={n!r}; allowed: int >= 2")
    u = np.linspace(0.0, 1.0, n_u)
    v = np.linspace(0.0, 1.0, n_v)
    S = np.array(surface_points(surface, u[:, None], v[None, :]), dtype=float)  # (n_u, n_v, 3)
    scale = max(1.0, float(np.max(np.abs(S))))
    S[..., 1] = np.where(np.abs(S[..., 1]) <= 1e-9 * scale, 0.0, S[..., 1])
    P = S * np.array([1.0, -1.0, 1.0])
    # loop j: starboard keel → deck, then port deck → keel; indices into `verts`
    verts = np.concatenate([S.reshape(-1, 3), P.reshape(-1, 3)])
    sid = np.arange(n_u * n_v).reshape(n_u, n_v)
    pid = sid + n_u * n_v
    loop = np.concatenate([sid, pid[::-1]], axis=0)  # (2 n_u, n_v)
    k0 = np.arange(2 * n_u)
    k1 = np.roll(k0, -1)
    port = np.broadcast_to((k0 >= n_u)[:, None], (2 * n_u, n_v - 1))
    tube = _quads(loop[k0, :-1], loop[k1, :-1], loop[k1, 1:], loop[k0, 1:], port)
    i0, i1 = np.arange(n_u - 1), np.arange(1, n_u)
    aft = _quads(pid[i0, 0], pid[i1, 0], sid[i1, 0], sid[i0, 0])
    fore = _quads(sid[i0, -1], sid[i1, -1], pid[i1, -1], pid[i0, -1])
    faces = np.concatenate([tube, aft, fore])

    # merge vertices equal to 1e-8 m (the keel and a stem, on the centreplane)
    key = np.round(verts / _MERGE).astype(np.int64)
    order = np.lexsort(key.T[::-1])
    new = np.concatenate([[True], np.any(np.diff(key[order], axis=0) != 0, axis=1)])
    inverse = np.empty(len(verts), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    verts, faces = verts[order[new]], inverse[faces]
    # drop the triangles this collapsed: repeated corners, or thinner than 1e-8 m
    tri = verts[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=-1), axis=1)
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[distinct & (np.linalg.norm(cross, axis=1) > _MERGE * longest)]
    # a triangle lying in the centreplane (keel and stem meeting) comes with its mirror
    # image, the same vertices in the opposite order: a zero-thickness fin; drop both
    corners = np.ascontiguousarray(np.sort(faces, axis=1).astype(np.int64))
    n = np.int64(len(verts))
    if len(verts) < 2**21:  # one int64 key per face, n³ < 2⁶³
        key = (corners[:, 0] * n + corners[:, 1]) * n + corners[:, 2]
    else:
        key = corners.view(np.dtype((np.void, 24))).ravel()
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    faces = faces[counts[inverse.ravel()] == 1]
    used, faces = np.unique(faces, return_inverse=True)
    verts, faces = verts[used], faces.reshape(-1, 3)
    tri = verts[faces]
    if np.sum(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))) < 0:
        faces = faces[:, ::-1]  # the volume is positive with outward normals
    # closed and consistently wound: every directed edge once, its reverse once
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).astype(np.int64)
    n = np.int64(len(verts))
    directed = np.unique(edges[:, 0] * n + edges[:, 1]).size == len(edges)
    _, counts = np.unique(np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1]),
                          return_counts=True)  # fmt: skip
    if not (directed and np.all(counts == 2)):
        raise ValueError(
            "the hull mesh is not closed: the surface's ends or keel do not meet the "
            "centreplane/deck as a symmetric starboard hull surface should"
        )
    return verts, faces


_MERGE = 1e-8  # m: vertices closer merge, triangles thinner are dropped


def hull_mesh(surface_or_hull, *, n_u: int = 48, n_v: int = 240):
    """The closed solid bounded by the surface, its mirror image, the deck and the ends.

    The starboard surface (u keel → deck, v aft → fore) is sampled on an ``n_u × n_v``
    grid of parameters; each iso-v section and its mirror image form a closed loop
    (keel, starboard side, deck edge, port side), consecutive loops are joined by
    quads, and the end loops are closed by flat caps (the transom; at a stem the cap
    collapses to a line and vanishes). The deck is flat across, at the deck edge.
    Vertices within 1e-8 m (the keel and a stem on the centreplane) are merged and the
    degenerate triangles they leave are dropped, as are triangle pairs lying in the
    centreplane back to back. Returns a ``trimesh.Trimesh`` with outward normals;
    raises ``ValueError`` if the result is not closed and consistently wound.
    """
    import trimesh

    verts, faces = _closed_mesh(surface_or_hull, n_u, n_v)
    return trimesh.Trimesh(verts, faces, process=False)


def write_stl(surface_or_hull, path: str | Path, *, n_u: int = 48, n_v: int = 240) -> Path:
    """Write `hull_mesh` as a binary STL file (metres; float32 unit normals and vertices)."""
    path = Path(path)
    verts, faces = _closed_mesh(surface_or_hull, n_u, n_v)
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    rows = np.zeros(len(faces), dtype=[("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])
    rows["normal"], rows["vertices"] = normal, tri
    header = b"diffhull hull mesh, metres".ljust(80, b" ")
    path.write_bytes(header + np.uint32(len(faces)).tobytes() + rows.tobytes())
    return path
