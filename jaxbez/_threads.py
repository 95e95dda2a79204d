"""Threads for compiled calls: one executor per solve, and a watchdog against silent hangs.

XLA runs one compiled call on about one core, so jaxbez runs independent calls (the
pool's lane groups, padded chunks of a batch) at once on threads: one
`Executor` per solve, with one thread per CPU (`worker_count`).

Two compiled calls at once can deadlock XLA's CPU runtime (jaxlib 0.10): a batched
Cholesky or symmetric eigendecomposition whose batch is large enough is split over
XLA's intra-op thread pool (one thread per CPU) by the LAPACK kernel, which then waits
for the pieces on the pool thread it runs on; when every pool thread is such a waiting
call, no piece ever runs (every thread asleep, no error;
``experiments/repro_xla_hang.py``, ``docs/devnotes.md``). Two guards:

* `factorisation_guard`: a call whose factorisations may be split (a batch of
  `SPLIT_ELEMENTS` matrix elements or more) runs with at most ``cpu_threads() -
  1`` such calls at once in the process, so that one pool thread stays free for the
  pieces; smaller calls (the paper preset's) run freely;
* every wait on a compiled call is watched (`wait_all`): a call that makes no
  progress, measured as no CPU time used by the whole process, for
  `watchdog_seconds` raises `HangError` naming the kernel and the
  workaround instead of waiting forever. The executor's threads are daemon threads, so
  that a process whose call wedged can still exit.

Environment:
    ``JAXBEZ_THREADS``: threads for compiled calls (default: the CPUs this process
    may use; ``1`` runs one compiled call at a time, the workaround for a hang).
    ``JAXBEZ_WATCHDOG_SECONDS``: seconds without progress before `HangError`
    (default 300; ``0`` turns the watchdog off).
"""

from __future__ import annotations

import contextlib
import functools
import os
import queue
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future
from concurrent.futures import wait as _wait

__all__ = [
    "SPLIT_ELEMENTS",
    "Executor",
    "HangError",
    "cpu_threads",
    "factorisation_guard",
    "wait_all",
    "watchdog_seconds",
    "worker_count",
]

THREADS_VARIABLE = "JAXBEZ_THREADS"
WATCHDOG_VARIABLE = "JAXBEZ_WATCHDOG_SECONDS"
DEFAULT_WATCHDOG_SECONDS = 300.0
# CPU seconds the process must use per second of waiting to count as progress: far
# above what a waiting thread polls away, far below one core compiling or computing.
_PROGRESS_RATE = 0.01


# A batched factorisation of fewer matrix elements than this is never split over XLA's
# pool (jaxlib 0.10.2, 2 CPUs: (110, 18, 18) and (4, 100, 100) were split and hung,
# (102, 18, 18) and (3, 100, 100) were not; experiments/repro_xla_hang.py).
SPLIT_ELEMENTS = 2**15


class HangError(RuntimeError):
    """A compiled call made no progress (no CPU time used) for the watchdog's time.

    Raised instead of waiting forever on a deadlocked XLA call; the message names the
    kernel. Workaround: ``JAXBEZ_THREADS=1`` (one compiled call at a time).
    ``JAXBEZ_WATCHDOG_SECONDS`` sets the time (default 300 s; ``0``: no watchdog).
    """


def cpu_threads() -> int:
    """The CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _positive(name: str, text: str, kind):
    try:
        value = kind(text)
    except ValueError:
        value = -1
    if value < 0 or (kind is int and value < 1):
        raise ValueError(
            f"{name} must be a {'positive int' if kind is int else 'number >= 0'}; got {text!r}."
        )
    return value


def worker_count() -> int:
    """Threads for compiled calls: ``JAXBEZ_THREADS``, else `cpu_threads`."""
    text = os.environ.get(THREADS_VARIABLE, "").strip()
    return _positive(THREADS_VARIABLE, text, int) if text else cpu_threads()


def watchdog_seconds() -> float:
    """Seconds without progress before `HangError` (``0``: never)."""
    text = os.environ.get(WATCHDOG_VARIABLE, "").strip()
    return _positive(WATCHDOG_VARIABLE, text, float) if text else DEFAULT_WATCHDOG_SECONDS


@functools.lru_cache(maxsize=1)
def _split_slots() -> threading.BoundedSemaphore:
    return threading.BoundedSemaphore(max(1, cpu_threads() - 1))


def factorisation_guard(elements: int):
    """A context for a compiled call whose largest batched factorisation (Cholesky,
    eigendecomposition) has ``elements`` matrix elements in all.

    From `SPLIT_ELEMENTS` on, it holds one of ``cpu_threads() - 1`` process-wide
    slots (at least one) for the call's duration; below, it does nothing.
    """
    if elements < SPLIT_ELEMENTS:
        return contextlib.nullcontext()
    return _split_slots()


def _hang_message(kernel: str, seconds: float) -> str:
    stalled = (
        f"jaxbez: the compiled call {kernel!r} made no progress for {seconds:g} s (the "
        "process used no CPU time): XLA's CPU runtime appears to be deadlocked"
    )
    report = (
        " Please report it with your jax and jaxlib versions. "
        f"({WATCHDOG_VARIABLE} sets this watchdog's time; 0 turns it off.)"
    )
    if worker_count() == 1:  # one call at a time already: the deadlock is inside one call
        return (
            f"{stalled} inside one call ({THREADS_VARIABLE} is 1), which it has been seen "
            "to do when one compiled call runs two batched factorisations at once (the "
            "SQP method on instances of 16 vehicles or more, several lanes per group). "
            "Workaround: the default method, or group_size=1 (one instance per call)." + report
        )
    return (
        f"{stalled}, which it has been seen to do when several compiled calls run at once "
        f"on threads. Workaround: set the environment variable {THREADS_VARIABLE}=1 (one "
        "compiled call at a time; slower) and run again; if it comes back with that, the "
        "default method or group_size=1." + report
    )


def wait_all(futures: Iterable[Future], *, kernel: str, seconds: float | None = None) -> list:
    """The futures' results, in order, waiting while the process makes progress.

    Args:
        futures: futures of compiled calls.
        kernel: the kernel's name, for the error.
        seconds: no-progress time before `HangError` (default
            `watchdog_seconds`; ``0``: wait forever).

    Raises:
        HangError: the process used no CPU time for ``seconds`` while a call was
            pending (the calls keep their threads: they cannot be stopped).
        Exception: a call's own exception.
    """
    futures = list(futures)
    limit = watchdog_seconds() if seconds is None else float(seconds)
    pending = set(futures)
    poll = min(1.0, limit / 10.0) if limit > 0 else None
    cpu, progressed = time.process_time(), time.monotonic()
    while pending:
        done, pending = _wait(pending, timeout=poll, return_when=FIRST_COMPLETED)
        if poll is None:
            continue
        now, used = time.monotonic(), time.process_time()
        if done or used - cpu >= _PROGRESS_RATE * poll:
            progressed = now
        elif now - progressed >= limit:
            raise HangError(_hang_message(kernel, limit))
        cpu = used
    return [future.result() for future in futures]


class Executor:
    """A fixed set of daemon threads for compiled calls (a context manager).

    ``concurrent.futures.ThreadPoolExecutor`` joins its threads at interpreter exit,
    so a call wedged inside XLA would keep the process from exiting after
    `HangError`; these threads are daemons. Otherwise the same ``submit``.

    Args:
        workers: threads (default `worker_count`).
        name: the threads' name prefix.
    """

    def __init__(self, workers: int | None = None, *, name: str = "jaxbez"):
        self.workers = worker_count() if workers is None else int(workers)
        self._work: queue.SimpleQueue = queue.SimpleQueue()
        self._threads = [
            threading.Thread(target=self._run, name=f"{name}-{k}", daemon=True)
            for k in range(self.workers)
        ]
        for thread in self._threads:
            thread.start()

    def _run(self) -> None:
        while True:
            item = self._work.get()
            if item is None:
                return
            future, fn, args = item
            del item
            if future.set_running_or_notify_cancel():
                try:
                    future.set_result(fn(*args))
                except BaseException as error:  # handed to the waiting thread
                    future.set_exception(error)
            # An idle thread holds no arrays: their C++ destructors run here, not at
            # this thread's teardown (see join).
            del future, fn, args

    def submit(self, fn: Callable, *args) -> Future:
        """``fn(*args)`` on a thread: its future."""
        future: Future = Future()
        self._work.put((future, fn, args))
        return future

    def map(self, fn: Callable, items: Iterable, *, kernel: str) -> list:
        """``[fn(item) for item in items]``, the calls at once, the wait watched."""
        return wait_all([self.submit(fn, item) for item in items], kernel=kernel)

    def close(self) -> None:
        """Lets the threads end once their work is done (does not wait for them)."""
        for _ in self._threads:
            self._work.put(None)

    def join(self, timeout: float = 10.0) -> None:
        """Waits (at most ``timeout`` seconds each) for the closed threads to end.

        A daemon thread still ending when the interpreter shuts down is unwound by
        force; if it is inside a C++ destructor then (a JAX array's), the process
        aborts (``terminate called after throwing an instance of ''``). Joined
        threads cannot be.
        """
        for thread in self._threads:
            thread.join(timeout)

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        self.close()
        if exc_type is None:  # idle threads end at once; after an error, do not wait
            self.join()
