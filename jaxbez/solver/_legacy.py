"""Helpers of [`SolverConfig`][jaxbez.solver.SolverConfig]'s document form: dotted keys as nested
tables (`nested`), and the options of earlier versions (``inner=``, the removed
methods, the flat keys that moved into the methods; `legacy`, read with a
DeprecationWarning)."""

from __future__ import annotations

import warnings

__all__ = ["DROPPED", "INNER", "MOVED", "REMOVED", "legacy", "nested"]

# What the deprecated ``inner=`` keyword named, and the removed methods.
INNER = {"gauss-newton": "augmented-lagrangian", "sqp": "sqp"}
REMOVED = {
    "newton": "inner='newton' was removed (slower than the default on every measured "
    "workload); use the default method, or method='sqp' for fewer iterations.",
    "lbfgs": "inner='lbfgs' was removed (slower than the default on every measured "
    "workload); use the default method.",
}
# Fields that moved into the methods (the document form's old flat keys), and removed
# fields that never changed a result of the remaining methods.
MOVED = {
    "augmented-lagrangian": (
        "max_outer",
        "inner_steps",
        "penalty_growth",
        "decrease_ratio",
        "penalty_max",
        "multiplier_max",
    ),
    "sqp": ("qp_iterations", "candidate_rows"),
}
DROPPED = ("linesearch", "lbfgs_memory", "active_set_passes")


def nested(document: dict) -> dict:
    """Dotted keys (``method.inner.max_backtracking``) as nested tables."""
    out: dict = {}
    for key, value in document.items():
        *parents, last = key.split(".")
        table = out
        for part in parents:
            inner = table.setdefault(part, {})
            if isinstance(inner, str):  # a method given by name, then its options
                inner = table[part] = {"name": inner}
            table = inner
        if isinstance(table.get(last), dict) and isinstance(value, str):
            table[last]["name"] = value
        else:
            table[last] = value
    return out


def legacy(document: dict) -> dict:
    """Pops the flat keys of earlier versions: their method's options (and ``name``)."""
    found = {key: document.pop(key) for key in (*DROPPED, "inner") if key in document}
    moved = {key: document.pop(key) for keys in MOVED.values() for key in keys if key in document}
    backtracking = document.pop("max_backtracking", None)
    if not found and not moved and backtracking is None:
        return {}
    given = sorted([*found, *moved, *(["max_backtracking"] if backtracking is not None else [])])
    warnings.warn(
        f"solver option(s) {given} are deprecated: a method's options are its own "
        f"(method.<option>); {list(DROPPED)} are gone.",
        DeprecationWarning,
        stacklevel=3,
    )
    inner = found.get("inner", "gauss-newton")
    if inner in REMOVED:
        raise ValueError(REMOVED[inner])
    name = INNER.get(inner, inner)
    options = {k: v for k, v in moved.items() if k in MOVED.get(name, ())}
    if name == "sqp" and "penalty_max" in moved:
        options["max_weight"] = moved["penalty_max"]  # the SQP read it as the weight's cap
    if backtracking is not None:
        if name == "sqp":
            options["max_backtracking"] = backtracking
        else:
            options["inner"] = {"max_backtracking": backtracking}
    return {"name": name, **options}
