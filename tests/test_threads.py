"""Tests of jaxbez._threads: the executor, the watchdog against silent hangs, and the
guard that keeps jaxbez's own calls out of XLA's CPU deadlock."""

import os
import subprocess
import sys
import textwrap
import threading
import time

import jaxlib
import pytest

from jaxbez import _threads
from jaxbez._threads import SPLIT_ELEMENTS, Executor, HangError, factorisation_guard, wait_all


def busy(seconds: float) -> str:
    """Uses CPU time for ``seconds`` (progress, as a computing XLA call makes)."""
    end = time.monotonic() + seconds
    total = 0
    while time.monotonic() < end:
        total += sum(range(1000))
    return "done"


def test_executor_maps_in_order_on_daemon_threads():
    with Executor(3, name="test") as executor:
        assert all(t.daemon for t in executor._threads) and executor.workers == 3
        assert executor.map(lambda k: k * k, range(7), kernel="squares") == [
            k * k for k in range(7)
        ]


def test_a_calls_exception_reaches_the_caller():
    with Executor(2) as executor, pytest.raises(ZeroDivisionError):
        executor.map(lambda k: 1 / k, [1, 0], kernel="divide")


def test_a_call_without_progress_raises_hang_error_naming_the_kernel_and_the_workaround(
    monkeypatch,
):
    monkeypatch.setenv("JAXBEZ_THREADS", "2")
    release = threading.Event()
    with Executor(1) as executor:
        future = executor.submit(release.wait)  # asleep: no CPU time, as a wedged call
        start = time.monotonic()
        with pytest.raises(HangError, match=r"'segment'.*JAXBEZ_THREADS=1"):
            wait_all([future], kernel="segment", seconds=0.5)
        waited = time.monotonic() - start
        release.set()
    assert 0.5 <= waited < 5.0


def test_with_one_thread_already_the_hang_message_names_the_in_call_workaround(monkeypatch):
    monkeypatch.setenv("JAXBEZ_THREADS", "1")
    release = threading.Event()
    with Executor(1) as executor:
        future = executor.submit(release.wait)
        with pytest.raises(HangError, match=r"inside one call.*group_size=1") as raised:
            wait_all([future], kernel="segment", seconds=0.5)
        release.set()
    assert "set the environment variable" not in str(raised.value)


def test_a_call_that_computes_is_waited_for_past_the_watchdogs_time():
    with Executor(1) as executor:
        future = executor.submit(busy, 1.5)
        assert wait_all([future], kernel="segment", seconds=0.5) == ["done"]


def test_the_watchdog_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("JAXBEZ_WATCHDOG_SECONDS", "0")
    assert _threads.watchdog_seconds() == 0.0
    with Executor(1) as executor:
        future = executor.submit(time.sleep, 0.3)  # no progress, but no watchdog
        assert wait_all([future], kernel="segment") == [None]


@pytest.mark.parametrize(
    ("variable", "text", "message"),
    [
        ("JAXBEZ_THREADS", "0", "positive int"),
        ("JAXBEZ_THREADS", "two", "positive int"),
        ("JAXBEZ_WATCHDOG_SECONDS", "-1", "number >= 0"),
    ],
)
def test_bad_environment_values_raise(monkeypatch, variable, text, message):
    monkeypatch.setenv(variable, text)
    with pytest.raises(ValueError, match=f"{variable} must be a {message}"):
        _threads.worker_count() if variable == "JAXBEZ_THREADS" else _threads.watchdog_seconds()


def test_the_threads_variable_sets_the_executors_width(monkeypatch):
    monkeypatch.setenv("JAXBEZ_THREADS", "1")
    with Executor() as executor:
        assert executor.workers == 1


def test_the_guard_leaves_one_cpu_free_for_split_factorisations():
    slots = max(1, _threads.cpu_threads() - 1)
    small = factorisation_guard(SPLIT_ELEMENTS - 1)
    with small, small:  # below the split size: no slot taken
        pass
    guard = factorisation_guard(SPLIT_ELEMENTS)
    assert guard is factorisation_guard(10 * SPLIT_ELEMENTS)  # one process-wide semaphore
    taken = [guard.acquire(blocking=False) for _ in range(slots)]
    try:
        assert all(taken)
        assert not guard.acquire(blocking=False)  # the last CPU stays free
    finally:
        for _ in range(slots):
            guard.release()


# Concurrent batched Cholesky factorisations, the calls of the XLA CPU deadlock
# (experiments/repro_xla_hang.py), on jaxbez's executor: one per CPU, with or without
# the guard, the watchdog set to 3 s. Whether unguarded calls deadlock is a race (on an
# idle 2-CPU machine within a second; on a loaded one not always).
SCRIPT = textwrap.dedent(
    """
    import os, sys
    import jax, jax.numpy as jnp, numpy as np
    from jaxbez._threads import Executor, HangError, cpu_threads, factorisation_guard
    jax.config.update("jax_enable_x64", True)
    m = np.random.default_rng(0).normal(size=(512, 18, 18))
    a = m @ np.swapaxes(m, 1, 2) / 18 + np.eye(18)
    fn = jax.jit(jnp.linalg.cholesky)
    jax.block_until_ready(fn(a))
    guarded = sys.argv[1] == "guarded"

    def run(_):
        for _ in range(300):
            if guarded:
                with factorisation_guard(a.size):
                    jax.block_until_ready(fn(a))
            else:
                jax.block_until_ready(fn(a))

    executor = Executor(max(2, cpu_threads()))
    try:
        executor.map(run, range(executor.workers), kernel="cholesky")
        print("finished", flush=True)
        code = 0
    except HangError as error:
        print("HangError:", error, flush=True)
        code = 3
    os._exit(code)  # wedged threads cannot be joined
    """
)


@pytest.mark.slow
@pytest.mark.skipif(
    not jaxlib.__version__.startswith("0.10."),
    reason="the deadlock is reproduced with jaxlib 0.10 (experiments/repro_xla_hang.py)",
)
@pytest.mark.parametrize("mode", ["unguarded", "guarded"])
def test_the_guard_prevents_the_xla_deadlock_and_the_watchdog_reports_one(mode):
    run = subprocess.run(
        [sys.executable, "-c", SCRIPT, mode],
        capture_output=True,
        text=True,
        timeout=240,
        env={**os.environ, "JAXBEZ_WATCHDOG_SECONDS": "3"},
    )
    if mode == "guarded":  # the guard makes the deadlock impossible
        assert run.returncode == 0 and "finished" in run.stdout, run.stdout + run.stderr
    else:  # unguarded calls finish or deadlock, and then the watchdog says so: never silent
        assert run.returncode in (0, 3), run.stdout + run.stderr
        if run.returncode == 3:
            message = "HangError: jaxbez: the compiled call 'cholesky' made no progress for 3 s"
            assert message in run.stdout
