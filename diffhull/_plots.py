"""The lines plan (body plan, profile, half-breadth plan, SAC and waterline) and a 3-D view."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._bspline import curve_points, surface_points
from ._offsets import default_waterlines, half_breadths


def _figure(**kwargs):
    """A figure outside pyplot: the caller's backend and pyplot state are left alone
    (a notebook keeps its inline backend), and nothing needs closing."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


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
    from ._sac import SAC_DEGREE, SAC_KNOTS
    from ._waterline import WL_DEGREE, WL_KNOTS

    p, s = hull.params, hull.surface
    tgt = hull.curve_params  # the curves' own targets: p's, or closure's corrected ones
    closed = any(float(getattr(tgt, n)) != float(getattr(p, n)) for n in ("displacement", "lcb", "awp", "lcf"))
    T, L = float(p.draught), float(p.lwl)
    u = np.linspace(0, 1, 200)
    v = np.linspace(0, 1, 400)
    fig = _figure(figsize=(16, 10), layout="constrained")
    gs = fig.add_gridspec(3, 3, width_ratios=[1.3, 1.3, 1.2], height_ratios=[1, 1, 1])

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
    yb = half_breadths(s, v, levels)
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
    a_s, m_s = _curve_panel(ax, hull.sac, SAC_KNOTS, SAC_DEGREE, t, "SAC", "area [m²]")
    ax.axvline(float(tgt.x_max), color="r", lw=0.8, ls=":", label=f"XMAX target {float(tgt.x_max):g} m")
    ax.axvline(m_s / a_s, color="g", lw=0.8, label=f"LCB {m_s / a_s:.4f} m (target {float(tgt.lcb):.4f})")
    ax.set_title(f"sectional area curve: Disp {a_s:.4f} m³ (target {float(tgt.displacement):.4f})")
    ax.legend(fontsize=7)

    ax = fig.add_subplot(gs[2, 1])
    a_w, m_w = _curve_panel(ax, hull.waterline, WL_KNOTS, WL_DEGREE, t, "waterline", "half-breadth [m]")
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
        fig.savefig(path, dpi=110)
    return fig


def plot_hull(hull, path: str | Path | None = None, *, n_u: int = 30, n_v: int = 80):
    """A 3-D view of both sides of the hull surface; saves a PNG when ``path`` is given."""
    s = hull.surface
    pts = surface_points(s, np.linspace(0, 1, n_u)[:, None], np.linspace(0, 1, n_v)[None, :])
    fig = _figure(figsize=(12, 5.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False  # the waterline is drawn over the surface
    for sign in (1, -1):
        ax.plot_surface(pts[..., 0], sign * pts[..., 1], pts[..., 2], color="0.75",
                        edgecolor="0.35", linewidth=0.2, shade=True)
    T = float(hull.params.draught)
    wl = half_breadths(s, np.linspace(0, 1, 200), np.array([T]))[:, 0]
    xw = surface_points(s, np.zeros(200), np.linspace(0, 1, 200))[:, 0]
    for sign in (1, -1):
        ax.plot(xw, sign * wl, T + 0 * xw, "c", lw=1.5, zorder=10)
    ranges = [np.ptp(pts[..., 0]), 2 * np.max(pts[..., 1]), np.ptp(pts[..., 2])]
    ax.set_box_aspect(ranges, zoom=1.5)
    ax.view_init(elev=-22, azim=-118)  # from below, off the starboard bow: the underwater body
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="hull surface (both sides), design waterline in cyan")
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
