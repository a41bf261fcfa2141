"""Offsets: half-breadths of the surface at given sections and waterline heights."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ._bspline import BSplineSurface, surface_points


def _crossing_u(
    surface: BSplineSurface, v: np.ndarray, z: np.ndarray, *, n_samples: int, newton: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """u where each iso-v curve first rises through each height z, and whether it does:
    ``(u, found)``, both ``(len(v), len(z))``.

    The crossing is bracketed on ``n_samples`` points of u, started by linear interpolation
    inside the bracket and refined by ``newton`` Newton steps on z(u) = z kept inside the
    bracket (to round-off, for the iso-curves' polynomial spans). A curve that starts at z
    (to 1e-12) crosses it at u = 0. Where there is no crossing, u is 0 if the curve starts
    above z and 1 if it stays below (its keel above, its deck edge below z)."""
    v = np.asarray(v, dtype=float)
    z = np.asarray(z, dtype=float)
    u = np.linspace(0.0, 1.0, n_samples)
    pts = surface_points(surface, u[:, None], v[None, :])  # (n_s, n_v, 3)
    zz = pts[..., 2]
    lo_u = np.zeros((v.size, z.size))
    hi_u = np.zeros((v.size, z.size))
    found = np.zeros((v.size, z.size), dtype=bool)
    starts_above = np.zeros((v.size, z.size), dtype=bool)
    for k, level in enumerate(z):
        above = zz >= level  # (n_s, n_v)
        first = np.argmax(above, axis=0)
        ok = above[first, np.arange(v.size)] & (first > 0)
        exact = above[0] & np.isclose(zz[0], level, rtol=0, atol=1e-12)
        i = np.where(ok, first, 1)
        lo_u[:, k] = u[i - 1]
        hi_u[:, k] = u[i]
        found[:, k] = ok | exact
        starts_above[:, k] = above[0]
        lo_u[exact, k] = hi_u[exact, k] = 0.0
    # linear start inside the bracket, then bracketed Newton
    vv = np.broadcast_to(v[:, None], found.shape)
    zl = surface_points(surface, lo_u, vv)[..., 2]
    zh = surface_points(surface, hi_u, vv)[..., 2]
    frac = np.where(zh > zl, (z[None] - zl) / np.where(zh > zl, zh - zl, 1.0), 0.0)
    uc = lo_u + np.clip(frac, 0, 1) * (hi_u - lo_u)
    for _ in range(newton):
        p = surface_points(surface, uc, vv)
        dz = surface_points(surface, uc, vv, du=1)[..., 2]
        step = np.where(np.abs(dz) > 0, (p[..., 2] - z[None]) / np.where(np.abs(dz) > 0, dz, 1.0), 0.0)
        uc = np.clip(uc - step, lo_u, hi_u)
    return np.where(found, uc, np.where(starts_above, 0.0, 1.0)), found


def half_breadths(
    surface: BSplineSurface, v: np.ndarray, z: np.ndarray, *, n_samples: int = 1001, newton: int = 4
) -> np.ndarray:
    """Half-breadth y where each iso-v curve first rises through each height z.

    Returns an array ``(len(v), len(z))``, NaN where the curve does not reach that
    height (below the keel or above the deck). The crossing is `_crossing_u`'s, bracketed
    on ``n_samples`` points of u and refined by ``newton`` Newton steps (to round-off).
    """
    v = np.asarray(v, dtype=float)
    uc, found = _crossing_u(surface, v, z, n_samples=n_samples, newton=newton)
    vv = np.broadcast_to(v[:, None], found.shape)
    y = surface_points(surface, uc, vv)[..., 1]
    out = np.full(found.shape, np.nan)
    out[found] = y[found]
    return out


def default_waterlines(hull) -> np.ndarray:
    """Heights every draught/4 from draught/4 up to the highest deck point, m."""
    T = float(hull.params.draught)
    top = float(np.max(np.asarray(hull.surface.control_points)[..., 2]))
    n = int(math.floor(top / (T / 4) + 1e-9))
    return (T / 4) * np.arange(1, max(n, 4) + 1)


def offsets(hull, waterlines=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets table of a `Hull`: ``(x of each station, waterline heights, y)``,
    ``y[i, k]`` the half-breadth of station i at height ``waterlines[k]`` (NaN where the
    station does not reach it), measured on the surface."""
    z = default_waterlines(hull) if waterlines is None else np.asarray(waterlines, dtype=float)
    v = np.asarray(hull.station_v)
    x = surface_points(hull.surface, np.zeros_like(v), v)[:, 0]
    return x, z, half_breadths(hull.surface, v, z)


def write_offsets(hull, path: str | Path, waterlines=None) -> Path:
    """Write `offsets` as CSV: station x [m] in the first column, one column per waterline
    height z [m] (the header), half-breadths y [m] to 0.1 mm; empty cells where a
    station does not reach that waterline."""
    x, z, y = offsets(hull, waterlines)
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["station x [m] \\ waterline z [m]"] + [f"{zk:.4f}" for zk in z])
        for xi, row in zip(x, y):
            w.writerow([f"{xi:.4f}"] + ["" if np.isnan(val) else f"{val:.4f}" for val in row])
    return path
