"""Test configuration: float64 everywhere, reproducible property tests, one compilation cache."""

import gc
import os
import shutil
import subprocess
import sys
import tempfile

# One persistent compilation cache for the whole test run, shared by the pytest-xdist
# workers and by the scipy reference's spawned worker processes (they inherit the
# environment), which would otherwise each compile the same solver again. The directory
# is new for every run and removed at its end, so a run never reuses another run's
# compilations; a directory the user set is used as it is, and kept.
_OWN_CACHE = "JAX_COMPILATION_CACHE_DIR" not in os.environ
if _OWN_CACHE:
    _run = os.environ.get("PYTEST_XDIST_TESTRUNUID")  # set in workers only
    os.environ["JAX_COMPILATION_CACHE_DIR"] = (
        os.path.join(tempfile.gettempdir(), f"jaxbez-tests-jit-{_run}")
        if _run
        else tempfile.mkdtemp(prefix="jaxbez-tests-jit-")
    )
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
# A size limit turns on JAX's file lock around every cache read and write. Without it
# JAX writes an entry in place, unlocked, and a worker could read an entry that another
# is still writing; jaxbez.enable_compilation_cache sets one for the same reason.
os.environ.setdefault("JAX_COMPILATION_CACHE_MAX_SIZE", str(16 * 2**30))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

# Derandomized so that CI and every developer see the same examples; no deadline
# because the first example of a shape pays JAX's compilation.
settings.register_profile("jaxbez", deadline=None, max_examples=40, derandomize=True)
settings.load_profile("jaxbez")


@pytest.fixture
def rng():
    """A fresh, seeded numpy generator per test."""
    return np.random.default_rng(20261212)


# ------------------------------------------------- a worker's memory mappings

# Every compiled program keeps about six memory mappings of the process for as long as
# JAX caches it, and a pytest-xdist worker compiles thousands. Past Linux's limit
# (`vm.max_map_count`, 65530 by default) the next `mmap` fails, and XLA does not survive
# that (docs/devnotes.md, "A worker that crashes"). A worker that holds more than three
# quarters of the limit drops JAX's in-memory caches after the test (a test adds at
# most a few thousand); the programs it needs again come back from the persistent cache.
_MAPPINGS_LIMIT = 65530
try:
    with open("/proc/sys/vm/max_map_count") as _file:
        _MAPPINGS_LIMIT = int(_file.read())
except (OSError, ValueError):
    pass
_CLEAR_ABOVE = 3 * _MAPPINGS_LIMIT // 4


def _mapping_count() -> int:
    """The number of memory mappings of this process (0 where /proc has none)."""
    try:
        with open("/proc/self/maps", "rb") as maps:
            return sum(1 for _ in maps)
    except OSError:
        return 0


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item):
    if _mapping_count() > _CLEAR_ABOVE:
        jax.clear_caches()
        gc.collect()


# ------------------------------------------------- a worker that crashed

# XLA (jaxlib 0.10.2) kills a process with a segmentation fault when it runs out of
# memory mappings (above; experiments/repro_map_limit.py), and such crashes killed a
# pytest-xdist worker three times before the caches were dropped. Should a worker crash
# again, the test that was running fails without having run. Such a test, and only such
# a test, is run once more at the end of the session in a fresh process, without
# xdist; the session passes only if every one of them passes there, and the summary
# names them. A test that failed an assertion is never run again.


class _CrashedWorkers:
    """Collects the tests that crashed a worker (xdist's `pytest_handlecrashitem`)."""

    def __init__(self):
        self.crashed: list[str] = []
        self.rerun_passed = False

    def pytest_handlecrashitem(self, crashitem, report, sched):
        if crashitem not in self.crashed:
            self.crashed.append(crashitem)

    def rerun(self, session) -> None:
        """Runs the crashed tests again in one fresh process; passes the session if
        they all pass and they were the session's only failures."""
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        failed = reporter.stats.get("failed", []) if reporter is not None else []
        errors = reporter.stats.get("error", []) if reporter is not None else []
        if not self.crashed or errors or {r.nodeid for r in failed} != set(self.crashed):
            return
        command = [sys.executable, "-m", "pytest", "-n", "0", "-p", "no:cacheprovider"]
        try:
            done = subprocess.run(
                [*command, *self.crashed], cwd=session.config.rootpath, timeout=1800
            )
        except subprocess.TimeoutExpired:
            return
        if done.returncode == 0:
            self.rerun_passed = True
            session.exitstatus = pytest.ExitCode.OK
            if reporter is not None:  # counted apart in the summary line, not as failed
                again = [r for r in failed if r.nodeid in self.crashed]
                reporter.stats["failed"] = [r for r in failed if r.nodeid not in self.crashed]
                reporter.stats["crashed a worker, passed again"] = again

    def pytest_terminal_summary(self, terminalreporter):
        if not self.crashed:
            return
        verdict = "passed" if self.rerun_passed else "not run again or failed"
        terminalreporter.section("tests that crashed a worker")
        for nodeid in self.crashed:
            terminalreporter.write_line(f"{nodeid}: run again in a fresh process: {verdict}")


def pytest_configure(config):
    if config.pluginmanager.hasplugin("xdist") and "PYTEST_XDIST_WORKER" not in os.environ:
        config.pluginmanager.register(_CrashedWorkers(), "jaxbez-crashed-workers")


def pytest_sessionfinish(session, exitstatus):
    """The controller runs the tests that crashed a worker once more, then the process
    that made the run's cache (not a worker) removes it."""
    if "PYTEST_XDIST_WORKER" in os.environ:
        return
    crashed = session.config.pluginmanager.get_plugin("jaxbez-crashed-workers")
    if crashed is not None:
        crashed.rerun(session)
    if _OWN_CACHE:
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
