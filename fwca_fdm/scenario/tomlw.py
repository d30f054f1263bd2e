"""Minimal TOML writer for the scenario subset (tables, arrays of tables, numbers, strings, lists)."""
from __future__ import annotations

import json


def _value(v, exact: bool = False) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v)) if exact else repr(round(v, 6))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x, exact) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x, exact)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(data: dict, *, exact: bool = False) -> str:
    """Serialise ``data``: scalars first, then tables, then arrays of tables.

    Floats are rounded to 6 decimals unless ``exact`` (shortest repr that reads back bit for bit).
    """
    lines = []
    tables, arrays = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{k} = {_value(v, exact)}")
    for k, v in tables:
        lines += ["", f"[{k}]"] + [f"{kk} = {_value(vv, exact)}" for kk, vv in v.items()]
    for k, items in arrays:
        for item in items:
            lines += ["", f"[[{k}]]"] + [f"{kk} = {_value(vv, exact)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"
