"""Stopping a sweep cleanly: SIGINT (Ctrl-C), SIGTERM and SIGUSR1 (a cluster's scheduler).

The first signal asks the sweep to stop: no new chunk starts, the chunks in flight are
finished and written, and [`jaxbez.sweep.run`][] raises
[`SweepInterrupted`][jaxbez.sweep.SweepInterrupted]. A second signal stops at once: the chunks in
flight are dropped (nothing partial is ever written; a resume computes them again).

Finishing what is in flight is also what keeps the process from aborting at exit: a
thread still inside a compiled call when the interpreter shuts down is unwound by
force (``terminate called after throwing an instance of ''``, exit code 134).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

__all__ = ["EXIT_CODES", "StopRequest", "SweepInterrupted", "stop_requests"]

# The signals a sweep handles, and the exit code of `jaxbez sweep` for each: 128 + the
# signal's number, the shells' convention for a process ended by that signal.
SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGUSR1") if hasattr(signal, name)
)
EXIT_CODES = {signal.Signals(number).name: 128 + int(number) for number in SIGNALS}


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by a signal; what was finished is on disk (run again to resume).

    Attributes:
        signal_name: ``"SIGINT"``, ``"SIGTERM"`` or ``"SIGUSR1"``.
        chunks_left: chunks the directory does not hold yet.
        exit_code: ``128 +`` the signal's number (``jaxbez sweep`` exits with it).
        dropped: whether chunks in flight were dropped (a second signal): their
            threads may still be inside a compiled call, so a process that ends now
            should leave by ``os._exit`` (as ``jaxbez sweep`` does), not by
            interpreter shutdown.
    """

    def __init__(self, signal_name: str, chunks_left: int, total_chunks: int, dropped: bool):
        super().__init__(
            f"stopped by {signal_name}: {chunks_left} of {total_chunks} chunks left; "
            "run the same sweep again to resume."
        )
        self.signal_name = signal_name
        self.chunks_left = chunks_left
        self.exit_code = EXIT_CODES.get(signal_name, 130)
        self.dropped = dropped


class StopRequest:
    """The first signal received (``None`` while none), set by the handlers."""

    def __init__(self):
        self.signal_name: str | None = None

    def __bool__(self) -> bool:
        return self.signal_name is not None

    def handle(self, number, frame) -> None:
        name = signal.Signals(number).name
        if self.signal_name is not None:  # the second signal: stop now
            raise KeyboardInterrupt(name)
        self.signal_name = name
        print(
            f"\njaxbez sweep: {name} received; finishing the chunks in flight "
            "(send it again to stop now and drop them).",
            file=sys.stderr,
            flush=True,
        )


@contextlib.contextmanager
def stop_requests():
    """Installs the handlers for the duration of a sweep (main thread only) and
    restores the previous ones; yields the `StopRequest`."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request  # signals are delivered to the main thread only
        return
    previous = {number: signal.signal(number, request.handle) for number in SIGNALS}
    try:
        yield request
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
