"""The ``jaxbez`` pytest plugin: fixtures for accuracy comparisons (``docs/testing.md``).

Registered as a ``pytest11`` entry point, so pytest loads it wherever jaxbez is
installed; it imports nothing of jaxbez (nor JAX, nor float64 mode) until a test uses
one of its fixtures.
"""

from __future__ import annotations

import functools

import pytest


@functools.lru_cache(maxsize=32)
def _scenarios(num: int, seed: int, preset: str, overrides: tuple):
    from jaxbez import scenarios

    return scenarios.generate(seed, num, preset, **dict(overrides))


@pytest.fixture(scope="session")
def jaxbez_scenarios():
    """A factory ``make(num=16, seed=0, preset="paper", **overrides)`` of scenarios.

    The batches are cached for the session (the same arguments give the same object).
    """

    def make(num: int = 16, seed: int = 0, preset: str = "paper", **overrides):
        return _scenarios(num, seed, preset, tuple(sorted(overrides.items())))

    return make


@pytest.fixture(scope="session")
def paper_scenarios(jaxbez_scenarios):
    """16 scenarios of the ``paper`` preset (seed 0), batch shape ``(16,)``."""
    return jaxbez_scenarios(16)
