"""Test configuration: float64 everywhere, reproducible property tests, one compilation cache."""

import os
import shutil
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


def pytest_sessionfinish(session, exitstatus):
    """The process that made the run's cache (not a worker) removes it at the end."""
    if _OWN_CACHE and "PYTEST_XDIST_WORKER" not in os.environ:
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
