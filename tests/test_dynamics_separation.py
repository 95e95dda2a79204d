"""Distances between flown paths: polylines against scipy and closed forms, the broad
phase against the exhaustive search, and the closest approach in time."""

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize

from jaxbez.dynamics import _separation


def brute_force(a, b):
    """Every segment pair's distance by scipy's bounded minimiser from several starts."""
    best = np.inf
    for p0, p1 in itertools.pairwise(a):
        for q0, q1 in itertools.pairwise(b):

            def gap(x, p0=p0, p1=p1, q0=q0, q1=q1):
                return np.sum((p0 + x[0] * (p1 - p0) - q0 - x[1] * (q1 - q0)) ** 2)

            for start in ((0.5, 0.5), (0.0, 0.0), (1.0, 1.0), (0.0, 1.0), (1.0, 0.0)):
                found = minimize(gap, start, bounds=[(0, 1), (0, 1)], method="L-BFGS-B", tol=1e-14)
                best = min(best, found.fun)
    return np.sqrt(best)


def test_polyline_distance_matches_scipy_and_closed_forms(rng):
    a = np.cumsum(rng.normal(size=(5, 7, 3)), 1)
    b = np.cumsum(rng.normal(size=(5, 7, 3)), 1) + rng.normal(size=(5, 1, 3))
    found = _separation.polyline_distances(a, b)
    reference = np.array([brute_force(x, y) for x, y in zip(a, b, strict=True)])
    np.testing.assert_allclose(found, reference, atol=1e-6)
    # Two skew perpendicular segments crossing 3 m apart; parallel ones 2 m apart and
    # overlapping; a point (a repeated sample) against a segment.
    skew = _separation.polyline_distances(
        np.array([[[-1.0, 0, 0], [1.0, 0, 0]]]), np.array([[[0.0, -1, 3], [0.0, 1, 3]]])
    )
    parallel = _separation.polyline_distances(
        np.array([[[0.0, 0, 0], [4.0, 0, 0]]]), np.array([[[1.0, 2, 0], [6.0, 2, 0]]])
    )
    point = _separation.polyline_distances(
        np.array([[[0.0, 5, 0], [0.0, 5, 0]]]), np.array([[[-1.0, 0, 0], [1.0, 0, 0]]])
    )
    np.testing.assert_allclose([skew[0], parallel[0], point[0]], [3.0, 2.0, 5.0], rtol=1e-12)


def test_the_broad_phase_finds_the_exhaustive_minimum(rng):
    # Long random walks that come close in many places: the first narrow phase is not
    # always enough, nor the second (then the exhaustive search runs), and the result
    # is exact either way.
    a = np.cumsum(rng.normal(size=(12, 300, 3)) * 10.0, 1)
    b = np.cumsum(rng.normal(size=(12, 300, 3)) * 10.0, 1) + rng.normal(size=(12, 1, 3)) * 60.0
    found = _separation.polyline_distances(a, b)
    exhaustive = np.array([float(_separation._exhaustive(x, y)) for x, y in zip(a, b, strict=True)])
    np.testing.assert_allclose(found, exhaustive, rtol=1e-12)
    distance, exact = (np.asarray(x) for x in _separation._distances(a, b))
    second = np.asarray(_separation._distances(a, b, keep=128)[1])
    assert 0 < exact.sum() < second.sum() < len(exact)  # all three passes taken
    assert np.all(distance >= exhaustive - 1e-9)  # the broad phase alone is an upper bound
    np.testing.assert_allclose(distance[exact], exhaustive[exact], rtol=1e-12)


def test_closest_approach_is_linear_in_time_between_samples():
    # Two vehicles crossing a point at right angles, one 1 s late at 10 m/s: their
    # smallest distance at the same instant is 10 / sqrt(2) m, between the samples.
    t = np.linspace(0.0, 10.0, 6)[:, None]
    a = np.concatenate([10.0 * (t - 5.0), 0.0 * t, 0.0 * t], 1)
    b = np.concatenate([0.0 * t, 10.0 * (t - 6.0), 0.0 * t], 1)
    found = _separation.closest_approaches(a[None], b[None])
    assert found[0] == pytest.approx(10.0 / np.sqrt(2.0), rel=1e-12)
    # The paths themselves cross: their spatial distance is zero.
    assert _separation.polyline_distances(a[None], b[None])[0] == pytest.approx(0.0, abs=1e-12)
