"""Pair slots: how many, which pairs, the re-cull, the layout over every pair, and a
culled solve checked over all pairs."""

import numpy as np
import pytest

import jaxbez
from jaxbez import distance, problem, scenarios
from jaxbez.distance import culling
from jaxbez.solver import SolverConfig, _slots
from jaxbez.solver._kinematic import kinematic_sizes
from jaxbez.verify import verify


@pytest.fixture(scope="module")
def fleet():
    """One 20-vehicle swarm with temporal separation, at its initial guess."""
    scen = scenarios.generate(5, 1, "swarm", num_vehicles=20, separation="temporal")[0]
    return scen, problem.initial_guess(scen, "45deg")


def _bounds(scen, free):
    ctrl = problem.control_points(free, scen)
    return np.asarray(
        culling.pair_lower_bounds(ctrl, separation=scen.separation, depth=_slots.CULL_DEPTH)
    )


def test_slot_counts():
    default, few, many = SolverConfig(), SolverConfig(pair_slots=10), SolverConfig(pair_slots=999)
    paper = scenarios.generate(0, 1, "paper")[0]
    assert _slots.slot_count(paper, default) == 3 and not _slots.culls(paper, default)
    assert _slots.slot_count(paper.replace(separation="temporal"), default) == 3
    swarm = scenarios.generate(0, 1, "swarm", num_vehicles=20)[0]
    assert _slots.slot_count(swarm, default) == 190  # spatial: every pair
    assert _slots.slot_count(swarm.replace(separation="temporal"), default) == 80
    assert _slots.culls(swarm.replace(separation="temporal"), default)
    assert _slots.slot_count(swarm, few) == 10 and _slots.slot_count(swarm, many) == 190
    with pytest.raises(ValueError, match="pair_slots"):
        SolverConfig(pair_slots=-1)


def test_pair_numbers_invert_the_pair_order():
    for m in (2, 5, 17):
        numbers = np.asarray(_slots.pair_numbers(_slots.all_pairs(m), m))
        np.testing.assert_array_equal(numbers, np.arange(m * (m - 1) // 2))


def test_the_initial_slots_hold_the_nearest_pairs_in_pair_order(fleet):
    scen, free = fleet
    config = SolverConfig(pair_slots=30)
    pairs = np.asarray(_slots.initial_pairs(free, scen, config))
    numbers = np.asarray(_slots.pair_numbers(pairs, scen.num_vehicles))
    assert pairs.shape == (30, 2) and np.all(np.diff(numbers) > 0)
    bounds = _bounds(scen, free)
    others = np.setdiff1d(np.arange(bounds.size), numbers)
    assert bounds[numbers].max() <= bounds[others].min()


def test_the_recull_keeps_the_pairs_that_stay_and_starts_the_new_ones_afresh(fleet, rng):
    scen, free = fleet
    m, slots, per_slot = scen.num_vehicles, 20, 3
    config = SolverConfig(pair_slots=slots, separation_trackers=per_slot)
    bounds = _bounds(scen, free)
    order = np.argsort(bounds, kind="stable")
    # Half the slots hold near pairs, half the farthest pairs, shuffled.
    start = rng.permutation(np.concatenate([order[:10], order[-10:]]))
    pairs = _slots.all_pairs(m)[start]
    trackers = rng.uniform(size=(slots, per_slot, 2))
    kinematic = rng.uniform(size=7)
    multipliers = np.concatenate([kinematic, rng.uniform(0.1, 1.0, size=slots * per_slot)])
    new_pairs, new_trackers, new_multipliers = map(
        np.asarray, _slots.recull(pairs, trackers, multipliers, free, scen, config)
    )
    numbers = np.asarray(_slots.pair_numbers(new_pairs, m))
    assert len(set(numbers.tolist())) == slots  # distinct pairs
    near = bounds < _slots.REACH * float(scen.min_separation)
    assert near.sum() >= slots  # every slot is wanted by a near pair
    assert bounds[numbers].max() <= bounds[np.setdiff1d(np.arange(bounds.size), numbers)].min()
    kept = numbers == start
    np.testing.assert_array_equal(kept, np.isin(start, order[:10]))  # the near half stays
    np.testing.assert_array_equal(new_trackers[kept], trackers[kept])
    spread = np.asarray(_slots.spread_trackers(slots, config))
    np.testing.assert_array_equal(new_trackers[~kept], spread[~kept])
    separation = new_multipliers[7:].reshape(slots, per_slot)
    np.testing.assert_array_equal(separation[kept], multipliers[7:].reshape(slots, -1)[kept])
    assert np.all(separation[~kept] == 0.0)
    np.testing.assert_array_equal(new_multipliers[:7], kinematic)
    # At the same point a second re-cull changes nothing.
    again = _slots.recull(new_pairs, new_trackers, new_multipliers, free, scen, config)
    for before, after in zip((new_pairs, new_trackers, new_multipliers), again, strict=True):
        np.testing.assert_array_equal(before, np.asarray(after))


def test_far_pairs_do_not_displace_one_another(fleet):
    scen, free = fleet
    m, bounds = scen.num_vehicles, _bounds(scen, free)
    far = np.flatnonzero(bounds >= _slots.REACH * float(scen.min_separation))
    near = np.flatnonzero(bounds < _slots.REACH * float(scen.min_separation))
    slots = len(near) + 5  # more slots than near pairs: five hold far pairs
    config = SolverConfig(pair_slots=slots, separation_trackers=1)
    start = np.concatenate([near, far[-5:]])  # the five farthest of the far pairs
    pairs = _slots.all_pairs(m)[start]
    new_pairs, _, _ = _slots.recull(
        pairs, np.full((slots, 1, 2), 0.5), np.zeros(slots), free, scen, config
    )
    np.testing.assert_array_equal(np.asarray(_slots.pair_numbers(new_pairs, m)), start)


def test_every_pair_lays_the_slots_out_over_all_pairs(rng):
    m, per_slot, kinematic = 6, 2, 5
    numbers = np.array([[3, 0, 11, 7], [14, 2, 9, 4]])  # two lanes, four slots each
    pairs = _slots.all_pairs(m)[numbers]
    trackers = rng.uniform(size=(2, 4, per_slot, 2))
    multipliers = rng.uniform(size=(2, kinematic + 4 * per_slot))
    full_trackers, full_multipliers = _slots.every_pair(pairs, trackers, multipliers, m)
    assert full_trackers.shape == (2, 15, per_slot, 2)
    assert full_multipliers.shape == (2, kinematic + 15 * per_slot)
    separation = full_multipliers[:, kinematic:].reshape(2, 15, per_slot)
    for lane in range(2):
        np.testing.assert_array_equal(full_trackers[lane, numbers[lane]], trackers[lane])
        np.testing.assert_array_equal(
            separation[lane, numbers[lane]], multipliers[lane, kinematic:].reshape(4, -1)
        )
        others = np.setdiff1d(np.arange(15), numbers[lane])
        assert np.all(separation[lane, others] == 0.0)
        np.testing.assert_array_equal(full_trackers[lane, others], [[[0.25] * 2, [0.75] * 2]] * 11)
    np.testing.assert_array_equal(full_multipliers[:, :kinematic], multipliers[:, :kinematic])
    # Without culling the layout is the slots'.
    every = _slots.all_pairs(m)[None].repeat(2, 0)
    trackers, multipliers = rng.uniform(size=(2, 15, per_slot, 2)), rng.uniform(size=(2, 35))
    same = _slots.every_pair(every, trackers, multipliers, m)
    np.testing.assert_array_equal(same[0], trackers)
    np.testing.assert_array_equal(same[1], multipliers)


def test_a_culled_solve_is_checked_over_all_pairs():
    scen = scenarios.generate(2, 2, "swarm", num_vehicles=10, separation="temporal")
    config = SolverConfig(pair_slots=12, group_size=2, batch_size=2)
    solution = jaxbez.solve(scen, config=config)
    success = np.asarray(solution.success)
    assert success.any()
    check = verify(scen, solution.ctrl)
    assert np.all(np.asarray(check.passed)[success])
    # The reported separation is the closest approach over all 45 pairs.
    approach = distance.pairwise_closest_approach(solution.ctrl)
    np.testing.assert_allclose(
        np.asarray(solution.achieved_separation)[success],
        np.asarray(approach.lower).min(-1)[success],
        atol=1e-3,
    )
    assert solution.trackers.shape == (2, 45, config.separation_trackers, 2)
    kinematic = scen.num_vehicles * sum(kinematic_sizes(scen.degree, config))
    assert solution.multipliers.shape[1] == kinematic + 45 * config.separation_trackers
