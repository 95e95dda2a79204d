"""Helpers for pytest accuracy comparisons in a user's test suite (``docs/testing.md``).

- [`assert_paths_verified`][jaxbez.testing.assert_paths_verified]: the independent certified
  verifier ([`jaxbez.verify.verify`][]) as an assertion whose message names the failing scenarios
  and their constraints.
- [`assert_matches_reference`][jaxbez.testing.assert_matches_reference]: a basin-aware comparison of
  [`jaxbez.solve`][] with a reference solver: the same objective on common successes, or evidence
  that the two found different local minima.
- Fixtures (the ``jaxbez`` pytest plugin, loaded when jaxbez is installed, with no
  import of JAX until a fixture is used): ``jaxbez_scenarios`` (a cached factory of
  preset scenarios) and ``paper_scenarios`` (16 scenarios of the ``paper`` preset).
"""

from jaxbez.testing._asserts import (
    Comparison,
    References,
    assert_matches_reference,
    assert_paths_verified,
    stack_references,
)

__all__ = [
    "Comparison",
    "References",
    "assert_matches_reference",
    "assert_paths_verified",
    "stack_references",
]
