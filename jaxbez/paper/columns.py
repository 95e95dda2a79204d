"""The tables of the paper's experiment: ``results.csv`` (and Parquet) and
``paths_<solver>.npz``, written from a `PaperResult`, and
read back (`load_paths`)."""

from __future__ import annotations

import csv
import pathlib

import numpy as np

from jaxbez import scenarios, verify
from jaxbez.paper.results import PaperResult
from jaxbez.solver import Status

__all__ = ["CSV_COLUMNS", "NPZ_FIELDS", "NPZ_KEYS", "load_paths", "write_paths", "write_tables"]


CSV_COLUMNS = (
    "scenario",
    "solver",
    "status",
    "success",
    "verified",
    "cost",
    "energy",
    "length",
    "iterations",
    "outer_iterations",
    "function_evaluations",
    "time_s",
    "min_separation",
    "margin_speed_min",
    "margin_speed_max",
    "margin_accel",
    "margin_airspace",
    "margin_separation",
    "worst_constraint",
    "worst_margin",
    "clearance_bound",
    "kinematic_bound",
    "cause",
)
"""Columns of ``results.csv``: ``success`` is the solver's own certified check,
``verified`` the independent one (what counts); ``iterations`` are inner iterations
for ``jax`` and scipy's ``nit`` otherwise; ``time_s`` is per scenario (for ``jax``
the batch's wall time divided by ``B``, compilation included); margins are
dimensionless (``>= 0`` holds); ``cause`` is empty for successes."""


NPZ_FIELDS = {
    "start": "p0",
    "start_velocity": "v0",
    "final": "pf",
    "final_velocity": "vf",
    "duration": "T",
    "min_speed": "f_min",
    "max_speed": "f_max",
    "max_accel": "s_max",
    "min_separation": "e_min",
    "radius": "radius",
    "centre": "centre",
}
"""The key of each [`Scenario`][jaxbez.scenarios.Scenario] field in ``paths_<solver>.npz``
(the paper's symbols), used by both `write_paths` and `load_paths`."""


_SHARED = ("min_speed", "max_speed", "max_accel", "min_separation", "radius", "centre")


NPZ_KEYS = ("ctrl", "success", *NPZ_FIELDS.values(), "separation")
"""Every key of ``paths_<solver>.npz`` (the degree is ``ctrl``'s)."""


def clearance_column(result: PaperResult) -> np.ndarray:
    """``(B,)`` the clearance bound (m); ``inf`` with one vehicle."""
    if result.clearance is None:
        return np.full(result.config.runs, np.inf)
    return np.asarray(result.clearance.bound)


def _rows(result: PaperResult):
    names = [name for name in verify.MARGINS if f"margin_{name}" in CSV_COLUMNS]  # the paper's
    bound = clearance_column(result)
    for name, run in result.runs.items():
        worst_index, worst = (np.asarray(x) for x in run.check.worst())
        for k in range(result.config.runs):
            yield dict(
                scenario=k,
                solver=name,
                status=Status(int(run.status[k])).name.lower(),
                success=bool(run.success[k]),
                verified=bool(run.verified[k]),
                cost=float(run.cost[k]),
                energy=float(run.energy[k]),
                length=float(run.length[k]),
                iterations=int(run.iterations[k]),
                outer_iterations=int(run.outer_iterations[k]),
                function_evaluations=int(run.function_evaluations[k]),
                time_s=float(run.time_s[k]),
                min_separation=float(run.check.min_separation[k]),
                **{f"margin_{m}": float(getattr(run.check, m)[k]) for m in names},
                worst_constraint=names[int(worst_index[k])],
                worst_margin=float(worst[k]),
                clearance_bound=float(bound[k]),
                kinematic_bound=float(result.kinematic[k]),
                cause=str(result.causes[name][k]),
            )


def write_tables(out: pathlib.Path, result: PaperResult) -> list[pathlib.Path]:
    rows = list(_rows(result))
    path = out / "results.csv"
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    files = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return files
    table = pa.Table.from_pydict({c: [r[c] for r in rows] for c in CSV_COLUMNS})
    pq.write_table(table, out / "results.parquet")
    return [*files, out / "results.parquet"]


def write_paths(out: pathlib.Path, result: PaperResult) -> list[pathlib.Path]:
    arrays = scenarios.to_arrays(result.scenarios, NPZ_FIELDS, shared=_SHARED)
    arrays.pop("degree")  # ctrl's shape gives it
    files = []
    for name, run in result.runs.items():
        path = out / f"paths_{name}.npz"
        np.savez(path, ctrl=run.ctrl, success=run.verified, **arrays)
        files.append(path)
    return files


def load_paths(path):
    """Reads a ``paths_<solver>.npz`` back: ``(scenarios, ctrl, success)``.

    Args:
        path: the file written by `write_paths`.

    Returns:
        The ``B`` scenarios rebuilt from the file alone, ``ctrl (B, m, n+1, d)`` (m)
        and ``success (B,)`` (verified when written).
    """
    with np.load(path) as data:
        degree = data["ctrl"].shape[-2] - 1
        scen = scenarios.from_arrays(data, NPZ_FIELDS, degree=degree, source=str(path))
        return scen, data["ctrl"], data["success"]
