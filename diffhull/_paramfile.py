"""Hull parameter files in TOML: a commented writer and a strict, validating reader."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np

from ._errors import ParameterError
from ._params import PROFILE_FIELDS, SCALAR_FIELDS, DesignOptions, HullParameters, Profile

FIELD_DOCS: dict[str, tuple[str, str, str]] = {
    "displacement": ("Disp", "m^3", "volume under the SAC (both sides)"),
    "lcb": ("LCB", "m", "x of the centroid of the SAC area"),
    "x_max": ("XMAX", "m", "x of the SAC maximum (its knot t = 0.5)"),
    "sac_angle_aft": ("alpha_I", "deg", "SAC tangent angle at x = 0 (rising forward)"),
    "sac_angle_fore": ("alpha_F", "deg", "SAC tangent angle at x = LWL (falling forward)"),
    "lwl": ("LWL", "m", "waterline length"),
    "awp": ("AWP", "m^2", "waterplane area (both sides)"),
    "lcf": ("LCF", "m", "x of the waterplane centroid"),
    "wl_angle_aft": ("alpha'_I", "deg", "waterline tangent angle at x = 0"),
    "wl_angle_fore": ("alpha'_F", "deg", "waterline tangent angle at x = LWL"),
    "draught": ("T", "m", "waterplane height above the baseline"),
    "sac_area_aft": ("A_0", "m^2", "sectional area at x = 0 (transom; 0 for a closed stern)"),
    "sac_area_fore": ("-", "m^2", "sectional area at x = LWL (0 for a closed bow)"),
    "wl_halfbreadth_aft": ("-", "m", "waterline half-breadth at x = 0"),
    "wl_halfbreadth_fore": ("-", "m", "waterline half-breadth at x = LWL"),
    "centreline": ("z_k(x)", "m", "keel height above the baseline"),
    "deadrise_angle": ("beta(x)", "deg", "dead-rise angle at the keel, from the horizontal"),
    "deckline_halfbreadth": ("y_d(x)", "m", "deck-edge half-breadth"),
    "deckline_height": ("z_d(x)", "m", "deck-edge height above the baseline"),
    "deck_angle": ("delta(x)", "deg", "station tangent angle at the deck edge (90 wall side, <90 flare, >90 tumblehome)"),
}

OPTION_FIELDS = tuple(f.name for f in dataclasses.fields(DesignOptions))


def _num(x: float) -> str:
    return repr(float(x))


def params_toml(params: HullParameters, options: DesignOptions | None = None, *, title: str = "") -> str:
    """A complete, commented TOML parameter file that `load_params` reads back exactly."""
    lines = [
        f"# diffhull hull parameters{': ' + title if title else ''}",
        "# Pérez & Clemente (CAD 43, 2011), Table 1. SI units, angles in degrees.",
        "# x runs forward from the aft end of the waterline (0 <= x <= lwl), y is the",
        "# half-breadth, z is up from the baseline; the waterplane is z = draught.",
        "# Edit and run:  diffhull design --params THIS_FILE.toml",
        "",
    ]
    for name in SCALAR_FIELDS:
        sym, unit, meaning = FIELD_DOCS[name]
        lines.append(f"{name} = {_num(getattr(params, name))}  # {sym} [{unit}] {meaning}")
    for name in PROFILE_FIELDS:
        sym, unit, meaning = FIELD_DOCS[name]
        prof = getattr(params, name)
        lines += [
            "",
            f"# {sym} [{unit}]: {meaning}. A smooth (C1 Hermite) curve through the points;",
            "# x are fractions of lwl (0 aft end, 1 fore end), strictly increasing; value in the unit.",
            f"[{name}]",
            f"x = [{', '.join(_num(v) for v in np.asarray(prof.x))}]",
            f"value = [{', '.join(_num(v) for v in np.asarray(prof.value))}]",
        ]
    if options is not None:
        lines += ["", "# Design options (static sizes and tolerances); any may be left out for its default.",
                  "[options]"]
        for name in OPTION_FIELDS:
            v = getattr(options, name)
            if isinstance(v, bool):
                text = str(v).lower()
            elif isinstance(v, tuple):
                text = f"[{', '.join(repr(float(x)) for x in v)}]"
            elif isinstance(v, str):
                text = f'"{v}"'
            else:
                text = repr(v)
            lines.append(f"{name} = {text}")
    return "\n".join(lines) + "\n"


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def parse_params(text: str, source: str = "<string>") -> tuple[HullParameters, DesignOptions]:
    """Parse a TOML parameter file; every error names the key, the value and what is allowed.

    Raises `ParameterError` listing all problems found (unknown, missing, wrongly typed
    or non-finite keys first; then the range rules of `diffhull.check`, parameters
    only). Does not run the design.
    """
    return _parse(text, source)[:2]


def _parse(text: str, source: str) -> tuple[HullParameters, DesignOptions, set[str]]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ParameterError(f"{source}: not valid TOML: {err}") from None
    errors: list[str] = []
    known = set(SCALAR_FIELDS) | set(PROFILE_FIELDS) | {"options"}
    for key in data:
        if key not in known:
            errors.append(f"unknown key {key!r}; allowed keys: {', '.join(SCALAR_FIELDS + PROFILE_FIELDS)}, [options]")
    values: dict = {}
    for name in SCALAR_FIELDS:
        unit = FIELD_DOCS[name][1]
        if name not in data:
            errors.append(f"missing key {name!r} ({FIELD_DOCS[name][2]}, {unit})")
            continue
        v = data[name]
        if not _is_number(v):
            errors.append(f"{name} = {v!r}: must be a number ({unit})")
        elif not math.isfinite(v):
            errors.append(f"{name} = {v!r}: must be finite ({unit})")
        else:
            values[name] = float(v)
    for name in PROFILE_FIELDS:
        if name not in data:
            errors.append(f"missing table [{name}] with keys x and value ({FIELD_DOCS[name][2]})")
            continue
        table = data[name]
        if not isinstance(table, dict):
            errors.append(f"{name} = {table!r}: must be a table [{name}] with keys x and value")
            continue
        for key in table:
            if key not in ("x", "value"):
                errors.append(f"unknown key '{name}.{key}'; allowed: x, value")
        parts = {}
        for key in ("x", "value"):
            if key not in table:
                errors.append(f"missing key {name}.{key}")
                continue
            arr = table[key]
            if not isinstance(arr, list) or not arr or not all(_is_number(a) for a in arr):
                errors.append(f"{name}.{key} = {arr!r}: must be a non-empty array of numbers")
            elif not all(math.isfinite(a) for a in arr):
                errors.append(f"{name}.{key} = {arr!r}: every entry must be finite")
            else:
                parts[key] = [float(a) for a in arr]
        if len(parts) == 2:
            if len(parts["x"]) != len(parts["value"]):
                errors.append(f"{name}: x has {len(parts['x'])} entries and value {len(parts['value'])}; must be equal")
            else:
                values[name] = Profile(parts["x"], parts["value"])
    opts = {}
    raw_opts = data.get("options", {})
    if not isinstance(raw_opts, dict):
        errors.append(f"options = {raw_opts!r}: must be a table [options]")
        raw_opts = {}
    defaults = DesignOptions()
    for key, v in raw_opts.items():
        if key not in OPTION_FIELDS:
            errors.append(f"unknown key 'options.{key}'; allowed: {', '.join(OPTION_FIELDS)}")
            continue
        want = type(getattr(defaults, key))
        if want is bool and not isinstance(v, bool):
            errors.append(f"options.{key} = {v!r}: must be true or false")
        elif want is int and (not isinstance(v, int) or isinstance(v, bool)):
            errors.append(f"options.{key} = {v!r}: must be an integer")
        elif want is float and not (_is_number(v) and math.isfinite(v)):
            errors.append(f"options.{key} = {v!r}: must be a finite number")
        elif want is str and not isinstance(v, str):
            errors.append(f"options.{key} = {v!r}: must be a string")
        elif want is tuple and not (isinstance(v, list) and all(_is_number(x) for x in v)):
            errors.append(f"options.{key} = {v!r}: must be an array of numbers")
        elif want is tuple:
            opts[key] = tuple(float(x) for x in v)
        else:
            opts[key] = float(v) if want is float else v
    if errors:
        raise ParameterError(f"{source}: " + "\n  ".join(["invalid parameter file:"] + errors))
    try:
        options = DesignOptions(**opts)
    except ValueError as err:
        raise ParameterError(f"{source}: invalid parameter file: {err}") from None
    params = HullParameters(**values)
    from ._rules import _parameter_problems

    problems = _parameter_problems(params, options)
    if problems:
        raise ParameterError(
            f"{source}: " + "\n  ".join(["parameters out of range:"] + [str(p) for p in problems])
        )
    return params, options, set(opts)


def load_params(path: str | Path) -> tuple[HullParameters, DesignOptions]:
    """Read a TOML parameter file (see `params_toml`); returns ``(params, options)``."""
    return _load(path)[:2]


def _load(path: str | Path) -> tuple[HullParameters, DesignOptions, set[str]]:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ParameterError(f"cannot read parameter file {str(path)!r}: {err.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"parameter file {str(path)!r} is not UTF-8 text") from None
    return _parse(text, str(path))
