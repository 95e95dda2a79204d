"""Tests of jaxbez.distance.paper_procedure: the paper's procedure."""

import numpy as np
import pytest
from distance_cases import np_evaluate, random_pair

from jaxbez import distance


@pytest.mark.slow
def test_paper_min_distance_overestimates_by_at_most_e_min(rng):
    for _ in range(10):
        a, b = random_pair(rng, 5, 5, 3)
        a, b = 1000.0 * a / np.max(np.abs(a)), 1000.0 * b / np.max(np.abs(a))
        value, s, t = distance.paper_min_distance(a, b, 60.0)
        certified = distance.min_distance(a, b)
        assert float(value) >= float(certified.lower) - 1e-9
        assert float(value) <= float(certified.upper) + 60.0
        np.testing.assert_allclose(
            value,
            np.linalg.norm(np_evaluate(a, float(s))[0] - np_evaluate(b, float(t))[0]),
            rtol=1e-12,
        )
