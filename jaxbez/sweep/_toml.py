"""The resolved sweep spec as TOML: a writer for the few types a spec holds (``tomllib`` reads)."""

from __future__ import annotations

import math

__all__ = ["dumps"]


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        return f'"{escaped}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} to TOML.")


def dumps(document: dict) -> str:
    """TOML text of ``document``: scalars and lists at the top, then one level of tables.

    Examples:
        >>> print(dumps({"seed": 1, "grid": {"max_accel": [0.4, 0.8]}}))
        seed = 1
        <BLANKLINE>
        [grid]
        max_accel = [0.4, 0.8]
        <BLANKLINE>
    """
    lines = [f"{k} = {_value(v)}" for k, v in document.items() if not isinstance(v, dict)]
    for name, table in document.items():
        if isinstance(table, dict):
            lines += ["", f"[{name}]"]
            lines += [f"{k} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"
