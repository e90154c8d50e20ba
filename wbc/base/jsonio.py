"""Strict JSON: no NaN or Infinity, which JSON does not have (browsers' JSON.parse and most
parsers refuse them)."""

from __future__ import annotations

import json
import math


def finite_or_null(value, bad: dict[str, str] | None = None, path: str = ""):
    """`value` with every non-finite float replaced by None; `bad`, if given, collects the
    path of each (e.g. "levels[0].residual_max") with its value."""
    if isinstance(value, float) and not math.isfinite(value):
        if bad is not None:
            bad[path] = repr(value)
        return None
    if isinstance(value, dict):
        return {k: finite_or_null(v, bad, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_null(v, bad, f"{path}[{i}]") for i, v in enumerate(value)]
    return value


def strict_json(data: dict) -> str:
    """JSON text of `data` (indented) where a non-finite figure is null and `non_finite` maps
    its path to its value (e.g. {"u_max_rad_s": "inf"}): null, with the reason."""
    bad: dict[str, str] = {}
    clean = finite_or_null(data, bad)
    if bad:
        clean["non_finite"] = bad
    return json.dumps(clean, indent=2, allow_nan=False)
