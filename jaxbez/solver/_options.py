"""Options declared once: a dataclass field with its default, range, reason and meaning.

Every hyperparameter of [`SolverConfig`][jaxbez.solver.SolverConfig] and of the solving
methods is an `option`; `check` validates an instance from those
declarations and `markdown_table` writes the reference table of the docs
(``docs/generated/options.md``, tested to be up to date), so a field is written in
one place only.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

__all__ = ["Bounds", "check", "markdown_table", "option"]


class Bounds(NamedTuple):
    """An interval of allowed values: ``low``, ``high`` and which ends belong to it.

    ``closed`` is ``"[]"``, ``"(]"``, ``"[)"`` or ``"()"``, as the interval is written.
    """

    low: float
    high: float
    closed: str = "[]"

    def __contains__(self, value) -> bool:
        above = value >= self.low if self.closed[0] == "[" else value > self.low
        below = value <= self.high if self.closed[1] == "]" else value < self.high
        return bool(above and below)

    def __str__(self) -> str:
        return f"{self.closed[0]}{_number(self.low)}, {_number(self.high)}{self.closed[1]}"


def _number(value) -> str:
    if isinstance(value, int) and abs(value) >= 10**4:
        exponent = math.log2(value + 1) if value > 0 else 0
        if exponent == int(exponent):
            return f"2**{int(exponent)} - 1"
        exponent = math.log2(value)
        if exponent == int(exponent):
            return f"2**{int(exponent)}"
        exponent = math.log10(value)
        if exponent == int(exponent):
            return f"10**{int(exponent)}"
    return f"{value:g}" if isinstance(value, float) else str(value)


def option(
    default,
    *,
    doc: str,
    bounds: Bounds | None = None,
    why: str = "",
    choices: tuple = (),
    host: bool = False,
):
    """A dataclass field with its declaration.

    Args:
        default: the default value (what the paper preset is solved with).
        doc: what the option means, with its unit (one or two sentences, Markdown).
        bounds: the allowed interval (numbers).
        why: why the interval ends where it does.
        choices: the allowed values (strings).
        host: only the host side reads it (the pool, the screen, the starts): it
            does not change the compiled code
            ([`SolverConfig.compiled`][jaxbez.solver.SolverConfig.compiled]).
    """
    metadata = dict(doc=doc, bounds=bounds, why=why, choices=tuple(choices), host=host)
    return dataclasses.field(default=default, metadata=metadata)


def _kind(field: dataclasses.Field) -> str:
    return field.type if isinstance(field.type, str) else field.type.__name__


def check(instance) -> None:
    """Validates every `option` field of a dataclass instance.

    Raises:
        ValueError: naming the field, the allowed values and why.
    """
    for field in dataclasses.fields(instance):
        if "doc" not in field.metadata:
            continue
        value, meta, name = getattr(instance, field.name), field.metadata, field.name
        kind = _kind(field)
        if kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"{name} must be True or False; got {value!r}.")
        elif kind == "str":
            if value not in meta["choices"]:
                raise ValueError(f"{name} must be one of {meta['choices']}; got {value!r}.")
        elif kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{name} must be an int in {meta['bounds']}; got {value!r}.")
            if value not in meta["bounds"]:
                raise ValueError(
                    f"{name} must be in {meta['bounds']} ({meta['why']}); got {value}."
                )
        elif kind == "float":
            number = isinstance(value, int | float) and not isinstance(value, bool)
            if not (number and math.isfinite(value) and value in meta["bounds"]):
                raise ValueError(
                    f"{name} must be a number in {meta['bounds']} ({meta['why']}); got {value!r}."
                )


def markdown_table(cls, *, prefix: str = "") -> str:
    """The reference table of a dataclass's `option` fields (Markdown).

    Columns: the option (with ``prefix``), its default, the allowed values and why,
    and its meaning.
    """
    lines = ["| option | default | allowed | meaning |", "|---|---|---|---|"]
    for field in dataclasses.fields(cls):
        meta = field.metadata
        if "doc" not in meta:
            continue
        default = field.default
        if hasattr(default, "name"):  # a method object: by its name
            shown = f"`{default.name!r}`"
        else:
            shown = f"`{default:g}`" if isinstance(default, float) else f"`{default!r}`"
        if meta["choices"]:
            allowed = ", ".join(f"`{c!r}`" for c in meta["choices"])
        elif meta["bounds"] is not None:
            allowed = f"`{meta['bounds']}`" + (f": {meta['why']}" if meta["why"] else "")
        else:
            allowed = "`True`, `False`" if _kind(field) == "bool" else ""
        host = " (host side: shares the compiled code)" if meta["host"] else ""
        lines.append(f"| `{prefix}{field.name}` | {shown} | {allowed} | {meta['doc']}{host} |")
    return "\n".join(lines) + "\n"
