"""Test configuration: float64 everywhere and reproducible property tests."""

import jax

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
