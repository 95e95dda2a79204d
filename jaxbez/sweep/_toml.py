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


def _key(name: str) -> str:
    return name if name.replace("_", "").replace("-", "").isalnum() else _value(name)


def _table(document: dict, path: list[str]) -> list[str]:
    """A table's scalars, then its sub-tables (``[a.b]``), depth first."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in document.items() if not isinstance(v, dict)]
    for name, table in document.items():
        if isinstance(table, dict):
            inner = [*path, _key(name)]
            lines += ["", f"[{'.'.join(inner)}]", *_table(table, inner)]
    return lines


def dumps(document: dict) -> str:
    """TOML text of ``document``: scalars and lists at the top, then its tables, nested
    ones as ``[a.b]``.

    Examples:
        >>> print(dumps({"seed": 1, "solver": {"max_steps": 9, "method": {"name": "sqp"}}}))
        seed = 1
        <BLANKLINE>
        [solver]
        max_steps = 9
        <BLANKLINE>
        [solver.method]
        name = "sqp"
        <BLANKLINE>
    """
    return "\n".join(_table(document, [])) + "\n"
