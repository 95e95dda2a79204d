"""``jaxbez.sweep.run``: check the spec, resume the directory, run the chunks, summarise."""

from __future__ import annotations

import contextlib
import pathlib
import time
from typing import NamedTuple

from jaxbez.sweep import _store
from jaxbez.sweep._executors import make_executor
from jaxbez.sweep._figures import write_figures
from jaxbez.sweep._spec import SweepSpec
from jaxbez.sweep._summary import SUMMARY_COLUMNS, summarize
from jaxbez.sweep._work import check_cells

__all__ = ["SweepResult", "run"]


class SweepResult(NamedTuple):
    """What :func:`run` returns.

    Attributes:
        out: the sweep's directory.
        spec: the spec.
        summary: the per-cell DataFrame (:func:`jaxbez.sweep.summarize`).
        chunks_run: chunks computed by this call (the others were on disk).
        seconds: wall time of this call.
        figures: the figure files written.
    """

    out: pathlib.Path
    spec: SweepSpec
    summary: object
    chunks_run: int
    seconds: float
    figures: list


def _bar(spec: SweepSpec, done: int, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=spec.total, initial=done, desc="jaxbez sweep", unit="scen", smoothing=0.1)


def run(
    spec: SweepSpec,
    out,
    *,
    executor="local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    figures: bool = True,
) -> SweepResult:
    """Runs (or resumes) a sweep into the directory ``out``.

    Every cell is drawn and validated first; then the chunks that ``out`` does not
    hold yet are solved (one :func:`jaxbez.solve` per chunk, the compiled solver
    reused) and each is written as it finishes (``DIR/results.parquet``). Stopped at
    any point (Ctrl-C, a crash, ``kill -9``), the same call continues where it
    stopped: no chunk is lost or written twice, and the dataset equals that of an
    uninterrupted run (only the measured ``time_s`` differs).

    Args:
        spec: the :class:`SweepSpec`.
        out: the output directory (created; or an earlier run of the same spec).
        executor: ``"local"`` (this process), ``"dask"``, or an executor object
            (:class:`jaxbez.sweep.DaskExecutor` on a cluster of your own, kept open).
        workers: the dask executor's local worker processes (default 2).
        address: a dask scheduler address; ``None`` starts a local cluster.
        progress: one progress bar over the whole sweep (scenarios, solved/s, ETA).
        figures: write the figures (success against each axis, a heatmap).

    Returns:
        A :class:`SweepResult`; ``DIR/summary.csv`` holds its ``summary``.

    Raises:
        ValueError: a bad spec or cell (naming the axis and value), or ``out`` holds
            another sweep (naming what differs). Nothing is solved then.
    """
    if not isinstance(spec, SweepSpec):
        raise TypeError(f"spec must be a SweepSpec; got {type(spec).__name__}.")
    begin = time.perf_counter()
    check_cells(spec)
    _store.prepare(out, spec)
    out = pathlib.Path(out)
    done = _store.done_chunks(out)
    pending = [c for c in range(spec.num_chunks) if c not in done]
    done_rows = sum(min(spec.chunk_size, spec.total - c * spec.chunk_size) for c in done)
    bar = _bar(spec, done_rows, progress)
    solved = 0
    try:
        if isinstance(executor, str):
            context = make_executor(executor, address=address, workers=workers)
        else:
            context = contextlib.nullcontext(executor)
        with context as pool:
            for chunk, columns in pool.map(spec, pending):
                _store.write_part(out, chunk, columns)
                if bar is not None:
                    solved += int(columns["success"].sum())
                    rate = solved / max(bar.format_dict["elapsed"], 1e-9)
                    bar.set_postfix_str(f"solved {rate:.0f}/s", refresh=False)
                    bar.update(len(columns["cell"]))
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        left = spec.num_chunks - len(_store.done_chunks(out))
        print(
            f"jaxbez sweep: stopped, {left} of {spec.num_chunks} chunks left; "
            "run the same sweep again to resume."
        )
        raise
    if bar is not None:
        bar.close()
    summary = summarize(_store.read_results(out, list(SUMMARY_COLUMNS)), spec)
    summary.to_csv(out / _store.SUMMARY, index=False)
    files = write_figures(out, summary, spec) if figures else []
    return SweepResult(out, spec, summary, len(pending), time.perf_counter() - begin, files)
