"""The lines plan (body plan, profile, half-breadth plan, SAC and waterline) and a 3-D view."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._bspline import curve_points, surface_points
from ._offsets import _crossing_u, default_waterlines, half_breadths


def _figure(**kwargs):
    """A figure outside pyplot, on an Agg canvas: the caller's backend and pyplot state
    are left alone (a notebook keeps its inline backend), nothing needs closing, and
    `savefig` renders with Agg directly."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


_PNG = {"compress_level": 1}
"""PNG encoding: zlib level 1, quicker to write than PIL's default level 6 for files a
little larger (`benchmarks/cli_stages.py`)."""


def _curve_panel(ax, curve, knots, degree, t, label, ylabel):
    """A curve (SAC or waterline) and its control polygon; returns its area and moment."""
    from ._curves import area_and_moment

    cp = np.asarray(curve.control_points)
    pts = curve_points(knots, degree, cp, t)
    ax.plot(pts[:, 0], pts[:, 1], "k", label=label)
    ax.plot(cp[:, 0], cp[:, 1], "o--", color="0.6", ms=3, lw=0.7, label="control polygon")
    ax.set(xlabel="x [m]", ylabel=ylabel)
    return (float(q) for q in area_and_moment(cp, knots, degree))


def plot_lines(hull, path: str | Path | None = None, *, hydrostatics=None):
    """Lines plan of a `Hull` (as the paper's Figs. 8, 9, 12): body plan (aft stations
    left, fore stations right), profile, half-breadth plan, and the SAC and waterline
    curves with their targets. Saves a PNG when ``path`` is given; returns the
    `matplotlib.figure.Figure`, made outside pyplot (the backend is not touched)."""

    p, s = hull.params, hull.surface
    tgt = hull.curve_params  # the curves' own targets: p's, or closure's corrected ones
    closed = any(float(getattr(tgt, n)) != float(getattr(p, n)) for n in ("displacement", "lcb", "awp", "lcf"))
    T, L = float(p.draught), float(p.lwl)
    u = np.linspace(0, 1, 200)
    v = np.linspace(0, 1, 400)
    fig = _figure(figsize=(16, 10))
    gs = fig.add_gridspec(3, 3, width_ratios=[1.3, 1.3, 1.2], height_ratios=[1, 1, 1], left=0.045,
                          right=0.99, bottom=0.05, top=0.93, wspace=0.18, hspace=0.38)

    # profile: keel, deck edge, ends, waterline, station positions
    ax = fig.add_subplot(gs[0, :2])
    keel = surface_points(s, 0.0 * v, v)
    deck = surface_points(s, 1.0 + 0 * v, v)
    aft, fore = surface_points(s, u, 0 * u), surface_points(s, u, 1 + 0 * u)
    ax.plot(keel[:, 0], keel[:, 2], "k", label="centreline (keel)")
    ax.plot(deck[:, 0], deck[:, 2], "b", label="deckline")
    ax.plot(aft[:, 0], aft[:, 2], "k")
    ax.plot(fore[:, 0], fore[:, 2], "k")
    ax.axhline(T, color="c", lw=1, label=f"waterline T = {T:g} m")
    for xs in np.asarray(hull.stations.x):
        ax.axvline(xs, color="0.85", lw=0.5, zorder=0)
    ax.set(title="profile", xlabel="x [m]", ylabel="z [m]", aspect="equal")
    ax.legend(loc="lower center", fontsize=8)

    # half-breadth plan: waterlines and deck edge
    ax = fig.add_subplot(gs[1, :2])
    levels = default_waterlines(hull)
    levels = levels[levels < float(np.max(deck[:, 2]))]
    yb = half_breadths(s, v, levels, n_samples=201)  # bracketed, then Newton to round-off
    xb = surface_points(s, 0 * v, v)[:, 0]
    for k, z in enumerate(levels):
        style = dict(color="c", lw=1.5) if np.isclose(z, T) else dict(color="0.4", lw=0.7)
        ax.plot(xb, yb[:, k], **style)
    ax.plot(deck[:, 0], deck[:, 1], "b", label="deck edge")
    ax.plot([], [], "c", label="design waterline")
    ax.plot([], [], color="0.4", lw=0.7, label=f"waterlines every {T / 4:g} m")
    ax.set(title="half-breadth plan", xlabel="x [m]", ylabel="y [m]", aspect="equal")
    ax.legend(loc="lower center", fontsize=8)

    # body plan: aft stations on the left (mirrored), fore on the right
    ax = fig.add_subplot(gs[:2, 2])
    x_st = np.asarray(hull.stations.x)
    for i, vi in enumerate(np.asarray(hull.station_v)):
        c = surface_points(s, u, vi + 0 * u)
        sign = -1 if x_st[i] < L / 2 else 1
        ax.plot(sign * c[:, 1], c[:, 2], "k", lw=0.8)
    ax.axhline(T, color="c", lw=1)
    ax.axvline(0, color="0.5", lw=0.5)
    ax.set(title="body plan (aft | fore)", xlabel="y [m]", ylabel="z [m]", aspect="equal")

    # SAC and waterline with their targets
    t = np.linspace(0, 1, 300)
    ax = fig.add_subplot(gs[2, 0])
    a_s, m_s = _curve_panel(ax, hull.sac, hull.sac.knots, hull.sac.degree, t, "SAC", "area [m²]")
    ax.axvline(float(tgt.x_max), color="r", lw=0.8, ls=":", label=f"XMAX target {float(tgt.x_max):g} m")
    ax.axvline(m_s / a_s, color="g", lw=0.8, label=f"LCB {m_s / a_s:.4f} m (target {float(tgt.lcb):.4f})")
    ax.set_title(f"sectional area curve: Disp {a_s:.4f} m³ (target {float(tgt.displacement):.4f})")
    ax.legend(fontsize=7)

    ax = fig.add_subplot(gs[2, 1])
    a_w, m_w = _curve_panel(ax, hull.waterline, hull.waterline.knots, hull.waterline.degree, t, "waterline",
                            "half-breadth [m]")
    ax.axvline(m_w / a_w, color="g", lw=0.8, label=f"LCF {m_w / a_w:.4f} m (target {float(tgt.lcf):.4f})")
    ax.set_title(f"waterline: AWP {2 * a_w:.4f} m² (target {float(tgt.awp):.4f})")
    ax.legend(fontsize=7)

    ax = fig.add_subplot(gs[2, 2])
    ax.axis("off")
    if hydrostatics is not None:
        h = hydrostatics
        rows = [
            ("surface at T", "value", "target"),
            *([("(curve targets corrected by closure)", "", "")] if closed else []),
            ("displacement m³", f"{float(h.displacement):.4f}", f"{float(p.displacement):g}"),
            ("LCB m", f"{float(h.lcb):.4f}", f"{float(p.lcb):g}"),
            ("AWP m²", f"{float(h.awp):.4f}", f"{float(p.awp):g}"),
            ("LCF m", f"{float(h.lcf):.4f}", f"{float(p.lcf):g}"),
            ("KB m", f"{float(h.vcb):.4f}", ""),
            ("KMt m", f"{float(h.kmt):.4f}", ""),
            ("wetted area m²", f"{float(h.wetted_area):.3f}", ""),
            ("Cb / Cp / Cm", f"{float(h.cb):.3f} / {float(h.cp):.3f} / {float(h.cm):.3f}", ""),
        ]
        table = ax.table(cellText=rows, loc="center", cellLoc="left", edges="open")
        table.auto_set_font_size(False)
        table.set_fontsize(10)
        table.scale(1, 1.6)
    fig.suptitle(
        f"diffhull lines plan: LWL {L:g} m, T {T:g} m, {x_st.size} stations, "
        f"fit ≤ {float(np.max(np.asarray(hull.fits.max_distance))) * 1000:.2f} mm"
    )
    if path is not None:
        fig.savefig(path, dpi=110, pil_kwargs=_PNG)
    return fig


_VIEWS = (
    ("three-quarter bow view, from above", 38.0, 12.0),
    ("three-quarter stern view, from below", 218.0, -10.0),
)
"""`plot_hull`'s views: (title, azimuth from +x towards +y, elevation), in degrees."""

_COLOURS = {"bottom": (0.72, 0.22, 0.16), "topsides": (0.93, 0.93, 0.90), "deck": (0.80, 0.72, 0.58)}
"""Below the design waterline antifouling red, above it off-white, the deck sand."""


def _waterline_u(surface, v: np.ndarray, z: float, n_samples: int = 401) -> np.ndarray:
    """u where each iso-v curve rises through height ``z`` (`_offsets._crossing_u` on
    ``n_samples`` points): 0 where its keel is above ``z``, 1 where its deck edge is below."""
    return _crossing_u(surface, v, np.array([z], dtype=float), n_samples=n_samples)[0][:, 0]


def _shade(base, normals, light, half):
    """Lambert diffuse plus a Blinn-Phong highlight: the highlight's shape on the skin
    follows its curvature."""
    diffuse = np.clip(normals @ light, 0.0, 1.0)[..., None]
    spec = np.clip(normals @ half, 0.0, 1.0)[..., None] ** 12
    return np.clip(np.asarray(base) * (0.38 + 0.62 * diffuse) + 0.14 * spec, 0.0, 1.0)


def _hull_skin(hull, n_u: int, n_v: int):
    """The starboard surface on a grid whose rows are iso-u lines split at the design
    waterline (row ``i_wl`` lies on it) and whose columns include the stations: points
    ``(rows, cols, 3)``, outward unit normals, ``i_wl`` and the station columns."""
    s, T = hull.surface, float(hull.params.draught)
    station_v = np.asarray(hull.station_v, dtype=float)
    v = np.unique(np.concatenate([np.linspace(0.0, 1.0, n_v), station_v]))
    n_below = max(2, round(n_u * 0.55))
    uw = _waterline_u(s, v, T)
    t_b, t_a = np.linspace(0.0, 1.0, n_below), np.linspace(0.0, 1.0, n_u - n_below + 1)[1:]
    U = np.concatenate([uw[None] * t_b[:, None], uw[None] + (1.0 - uw[None]) * t_a[:, None]])
    V = np.broadcast_to(v[None], U.shape)
    P = surface_points(s, U, V)
    N = np.cross(surface_points(s, U, V, du=1), surface_points(s, U, V, dv=1))  # u up, v forward: outward
    return P, _unit(N), n_below - 1, np.searchsorted(v, station_v)


def _unit(a):
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-300)


def _hull_view(ax, skin, azimuth: float, elevation: float, inches: float):
    """One orthographic view of the closed hull (both sides, deck, end caps) from
    ``azimuth`` (degrees from +x towards +y) and ``elevation``, to be drawn ``inches``
    wide: hidden surfaces removed by back-face culling and depth order (painter's
    algorithm); the stations, design waterline and sheer line drawn on the grid edges
    they are, each in front of the faces beside it, as thin quads (one line width for
    the whole collection). Returns the view's extent (x0, x1, y0, y1) on the screen."""
    from matplotlib.collections import PolyCollection

    P, N, i_wl, st_cols = skin
    az, el = np.radians(azimuth), np.radians(elevation)
    eye = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # towards the viewer
    right = _unit(np.cross(-eye, [0.0, 0.0, 1.0]))
    up = np.cross(right, -eye)
    right = -right  # y >= 0 is starboard with x forward and z up: a left-handed frame
    light = _unit(eye + 0.4 * up + 0.15 * right)  # from just above the viewer
    half = _unit(light + eye)
    eps = 1e-9 * float(np.ptp(P[..., 0]))
    mirror = np.array([1.0, -1.0, 1.0])
    # each entry: (quads (k, 4, 3), colours (k, 3), depths (k,), line width in points or 0
    # for a face, antialiased)
    items = []

    def faces(quads, normals, base):
        front = normals @ eye > 1e-9
        depth = quads.mean(axis=-2) @ eye
        k = front.ravel()
        c = _shade(base, normals.reshape(-1, 3)[k], light, half)
        items.append((quads.reshape(-1, 4, 3)[k], c, depth.ravel()[k], 0.0, False))
        return front, depth

    def edges(a, b, front_1, depth_1, front_2, depth_2, colour, width):
        """Segments a–b between two rows of faces: seen where either face is, drawn
        just after the nearer of them."""
        seen = (front_1 | front_2).ravel()
        seg = np.stack([a, b, b, a], axis=-2).reshape(-1, 4, 3)[seen]
        depth = np.maximum(depth_1, depth_2).ravel()[seen] + eps
        items.append((seg, np.broadcast_to(colour, (len(seg), 3)), depth, width, True))

    rows = P.shape[0] - 1
    wet = np.arange(rows) < i_wl
    d0, d1 = P[-1, :-1], P[-1, 1:]
    deck = np.stack([d0, d1, d1 * mirror, d0 * mirror], axis=1)
    deck_front, deck_depth = faces(deck, _unit(np.cross(deck[:, 3] - deck[:, 0], deck[:, 1] - deck[:, 0])),
                                   _COLOURS["deck"])
    for side in (np.ones(3), mirror):
        Q, Nq = P * side, N * side
        quad = np.stack([Q[:-1, :-1], Q[1:, :-1], Q[1:, 1:], Q[:-1, 1:]], axis=2)  # (rows, cols, 4, 3)
        qn = _unit(Nq[:-1, :-1] + Nq[1:, :-1] + Nq[1:, 1:] + Nq[:-1, 1:])
        front, depth = np.zeros(qn.shape[:2], bool), np.zeros(qn.shape[:2])
        for part, colour in ((wet, _COLOURS["bottom"]), (~wet, _COLOURS["topsides"])):
            front[part], depth[part] = faces(quad[part], qn[part], colour)
        # stations: the column's edges, between the faces on either side of it
        pad_f = np.pad(front, ((0, 0), (1, 1)))
        pad_d = np.pad(depth, ((0, 0), (1, 1)), constant_values=-np.inf)
        for j in st_cols:
            edges(Q[:-1, j], Q[1:, j], pad_f[:, j], pad_d[:, j], pad_f[:, j + 1], pad_d[:, j + 1],
                  (0.25, 0.25, 0.25), 0.5)
        edges(Q[i_wl, :-1], Q[i_wl, 1:], front[i_wl - 1], depth[i_wl - 1], front[i_wl], depth[i_wl],
              (0.05, 0.15, 0.45), 1.6)
        edges(Q[-1, :-1], Q[-1, 1:], front[-1], depth[-1], deck_front, deck_depth, (0.1, 0.1, 0.1), 0.9)
    size = float(np.ptp(P[..., 0]))
    for j, outward in ((0, -1.0), (-1, 1.0)):  # end caps where the ends have breadth
        end = P[:, j]
        if np.max(end[:, 1]) <= 1e-6 * size:
            continue
        cap = np.stack([end[:-1], end[1:], end[1:] * mirror, end[:-1] * mirror], axis=1)
        cn = np.broadcast_to([outward, 0.0, 0.0], (rows, 3))
        for part, colour in ((wet, _COLOURS["bottom"]), (~wet, _COLOURS["topsides"])):
            faces(cap[part], cn[part], colour)

    quads, colours, depth, widths, smooth = zip(*items)
    counts = [len(q) for q in quads]
    order = np.argsort(np.concatenate(depth), kind="stable")  # far to near
    verts = np.concatenate(quads)
    verts = np.stack([verts @ right, verts @ up], axis=-1)
    extent = verts[..., 0].min(), verts[..., 0].max(), verts[..., 1].min(), verts[..., 1].max()
    # a segment (a, b, b, a) widened across itself to its width less the 0.4 pt edge
    edge = 0.4
    half_w = np.maximum(np.repeat(widths, counts) - edge, 0.0) / 144 * (extent[1] - extent[0]) / inches
    d = verts[:, 1] - verts[:, 0]
    n = np.stack([-d[:, 1], d[:, 0]], -1) * (half_w / np.maximum(np.linalg.norm(d, axis=-1), 1e-300))[:, None]
    verts = (verts + np.stack([n, n, -n, -n], axis=1))[order]
    colours = np.concatenate(colours)[order]
    ax.add_collection(PolyCollection(
        verts, facecolors=colours, edgecolors=colours, linewidths=edge,
        antialiaseds=np.repeat(smooth, counts)[order],
    ))
    return extent


def plot_hull(hull, path: str | Path | None = None, *, n_u: int = 36, n_v: int = 110):
    """The hull as a rendered solid (both sides, deck, transom), in a three-quarter bow
    view from above and a three-quarter stern view from below: orthographic, equal
    scales, the design waterline (dark blue) dividing the bottom (red) from the topsides,
    the stations and sheer line drawn on the skin, lit so that the shading and its
    highlights follow the curvature. ``n_u`` × ``n_v`` quads per side (u split at the
    waterline). Saves a PNG when ``path`` is given; returns the
    `matplotlib.figure.Figure`."""
    from matplotlib.lines import Line2D

    width, pad, gap, head = 12.0, 0.012, 0.3, 0.15  # inches, pad as a fraction of the width
    fig = _figure(figsize=(width, width * 0.5))
    skin = _hull_skin(hull, n_u, n_v)
    views = []
    for title, azimuth, elevation in _VIEWS:
        ax = fig.add_axes((0, 0, 1, 1))
        views.append((ax, title, _hull_view(ax, skin, azimuth, elevation, width * (1 - 2 * pad))))
    # the views stacked at one scale (metres per inch), the widest filling the width
    inner = width * (1 - 2 * pad)
    per_inch = max(x1 - x0 for _, _, (x0, x1, _, _) in views) / inner
    heights = [(y1 - y0) / per_inch for _, _, (_, _, y0, y1) in views]
    fig_h = head + sum(heights) + gap * len(views)
    fig.set_size_inches(width, fig_h)
    top = fig_h - head - gap
    for (ax, title, (x0, x1, y0, y1)), h in zip(views, heights):
        ax.set_position((pad, (top - h) / fig_h, 1 - 2 * pad, h / fig_h))
        cx = 0.5 * (x0 + x1)
        ax.set_xlim(cx - 0.5 * inner * per_inch, cx + 0.5 * inner * per_inch)
        ax.set_ylim(y0, y1)  # the same metres per inch as x: equal scales
        ax.set_axis_off()
        fig.text(pad, (top + 0.04) / fig_h, title, va="bottom", fontsize=10)
        top -= h + gap
    p = hull.params
    fig.text(
        pad, 1 - 0.06 / fig_h, f"diffhull hull: LWL {float(p.lwl):g} m, draught {float(p.draught):g} m, "
        f"{len(np.asarray(hull.station_v))} stations", va="top", fontsize=12,
    )
    fig.legend(
        handles=[Line2D([], [], color=(0.05, 0.15, 0.45), lw=1.6, label="design waterline"),
                 Line2D([], [], color=(0.25, 0.25, 0.25), lw=0.5, label="stations"),
                 Line2D([], [], color=(0.1, 0.1, 0.1), lw=0.9, label="sheer line")],
        loc="upper right", ncols=3, frameon=False, fontsize=9, bbox_to_anchor=(1 - pad, 1 - 0.02 / fig_h),
        borderaxespad=0.0,
    )
    if path is not None:
        fig.savefig(path, dpi=110, pil_kwargs=_PNG)
    return fig
