"""The broad phase's pair bounds: below the true distances (dense sampling, the
certified enclosures), closed forms, tighter with depth, and sound on random fleets."""

import itertools

import numpy as np
import pytest

from jaxbez import bezier, distance, problem, scenarios
from jaxbez.distance import culling


def dense_distances(ctrl, separation, samples=1001):
    """``(P,)`` each pair's distance on a dense grid (numpy): an upper bound of the truth.

    One pair at a time for the spatial distance (a ``samples x samples`` grid each).
    """
    s = np.linspace(0.0, 1.0, samples)
    points = np.asarray(bezier.evaluate(ctrl, s))  # (m, samples, d)
    i, j = distance.pair_indices(ctrl.shape[0])
    if separation == "temporal":
        return np.linalg.norm(points[i] - points[j], axis=-1).min(-1)
    out = [
        np.sqrt(np.min(np.sum((a[:, None, :] - b[None, :, :]) ** 2, -1)))
        for a, b in zip(points[i], points[j], strict=True)
    ]
    return np.array(out)


@pytest.fixture
def fleet(rng):
    """Twelve degree-5 paths in 3-D in a 1 km cube, some near each other."""
    return rng.uniform(-500.0, 500.0, size=(12, 6, 3))


@pytest.mark.parametrize("separation", ["spatial", "temporal"])
def test_the_bounds_are_below_the_dense_distances_and_the_certified_enclosures(fleet, separation):
    bounds = np.asarray(culling.pair_lower_bounds(fleet, separation=separation, depth=3))
    assert bounds.shape == (66,)
    assert np.all(bounds >= 0.0)
    assert np.all(bounds <= dense_distances(fleet, separation))
    if separation == "temporal":
        exact = distance.pairwise_closest_approach(fleet).upper
    else:
        exact = distance.pairwise_min_distance(fleet).upper
    assert np.all(bounds <= np.asarray(exact) + 1e-9)
    assert np.any(bounds > 0.0)  # not the trivial bound


@pytest.mark.parametrize("separation", ["spatial", "temporal"])
def test_the_bounds_tighten_with_depth_towards_the_distance(fleet, separation):
    by_depth = [
        np.asarray(culling.pair_lower_bounds(fleet, separation=separation, depth=k))
        for k in range(6)
    ]
    for coarse, fine in itertools.pairwise(by_depth):
        assert np.all(fine >= coarse - 1e-9)  # a piece's box lies in its parent's
    dense = dense_distances(fleet, separation)
    # At depth 5 (32 pieces of a path of ~1 km) the bound is within the pieces' size.
    assert np.all(dense - by_depth[5] <= 120.0)
    assert np.median(dense - by_depth[5]) < np.median(dense - by_depth[0])


def test_closed_forms():
    line = np.linspace([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 6)
    # Parallel segments 2 apart (any depth: the boxes are the segments).
    parallel = np.stack([line, line + np.array([0.0, 2.0, 0.0])])
    for depth in (0, 3):
        assert float(culling.pair_lower_bounds(parallel, depth=depth)[0]) == pytest.approx(2.0)
    # A vehicle trailing 3 m behind on the same line: the paths are 2 m apart (the
    # boxes of the whole segments), the vehicles 3 m at every instant (the difference
    # is constant: one point). Flown the other way round, the vehicles meet at s = 1/2.
    behind = np.stack([line + np.array([3.0, 0.0, 0.0]), line])
    assert float(culling.pair_lower_bounds(behind, depth=0)[0]) == pytest.approx(2.0)
    temporal = culling.pair_lower_bounds(behind, separation="temporal", depth=0)
    assert float(temporal[0]) == pytest.approx(3.0)
    opposite = np.stack([line, line[::-1]])
    assert float(culling.pair_lower_bounds(opposite, separation="temporal", depth=4)[0]) == 0.0


def test_batches_are_loops(fleet):
    batch = np.stack([fleet, fleet[::-1], fleet * 0.5])
    bounds = np.asarray(culling.pair_lower_bounds(batch, separation="temporal"))
    for k, one in enumerate(batch):
        np.testing.assert_array_equal(
            bounds[k], culling.pair_lower_bounds(one, separation="temporal")
        )


@pytest.mark.parametrize("separation", ["spatial", "temporal"])
def test_culling_is_sound_on_random_fleets(separation):
    # Random fleets of the swarm and crossing presets at their initial guesses: a pair
    # the broad phase culls (bound >= E_min) is separated by the all-pairs check, so the
    # check over the unculled pairs gives the all-pairs verdict.
    culled_total = 0
    for preset, seed in (("swarm", 3), ("crossing", 4)):
        scen = scenarios.generate(seed, 3, preset, num_vehicles=16, separation=separation)
        ctrl = problem.control_points(problem.initial_guess(scen, "45deg"), scen)
        bounds = np.asarray(culling.pair_lower_bounds(ctrl, separation=separation))
        if separation == "temporal":
            lower = np.asarray(distance.pairwise_closest_approach(ctrl).lower)
        else:
            lower = np.asarray(distance.pairwise_min_distance(ctrl).lower)
        e_min = np.asarray(scen.min_separation)[:, None]
        culled = bounds >= e_min
        culled_total += culled.sum()
        assert np.all(lower[culled] >= e_min.repeat(lower.shape[1], 1)[culled] - 1e-6)
        all_pairs = np.all(lower >= e_min, axis=1)
        unculled_only = np.all(np.where(culled, True, lower >= e_min), axis=1)
        np.testing.assert_array_equal(unculled_only, all_pairs)
    assert culled_total > 0  # the test culls something


def test_bad_input_raises(fleet):
    with pytest.raises(ValueError, match="separation"):
        culling.pair_lower_bounds(fleet, separation="sideways")
    with pytest.raises(ValueError, match="depth"):
        culling.pair_lower_bounds(fleet, depth=11)
    with pytest.raises(ValueError, match="m >= 2"):
        culling.pair_lower_bounds(fleet[:1])
