"""Tests of jaxbez.distance.pairs: the pair order and the group check."""

import numpy as np
import pytest

from jaxbez.distance import pairs


@pytest.mark.parametrize("m", [1, 2, 3, 8])
def test_pair_indices_are_the_upper_triangle_in_row_order(m):
    i, j = pairs.pair_indices(m)
    expected = [(a, b) for a in range(m) for b in range(a + 1, m)]
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == expected
    assert not i.flags.writeable  # cached: callers must not change it


def test_require_group_checks_the_vehicle_axis():
    assert pairs.require_group(np.zeros((2, 6, 3))).dtype == np.float64
    for shape in [(6, 3), (1, 6, 3)]:
        with pytest.raises(ValueError, match="m >= 2"):
            pairs.require_group(np.zeros(shape))
