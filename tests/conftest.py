"""Test configuration: float64 everywhere, reproducible property tests, one compilation cache."""

import os
import tempfile

# One persistent compilation cache for the whole test run, shared by the pytest-xdist
# workers and by the scipy reference's spawned worker processes (they inherit the
# environment): each of them would otherwise compile the same solver again. The
# directory is new for every run (the workers of one run share its id), so a run never
# reuses another run's compilations.
_run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
_cache = (os.path.join(tempfile.gettempdir(), f"jaxbez-tests-jit-{_run}") if _run
          else tempfile.mkdtemp(prefix="jaxbez-tests-jit-"))  # fmt: skip
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _cache)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")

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
