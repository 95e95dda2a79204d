"""One chunk of a sweep: its scenarios, its solve, its rows (what a worker runs)."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import pathlib
import time

import numpy as np

from jaxbez import scenarios, tables
from jaxbez._cache import compilation_cache_directory, enable_compilation_cache
from jaxbez._threads import SPLIT_ELEMENTS, factorisation_guard
from jaxbez.scenarios import Scenario
from jaxbez.solver import Solution, solve
from jaxbez.sweep._spec import SweepSpec

__all__ = ["PATHS_KEY", "check_cells", "chunk_rows", "chunk_scenarios", "path_columns", "run_chunk"]

# The entry of `run_chunk`'s columns that holds the chunk's paths (`SweepSpec.store_paths`).
PATHS_KEY = "__paths__"


# Scalar scenario fields with a derivative column (`SweepSpec.sensitivities`).
SENSITIVITY_FIELDS = ("duration", "min_speed", "max_speed", "max_accel", "min_separation", "radius")


@functools.lru_cache(maxsize=2)
def _batch(path: str, modified: float) -> Scenario:
    return scenarios.load(path)


def cell_scenarios(spec: SweepSpec, cell: int, params: dict) -> Scenario:
    """The ``per_cell`` scenarios of cell ``cell`` (its parameters ``params``); for a
    sweep over a saved batch, the batch."""
    if spec.scenarios is not None:
        return _batch(spec.scenarios, pathlib.Path(spec.scenarios).stat().st_mtime)
    return scenarios.generate(
        spec.cell_seed(cell), spec.per_cell, spec.preset, **spec.overrides, **params
    )


def check_cells(spec: SweepSpec) -> None:
    """Draws every cell once: a cell whose scenarios fail validation is a ValueError.

    The message names the cell's axes and values and the validation's own reason.
    """
    for cell, params in enumerate(spec.cells()):
        try:
            cell_scenarios(spec, cell, params)
        except ValueError as error:
            values = ", ".join(f"{k}={v!r}" for k, v in params.items()) or "no axes"
            raise ValueError(f"cell {cell} ({values}): {error}") from None


def chunk_scenarios(spec: SweepSpec, chunk: int):
    """``(scenarios, cell, index)`` of chunk ``chunk``: its rows of the cell-major order.

    Row ``r`` of the sweep is scenario ``r % per_cell`` of cell ``r // per_cell``. The
    rows are gathered on the host (numpy) and validated once, as one batch: eager JAX
    ops would compile for every new slice shape.
    """
    begin = chunk * spec.chunk_size
    rows = np.arange(begin, min(begin + spec.chunk_size, spec.total))
    cell, index = np.divmod(rows, spec.per_cell)
    cells = spec.cells()
    parts = []
    for c in np.unique(cell):
        drawn = cell_scenarios(spec, int(c), cells[int(c)])
        names = (*scenarios.FIELDS, *drawn.optional)  # the limits and zones too
        parts.append({name: np.asarray(getattr(drawn, name))[index[cell == c]] for name in names})
    fields = scenarios.concatenate_fields(parts)
    return Scenario(**fields, degree=drawn.degree, separation=drawn.separation), cell, index


def chunk_rows(spec, chunk, scen, cell, index, solution: Solution, seconds: float) -> dict:
    """The dataset's columns for one solved chunk (numpy arrays, one entry per scenario).

    Where the row comes from (``chunk``, ``cell``, ``index``, ``seed``), the cell's axes
    that are not scenario fields, [`jaxbez.tables.columns`][] (less its batch
    position ``scenario``) and ``time_s``.
    """
    cells = spec.cells()
    columns = dict(
        chunk=np.full(len(cell), chunk, np.int32),
        cell=cell.astype(np.int32),
        index=index.astype(np.int32),
        seed=np.array([spec.cell_seed(int(c)) for c in cell], np.int64),
    )
    for axis in spec.axes:
        if axis not in tables.SCENARIO_COLUMNS:
            columns[axis] = np.array([cells[int(c)][axis] for c in cell], np.float64)
    results = tables.columns(scen, solution)
    del results["scenario"]
    columns.update(results)
    if spec.sensitivities:
        columns.update(_sensitivity_columns(scen, solution, spec.solver))
    columns["time_s"] = np.full(len(cell), seconds / len(cell))
    return columns


def _sensitivity_columns(scen: Scenario, solution: Solution, config) -> dict:
    """``derivative_status`` (names) and ``dcost_d_<field>`` of the scalar fields."""
    from jaxbez.solver import Derivative, derivative_status, sensitivity

    # One slot of the solver's large factorisations (jaxbez._threads): not beside another
    # chunk's batched Cholesky either.
    with factorisation_guard(SPLIT_ELEMENTS):
        codes = np.asarray(derivative_status(scen, solution, config=config))
        grads = sensitivity(scen, solution, config=config)
    out = {"derivative_status": np.array([Derivative(int(c)).name for c in codes], object)}
    for name in SENSITIVITY_FIELDS:
        out[f"dcost_d_{name}"] = np.asarray(getattr(grads, name), np.float64)
    return out


def path_columns(chunk: int, cell, index, solution: Solution) -> dict:
    """The paths dataset's columns of one chunk: keys and the flattened control points."""
    ctrl = np.asarray(solution.ctrl, np.float64)
    return dict(
        chunk=np.full(len(cell), chunk, np.int32),
        cell=np.asarray(cell, np.int32),
        index=np.asarray(index, np.int32),
        ctrl=ctrl.reshape(len(ctrl), -1),
        shape=ctrl.shape[1:],
    )


def run_chunk(spec: SweepSpec, chunk: int, progress=None, cache: str | None = None) -> dict:
    """Draws, solves and tabulates chunk ``chunk`` of ``spec`` (the unit of work).

    ``progress``, if given, is called with ``(chunk, scenarios)`` as the chunk's
    scenarios finish (fractions: a scenario's starts finish one by one). ``cache``: a
    compilation cache directory for a worker process that has none yet (the driver's:
    every worker then compiles the solver once per machine, not once per process).

    Returns:
        The chunk's columns (`chunk_rows`); ``time_s`` is the chunk's wall time
        (draw and solve) divided by its rows. With ``spec.store_paths``, the entry
        ``PATHS_KEY`` holds `path_columns`.
    """
    if cache is not None and compilation_cache_directory() is None:
        with contextlib.suppress(OSError):  # a directory this machine cannot write
            enable_compilation_cache(cache)
    begin = time.perf_counter()
    scen, cell, index = chunk_scenarios(spec, chunk)
    config = dataclasses.replace(spec.solver, progress=False)
    report = None
    if progress is not None:

        def report(runs):
            progress(chunk, runs / config.num_starts)

    solution = solve(scen, config=config, on_progress=report)
    rows = chunk_rows(spec, chunk, scen, cell, index, solution, time.perf_counter() - begin)
    if spec.store_paths:
        rows[PATHS_KEY] = path_columns(chunk, cell, index, solution)
    return rows
