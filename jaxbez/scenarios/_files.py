"""Scenario batches in files: the field-to-key map, ``.npz`` save and load."""

from __future__ import annotations

import pathlib
from collections.abc import Collection, Mapping

import numpy as np

from jaxbez.scenarios._fields import _DATA_FIELDS, _LIMIT_FIELDS, _OPTIONAL_FIELDS, _ZONE_FIELDS
from jaxbez.scenarios._scenario import Scenario

FIELDS = _DATA_FIELDS
"""The required data fields of a [`Scenario`][jaxbez.scenarios.Scenario], in pytree order
(``degree`` and ``separation`` are static)."""

LIMIT_FIELDS = _LIMIT_FIELDS
"""The optional airframe limits of a [`Scenario`][jaxbez.scenarios.Scenario] (leaves after
``FIELDS`` where present)."""

ZONE_FIELDS = _ZONE_FIELDS
"""The optional no-fly zone fields of a [`Scenario`][jaxbez.scenarios.Scenario] (all four or
none; leaves after the limits where present)."""


def to_arrays(
    scenario: Scenario, names: Mapping[str, str] | None = None, *, shared: Collection[str] = ()
) -> dict[str, np.ndarray]:
    """The fields of a batch as numpy arrays, for files: the one field-to-key map.

    Args:
        scenario: any batch shape.
        names: file key of each field (default: the field names).
        shared: fields to write once, without their batch axes, where every
            scenario of the batch has the same value ([`from_arrays`][jaxbez.scenarios.from_arrays]
            broadcasts them back); written whole where they differ.

    Returns:
        ``{key: array}`` for every field (the limits and zones where present), plus
        ``"degree"`` and ``"separation"`` (a string).
    """
    names = {} if names is None else names
    out = {}
    batch = len(scenario.batch_shape)
    for field in (*FIELDS, *scenario.optional):
        value = np.asarray(getattr(scenario, field))
        each = value.reshape(-1, *value.shape[batch:])
        if field in shared and batch and len(each) and np.all(each == each[0]):
            value = each[0]
        out[names.get(field, field)] = value
    out["degree"] = np.asarray(scenario.degree)
    out["separation"] = np.asarray(scenario.separation)
    return out


def from_arrays(
    arrays: Mapping[str, np.ndarray],
    names: Mapping[str, str] | None = None,
    *,
    degree: int | None = None,
    source: str = "the arrays",
) -> Scenario:
    """The inverse of [`to_arrays`][jaxbez.scenarios.to_arrays] (validated; shared fields broadcast
    back).

    Args:
        arrays: a mapping with one key per field (an ``np.load`` result works).
        names: file key of each field (default: the field names).
        degree: the curve degree, where ``arrays`` has no ``"degree"`` key.
        source: what to call ``arrays`` in error messages (e.g. a file name).

    A mapping without a ``"separation"`` key (files written before scenarios had one)
    gives spatial separation; one without an airframe limit's key, no such limit; one
    without the zone keys, no zones.
    """
    names = {} if names is None else names
    keys = {field: names.get(field, field) for field in FIELDS}
    missing = sorted(key for key in keys.values() if key not in arrays)
    if degree is None:
        if "degree" not in arrays:
            missing.append("degree")
        else:
            stored = np.asarray(arrays["degree"])
            if stored.shape or stored.dtype.kind not in "iu":
                raise ValueError(f"{source}: degree must be one int; got {stored!r}.")
            degree = int(stored)
    if missing:
        raise ValueError(f"{source} lacks scenario field(s) {missing}.")
    separation = np.asarray(arrays["separation"]) if "separation" in arrays else "spatial"
    if isinstance(separation, np.ndarray) and (separation.shape or separation.dtype.kind != "U"):
        raise ValueError(f"{source}: separation must be one string; got {separation!r}.")
    limits = {field: names.get(field, field) for field in _OPTIONAL_FIELDS}
    return Scenario(
        **{field: np.asarray(arrays[key]) for field, key in keys.items()},
        **{field: np.asarray(arrays[key]) for field, key in limits.items() if key in arrays},
        degree=degree,
        separation=separation,
    )


def save(path, scenario: Scenario) -> None:
    """Writes a scenario batch to ``.npz`` (SI units, one array per field)."""
    np.savez(pathlib.Path(path), **to_arrays(scenario))


def load(path) -> Scenario:
    """Reads a scenario batch written by [`save`][jaxbez.scenarios.save] (validated)."""
    with np.load(pathlib.Path(path)) as data:
        return from_arrays(data, source=str(path))
