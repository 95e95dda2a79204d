"""``jaxbez.sweep.run``: check the spec, resume the directory, run the chunks, summarise."""

from __future__ import annotations

import contextlib
import itertools
import pathlib
import threading
import time
from typing import NamedTuple

from jaxbez.sweep import _store
from jaxbez.sweep._executors import LocalExecutor, make_executor
from jaxbez.sweep._figures import write_figures
from jaxbez.sweep._spec import SweepSpec
from jaxbez.sweep._stop import SweepInterrupted, stop_requests
from jaxbez.sweep._summary import SUMMARY_COLUMNS, summarize
from jaxbez.sweep._work import check_cells

__all__ = ["SweepResult", "run"]


class SweepResult(NamedTuple):
    """What [`run`][jaxbez.sweep.run] returns.

    Attributes:
        out: the sweep's directory.
        spec: the spec.
        summary: the per-cell DataFrame ([`jaxbez.sweep.summarize`][]).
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


class _Progress:
    """The sweep's bar: the scenarios written, plus those finished in the chunks in
    flight (reported from their threads by the local executor)."""

    def __init__(self, spec: SweepSpec, written: int, enabled: bool):
        self._bar = None
        if enabled:
            from tqdm.auto import tqdm

            self._bar = tqdm(
                total=spec.total, initial=written, desc="jaxbez sweep", unit="scen", smoothing=0.1
            )
        self._lock = threading.Lock()
        self._in_flight: dict[int, float] = {}
        self._written, self._solved = written, 0

    def running(self, chunk: int, scenarios: float) -> None:
        with self._lock:
            self._in_flight[chunk] = self._in_flight.get(chunk, 0.0) + scenarios
            self._show()

    def written(self, chunk: int, columns: dict) -> None:
        with self._lock:
            self._in_flight.pop(chunk, None)
            self._written += len(columns["cell"])
            self._solved += int(columns["success"].sum())
            self._show()

    def _show(self) -> None:
        if self._bar is None:
            return
        shown = min(self._bar.total, self._written + int(sum(self._in_flight.values())))
        rate = self._solved / max(self._bar.format_dict["elapsed"], 1e-9)
        self._bar.set_postfix_str(f"solved {rate:.0f}/s", refresh=False)
        self._bar.update(shown - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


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
    hold yet are solved (one [`jaxbez.solve`][] per chunk, the compiled solver
    reused) and each is written as it finishes (``DIR/results.parquet``). Stopped at
    any point (a signal, a crash, ``kill -9``), the same call continues where it
    stopped: no chunk is lost or written twice, and the dataset equals that of an
    uninterrupted run (only the measured ``time_s`` differs).

    SIGINT (Ctrl-C), SIGTERM and SIGUSR1 (what a cluster's scheduler sends at a time
    limit or a preemption) stop it cleanly when ``run`` is called from the main
    thread: the first lets no new chunk start, finishes and writes the chunks in
    flight, then raises [`SweepInterrupted`][jaxbez.sweep.SweepInterrupted]; a second stops at once,
    dropping the chunks in flight.

    Args:
        spec: the [`SweepSpec`][jaxbez.sweep.SweepSpec].
        out: the output directory (created; or an earlier run of the same spec).
        executor: ``"local"`` (this process), ``"dask"``, or an executor object
            ([`jaxbez.sweep.DaskExecutor`][] on a cluster of your own, kept open).
        workers: the dask executor's local worker processes (default 2).
        address: a dask scheduler address; ``None`` starts a local cluster.
        progress: one progress bar over the whole sweep (scenarios, solved/s, ETA),
            advancing as scenarios finish (by whole chunks on Dask).
        figures: write the figures (success against each axis, a heatmap).

    Returns:
        A [`SweepResult`][jaxbez.sweep.SweepResult]; ``DIR/summary.csv`` holds its ``summary``.

    Raises:
        ValueError: a bad spec or cell (naming the axis and value), or ``out`` holds
            another sweep (naming what differs). Nothing is solved then.
        SweepInterrupted: a signal stopped it (a ``KeyboardInterrupt``; its
            ``exit_code`` is ``128 +`` the signal's number).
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
    bar = _Progress(spec, done_rows, progress)
    if isinstance(executor, str):
        context = make_executor(executor, address=address, workers=workers)
    else:
        context = contextlib.nullcontext(executor)
    with stop_requests() as stop:
        try:
            with context as pool:
                chunks = itertools.takewhile(lambda _: not stop, pending)  # read lazily
                if isinstance(pool, LocalExecutor):
                    results = pool.map(spec, chunks, progress=bar.running)
                else:
                    results = pool.map(spec, chunks)
                for chunk, columns in results:
                    _store.write_part(out, chunk, columns)
                    bar.written(chunk, columns)
        except KeyboardInterrupt:  # Ctrl-C before the handlers, or a second signal
            bar.close()
            left = spec.num_chunks - len(_store.done_chunks(out))
            name = stop.signal_name or "SIGINT"
            raise SweepInterrupted(name, left, spec.num_chunks, dropped=True) from None
    bar.close()
    if stop:
        left = spec.num_chunks - len(_store.done_chunks(out))
        raise SweepInterrupted(stop.signal_name, left, spec.num_chunks, dropped=False)
    summary = summarize(_store.read_results(out, list(SUMMARY_COLUMNS)), spec)
    summary.to_csv(out / _store.SUMMARY, index=False)
    files = write_figures(out, summary, spec) if figures else []
    return SweepResult(out, spec, summary, len(pending), time.perf_counter() - begin, files)
