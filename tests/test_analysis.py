"""Tests of jaxbez.analysis against scipy and hand counts."""

import numpy as np
import pytest
from scipy.stats import binomtest

from jaxbez.analysis import agreement, objective_differences, wilson_interval


@pytest.mark.parametrize(("k", "n"), [(221, 252), (0, 10), (10, 10), (3, 7), (1000, 4096)])
@pytest.mark.parametrize("confidence", [0.9, 0.95])
def test_wilson_interval_matches_scipy(k, n, confidence):
    expected = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    np.testing.assert_allclose(wilson_interval(k, n, confidence=confidence),
                               (expected.low, expected.high), rtol=1e-9, atol=1e-12)  # fmt: skip


def test_agreement_and_objective_differences():
    first = np.array([1, 1, 0, 0, 1], bool)
    second = np.array([1, 0, 1, 0, 1], bool)
    counts = agreement(first, second)
    assert tuple(counts) == (2, 1, 1, 1)
    rel = objective_differences([2.0, 5.0, 1.0, 1.0, 3.0], [1.0, 1.0, 1.0, 1.0, 4.0],
                                first & second)  # fmt: skip
    np.testing.assert_allclose(rel, [1.0, -0.25])


def test_bad_input_raises():
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(5, 4)
    with pytest.raises(ValueError, match="arrays"):
        agreement([True], [True, False])
