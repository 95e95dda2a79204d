"""The closest approach at the same instant: against dense sampling, closed forms, the
spatial distance, and as a batch against a loop."""

import numpy as np
import pytest

from jaxbez import bezier, distance
from jaxbez.distance import temporal


def dense_approach(a, b, samples=200_001):
    """``min over s |a(s) - b(s)|`` on a dense grid (numpy, per pair)."""
    s = np.linspace(0.0, 1.0, samples)
    gap = np.asarray(bezier.evaluate(a, s)) - np.asarray(bezier.evaluate(b, s))
    return np.sqrt(np.min(np.sum(gap**2, -1)))


@pytest.fixture
def curves(rng):
    """Degree-5 paths in 3-D that come within a few metres of each other at some time."""
    a = rng.normal(size=(6, 6, 3)) * 100.0
    b = a + rng.normal(size=(6, 6, 3)) * 40.0
    return a, b


def test_the_enclosure_holds_the_dense_minimum_and_is_tight(curves):
    a, b = curves
    found = distance.closest_approach(a, b)
    dense = np.array([dense_approach(x, y) for x, y in zip(a, b, strict=True)])
    assert np.all(np.asarray(found.lower) <= dense)
    # The refined upper bound is as good as the dense grid (within its rounding), and an
    # attained distance, so it is at most the grid's plus what the grid's spacing misses.
    assert np.all(np.asarray(found.upper) <= dense + 1e-9)
    np.testing.assert_allclose(found.upper, dense, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(found.lower, found.upper, rtol=1e-3, atol=1e-2)
    # s is where the upper bound is attained.
    s = np.asarray(found.s)
    at_s = np.linalg.norm(
        np.array([np.asarray(bezier.evaluate(x, [t]))[0] for x, t in zip(a, s, strict=True)])
        - np.array([np.asarray(bezier.evaluate(y, [t]))[0] for y, t in zip(b, s, strict=True)]),
        axis=-1,
    )
    np.testing.assert_allclose(at_s, found.upper, rtol=1e-12)


def test_closed_forms_and_the_spatial_distance_below():
    # Along x and up the y axis to the origin: the paths meet (spatial 0) but the
    # vehicles are sqrt(1/2) apart at best, at s = 3/4.
    a = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[0.0, -2.0, 0.0], [0.0, 0.0, 0.0]])
    found = distance.closest_approach(a, b)
    assert float(found.upper) == pytest.approx(np.sqrt(0.5), rel=1e-12)
    assert float(found.lower) == pytest.approx(np.sqrt(0.5), rel=1e-9)
    assert float(found.lower) <= float(found.upper)
    assert float(found.s) == pytest.approx(0.75, abs=1e-9)
    assert float(distance.min_distance(a, b).upper) == pytest.approx(0.0, abs=1e-12)
    # A rigid translation on one clock: the distance is the offset at every instant.
    curve = np.array([[0.0, 0, 0], [3.0, 5, 1], [7.0, -2, 4], [9.0, 1, 0]])
    offset = np.array([2.0, -1.0, 2.0])
    shifted = distance.closest_approach(curve, curve + offset)
    np.testing.assert_allclose([shifted.lower, shifted.upper], [3.0, 3.0], rtol=1e-9)


def test_never_below_the_spatial_distance(curves):
    a, b = curves
    temporal = distance.closest_approach(a, b)
    spatial = distance.min_distance(a, b)
    assert np.all(np.asarray(temporal.upper) >= np.asarray(spatial.lower))


def test_the_gap_shrinks_with_depth(curves):
    a, b = curves
    found = [distance.closest_approach(a, b, depth=d) for d in (2, 4, 6)]
    gaps = np.array([np.asarray(f.upper) - np.asarray(f.lower) for f in found])
    assert np.all(gaps > 0)
    assert np.all(gaps[1:] < gaps[:-1])
    # 4**-depth asymptotically: 256 over four levels; more than 16 on these curves.
    assert np.all(gaps[0] / gaps[2] > 16.0)


def test_batched_equals_a_loop_broadcasts_and_elevates(curves, rng):
    a, b = curves
    batched = distance.closest_approach(a, b)
    for k in range(len(a)):
        alone = distance.closest_approach(a[k], b[k])
        for name in ("lower", "upper", "s"):
            np.testing.assert_allclose(
                getattr(batched, name)[k], getattr(alone, name), rtol=1e-12, atol=1e-12
            )
    one = distance.closest_approach(a[0], b)  # a single curve against a batch
    assert one.lower.shape == (len(b),)
    np.testing.assert_allclose(one.upper[0], batched.upper[0], rtol=1e-12)
    low = rng.normal(size=(3, 3)) * 50.0  # degree 2 against degree 5
    elevated = distance.closest_approach(np.asarray(bezier.elevate(low, 3)), a[1])
    mixed = distance.closest_approach(low, a[1])
    np.testing.assert_allclose(mixed.upper, elevated.upper, rtol=1e-9)
    np.testing.assert_allclose(mixed.lower, elevated.lower, rtol=1e-9)


def test_pairwise_matches_each_pair(rng):
    group = rng.normal(size=(2, 4, 6, 3)) * 100.0
    found = distance.pairwise_closest_approach(group)
    assert found.upper.shape == (2, 6)
    i, j = distance.pair_indices(4)
    for k, (p, q) in enumerate(zip(i, j, strict=True)):
        alone = distance.closest_approach(group[:, p], group[:, q])
        np.testing.assert_allclose(found.upper[:, k], alone.upper, rtol=1e-12)


def test_bad_input_is_named():
    a = np.zeros((6, 3))
    with pytest.raises(ValueError, match="depth"):
        distance.closest_approach(a, a + 1.0, depth=-1)
    with pytest.raises(ValueError, match="samples"):
        distance.closest_approach(a, a + 1.0, samples=1)
    with pytest.raises(ValueError, match="dimension"):
        distance.closest_approach(a, np.zeros((6, 2)))
    with pytest.raises(ValueError, match="m >= 2"):
        distance.pairwise_closest_approach(np.zeros((1, 6, 3)))


# ------------------------------------------------------------ the levelled bound


def test_the_levelled_bound_equals_the_full_subdivision_and_stays_below(curves):
    a, b = curves
    gap = a - b
    squared = bezier.product(gap, gap)  # (6, 11)
    for depth in (0, 3, 4, 8, 12):
        full, _ = bezier.bounds(squared, depth)
        levelled = np.array([float(temporal.certified_lower(c, depth)) for c in squared])
        # Never above the full subdivision's bound (a piece it does not halve keeps the
        # bound of its coarser interval), and equal to it where the minimum lies.
        assert np.all(levelled <= np.asarray(full) + 1e-9)
        np.testing.assert_allclose(levelled, full, rtol=1e-12, atol=1e-9)
    dense = np.array([dense_approach(x, y) for x, y in zip(a, b, strict=True)])
    deep = np.array([float(temporal.certified_lower(c, 18)) for c in squared])
    assert np.all(deep <= dense**2)
    np.testing.assert_allclose(np.sqrt(np.maximum(deep, 0.0)), dense, atol=1e-3)


def test_the_levelled_bound_holds_for_several_close_minima():
    # |D(s)|^2 with many local minima of nearly one height (a fast oscillation): more
    # candidates near the minimum than the 16 pieces kept per level.
    s = np.linspace(0.0, 1.0, 9)
    a = np.stack([s * 0 + 1.0, np.cos(8 * np.pi * s), 0 * s], -1)
    b = np.zeros_like(a)
    squared = bezier.product(a - b, a - b)
    dense = dense_approach(a, b)
    lower = float(temporal.certified_lower(squared, 14))
    assert lower <= dense**2


# ------------------------------------------------------------ the solver's trackers


def _local_minima(a, b, samples=100_001):
    s = np.linspace(0.0, 1.0, samples)
    d = np.sum((np.asarray(bezier.evaluate(a, s)) - np.asarray(bezier.evaluate(b, s))) ** 2, -1)
    inner = np.flatnonzero((d[1:-1] < d[:-2]) & (d[1:-1] < d[2:])) + 1
    ends = [k for k, nxt in ((0, 1), (samples - 1, samples - 2)) if d[k] < d[nxt]]
    return s[np.sort(np.concatenate([inner, ends]).astype(int))]


def test_initial_trackers_find_the_local_minima_best_first(curves):
    a, b = curves
    for x, y in zip(a, b, strict=True):
        found = np.asarray(temporal.initial_trackers(x, y, 128, 4, 3))
        assert found.shape == (3, 2)
        np.testing.assert_array_equal(found[:, 0], found[:, 1])  # one instant
        minima = _local_minima(x, y)
        # The best tracker is the global minimum; every tracker is a local minimum.
        dense = dense_approach(x, y)
        best = np.linalg.norm(np.asarray(bezier.evaluate(x - y, found[:1, 0]))[0])
        np.testing.assert_allclose(best, dense, rtol=1e-7, atol=1e-7)
        # Each local minimum has a slot (here there are at most 3), the best first.
        assert len(minima) <= 3
        assert np.all(np.min(np.abs(found[:, :1] - minima[None, :]), axis=0) < 1e-4)


def test_update_trackers_follow_a_moving_minimum_and_take_a_new_basin():
    t = np.linspace(0.0, 1.0, 6)[:, None]
    a = np.concatenate([1000.0 * t, 0.0 * t, 0.0 * t], -1)  # along x
    b = np.concatenate([1000.0 - 1000.0 * t, 0.0 * t + 50.0, 0.0 * t], -1)  # back, 50 m aside
    trackers = temporal.initial_trackers(a, b, 128, 4, 2)
    np.testing.assert_allclose(trackers[0], [0.5, 0.5], atol=1e-6)  # they pass at s = 1/2
    moved = b.copy()
    moved[:, 0] += 100.0  # b 100 m further along: they pass at s = 0.55
    refined = temporal.refine_trackers(a, moved, trackers, 4)
    np.testing.assert_allclose(refined[0], [0.55, 0.55], atol=1e-6)
    # A new, closer minimum elsewhere is found by the update's grid search.
    far = np.asarray(trackers).copy()
    far[:] = 0.05  # both slots in the wrong basin (an end)
    updated = np.asarray(temporal.update_trackers(a, moved, far, 64, 4))
    assert np.any(np.abs(updated[:, 0] - 0.55) < 1e-6)


def test_follow_trackers_move_with_the_curves_as_the_true_minimum_does(curves):
    a, b = curves
    x, y = a[0], b[0]
    tracker = temporal.initial_trackers(x, y, 128, 4, 1)
    tracker = temporal.refine_trackers(x, y, tracker, 30)  # stationary
    direction = np.random.default_rng(3).normal(size=x.shape)

    def followed(h):
        moved, ok = temporal.follow_trackers(x + h * direction, y, tracker)
        assert bool(ok[0])
        return float(moved[0, 0])

    def minimum(h):  # the true minimiser, by many Newton steps from the old one
        return float(temporal.refine_trackers(x + h * direction, y, tracker, 60)[0, 0])

    h = 1e-3
    slope = (followed(h) - followed(-h)) / (2 * h)
    expected = (minimum(h) - minimum(-h)) / (2 * h)
    np.testing.assert_allclose(slope, expected, rtol=1e-4, atol=1e-9)
    assert followed(0.0) == pytest.approx(float(tracker[0, 0]), abs=1e-12)
