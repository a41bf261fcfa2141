"""IGES 5.3 export of B-spline surfaces as rational B-spline surface entities (type 128)."""

from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np

from ._bspline import BSplineSurface


def _real(x: float) -> str:
    """Shortest decimal that round-trips the float64, with a point and an E exponent."""
    s = repr(float(x))
    mant, _, exp = s.partition("e")
    if "." not in mant:
        mant += ".0"
    return mant + ("E" + exp if exp else "")


def _hollerith(s: str) -> str:
    return f"{len(s)}H{s}"


def _pack(tokens: list[str], width: int) -> list[str]:
    """Join tokens (each ending in its delimiter) into lines of at most ``width`` chars,
    breaking only between tokens."""
    lines, cur = [], ""
    for tok in tokens:
        if len(cur) + len(tok) > width:
            lines.append(cur)
            cur = ""
        cur += tok
    if cur:
        lines.append(cur)
    return lines


def mirrored(surface: BSplineSurface) -> BSplineSurface:
    """The port side: the surface reflected in the centreplane y = 0."""
    cp = np.asarray(surface.control_points).copy()
    cp[..., 1] *= -1
    return BSplineSurface(cp, surface.knots_u, surface.knots_v, surface.degree_u, surface.degree_v)


def _entity_128(surface: BSplineSurface) -> list[str]:
    cp = np.asarray(surface.control_points, dtype=float)
    ku, kv = np.asarray(surface.knots_u, float), np.asarray(surface.knots_v, float)
    n_u, n_v = cp.shape[:2]
    p, q = surface.degree_u, surface.degree_v
    # K1, K2 upper indices; M1, M2 degrees; PROP1-5: open, open, polynomial, non-periodic x2
    fields = ["128", str(n_u - 1), str(n_v - 1), str(p), str(q), "0", "0", "1", "0", "0"]
    fields += [_real(k) for k in ku] + [_real(k) for k in kv]
    fields += [_real(1.0)] * (n_u * n_v)
    for j in range(n_v):  # the first index (u) varies fastest
        for i in range(n_u):
            fields += [_real(c) for c in cp[i, j]]
    fields += [_real(ku[p]), _real(ku[-p - 1]), _real(kv[q]), _real(kv[-q - 1])]
    return [f + "," for f in fields[:-1]] + [fields[-1] + ";"]


def write_iges(
    surfaces: BSplineSurface | list[BSplineSurface],
    path: str | Path,
    *,
    both_sides: bool = True,
    labels: list[str] | None = None,
    now: datetime.datetime | None = None,
) -> Path:
    """Write surfaces to an IGES 5.3 file, units metres, each as entity 128 (form 0).

    With ``both_sides`` (default) each starboard surface is followed by its mirror
    image in y = 0, so the file holds the whole hull; otherwise only the surfaces
    given. Weights are 1 (PROP3 = 1, polynomial); U/V min/max are the knot
    vectors' clamped ends. Read back by OpenCASCADE in the tests.
    """
    if isinstance(surfaces, BSplineSurface):
        surfaces = [surfaces]
    path = Path(path)
    names = list(labels) if labels else [f"SURF{i + 1}" for i in range(len(surfaces))]
    ents, ent_labels = [], []
    for s, name in zip(surfaces, names):
        ents.append(s)
        ent_labels.append((name + "-SB")[:8] if both_sides else name[:8])
        if both_sides:
            ents.append(mirrored(s))
            ent_labels.append((name + "-PS")[:8])
    now = now or datetime.datetime.now()
    stamp = now.strftime("%Y%m%d.%H%M%S")
    max_coord = max(float(np.max(np.abs(np.asarray(s.control_points)))) for s in ents)

    start = ["diffhull hull surface (Perez & Clemente 2011): B-spline entities 128, m"]
    glob = [
        "1H,", "1H;", _hollerith("diffhull"), _hollerith(path.name), _hollerith("diffhull"),
        _hollerith("diffhull 0.1"), "32", "38", "6", "308", "15", _hollerith("diffhull"),
        "1.0", "6", _hollerith("M"), "1", "0.001", _hollerith(stamp), "1.0E-9",
        _real(max_coord), _hollerith("diffhull"), _hollerith("diffhull"), "11", "0",
        _hollerith(stamp),
    ]
    glob_tokens = [g + "," for g in glob[:-1]] + [glob[-1] + ";"]

    param_lines: list[str] = []
    directory: list[str] = []
    for k, (s, label) in enumerate(zip(ents, ent_labels)):
        de_seq = 2 * k + 1
        first = len(param_lines) + 1
        chunk = _pack(_entity_128(s), 64)
        param_lines += [f"{c:<64}{de_seq:>8}" for c in chunk]
        directory.append(
            f"{128:>8}{first:>8}{0:>8}{0:>8}{0:>8}{0:>8}{0:>8}{0:>8}{'00000000':>8}"
        )
        directory.append(
            f"{128:>8}{0:>8}{0:>8}{len(chunk):>8}{0:>8}{'':>8}{'':>8}{label:>8}{k + 1:>8}"
        )

    def section(lines, letter):
        return [f"{line:<72}{letter}{i + 1:>7}" for i, line in enumerate(lines)]

    out = (
        section(start, "S")
        + section(_pack(glob_tokens, 72), "G")
        + section(directory, "D")
        + section(param_lines, "P")
    )
    counts = {c: sum(1 for line in out if line[72] == c) for c in "SGDP"}
    term = f"S{counts['S']:>7}G{counts['G']:>7}D{counts['D']:>7}P{counts['P']:>7}"
    out.append(f"{term:<72}T{1:>7}")
    if any(len(line) != 80 for line in out):
        raise AssertionError("IGES record longer than 80 columns")  # a bug here, not bad input
    path.write_text("\n".join(out) + "\n", encoding="ascii")
    return path
