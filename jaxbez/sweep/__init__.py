"""Sweeps over initial conditions: chunked, resumable, local or on a Dask cluster.

A sweep ([`SweepSpec`][jaxbez.sweep.SweepSpec]) is a preset, a set of axes (a grid of values per
parameter and/or a Latin-hypercube or random design over ranges), scenarios per cell,
a seed policy (common random numbers by default) and a [`SolverConfig`][jaxbez.SolverConfig].
[`run`][jaxbez.sweep.run] solves it in fixed-size chunks, writes every finished chunk atomically to
a Parquet dataset (one row per scenario), resumes a stopped run, and writes a per-cell
summary ([`summarize`][jaxbez.sweep.summarize], Wilson intervals) and figures. ``jaxbez sweep`` is
its command line; ``docs/sweeps.md`` shows both.

Examples:
    >>> from jaxbez import sweep
    >>> spec = sweep.SweepSpec(
    ...     grid={"final_heading": [0, 90], "max_accel": [0.4, 0.8]}, per_cell=256, seed=1
    ... )
    >>> spec.num_cells, spec.total
    (4, 1024)
    >>> result = sweep.run(spec, "out/sweep")  # doctest: +SKIP
    >>> result.summary[["final_heading", "max_accel", "success_rate"]]  # doctest: +SKIP

The package's private modules: ``_spec`` (the spec, its cells and TOML form),
``_work`` (one chunk: draw, solve, rows), ``_store`` (the directory and its atomic
writes), ``_executors`` (local, Dask), ``_stop`` (the signals), ``_summary``,
``_figures`` and ``_engine``.
"""

from jaxbez.sweep._engine import SweepResult, run
from jaxbez.sweep._executors import EXECUTORS, DaskExecutor, LocalExecutor
from jaxbez.sweep._figures import write_figures
from jaxbez.sweep._spec import SweepSpec, default_chunk_size, load_spec
from jaxbez.sweep._stop import EXIT_CODES, SweepInterrupted
from jaxbez.sweep._store import read_paths, read_results
from jaxbez.sweep._summary import pooled, summarize
from jaxbez.sweep._work import chunk_scenarios

__all__ = [
    "EXECUTORS",
    "EXIT_CODES",
    "DaskExecutor",
    "LocalExecutor",
    "SweepInterrupted",
    "SweepResult",
    "SweepSpec",
    "chunk_scenarios",
    "default_chunk_size",
    "load_spec",
    "pooled",
    "read_paths",
    "read_results",
    "run",
    "summarize",
    "write_figures",
]
