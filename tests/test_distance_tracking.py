"""Tests of jaxbez.distance.tracking: local minima and the trackers that follow them."""

import jax.numpy as jnp
import numpy as np
import pytest
from distance_cases import TOL, np_evaluate, random_pair
from jax.test_util import check_grads

from jaxbez import distance
from jaxbez.distance import tracking


def test_local_min_distance_is_an_upper_bound_and_usually_exact(rng):
    pairs = [random_pair(rng, 5, 5, 3) for _ in range(60)]
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    local, s, t = distance.local_min_distance(a, b, num_samples=32, num_starts=4)
    certified = distance.min_distance(a, b, tol=TOL)
    # The distance of two actual curve points, never below the certified lower bound ...
    on_curves = np.linalg.norm(
        np.stack(
            [
                np_evaluate(pa, float(si))[0] - np_evaluate(pb, float(ti))[0]
                for (pa, pb), si, ti in zip(pairs, s, t, strict=True)
            ]
        ),
        axis=-1,
    )
    np.testing.assert_allclose(local, on_curves, rtol=1e-12, atol=1e-12)
    assert bool(jnp.all(local >= certified.lower - 1e-12))
    # ... and on ordinary pairs it finds the global minimum (within TOL) nearly always.
    exact = np.asarray(local - certified.upper <= TOL + 1e-12 * np.abs(certified.upper))
    assert exact.mean() >= 0.9, exact.mean()


def test_local_min_distance_gradient_matches_finite_differences(rng):
    checked = 0
    while checked < 5:
        a, b = random_pair(rng, 5, 5, 3)
        a, b = a / np.max(np.abs(a)), b / np.max(np.abs(a))
        if float(distance.min_distance(a, b).lower) < 0.1:
            continue  # intersecting pairs have a zero, kinked distance

        def fn(x, y):
            return distance.local_min_distance(x, y, num_samples=32, refine_steps=12)[0]

        check_grads(fn, (a, b), order=1, modes=("rev",), eps=1e-6, atol=1e-4, rtol=1e-4)
        checked += 1


@pytest.mark.slow
def test_trackers_follow_their_minimum_and_adopt_a_closer_one():
    # Two horizontal lines that meet a vertical one: a wide U and a bar through it.
    u_shape = jnp.array([[0.0, 1.0], [0.0, -1.0], [2.0, -1.0], [2.0, 1.0]])
    bar = jnp.array([[-0.5, 0.5], [2.5, 0.5]])
    trackers = tracking.initial_trackers(u_shape, bar, 32, 4, 2)
    # Two distinct local minima (the bar crosses both arms), both at distance ~0.
    assert float(jnp.max(jnp.abs(trackers[0] - trackers[1]))) > 0.1
    rows = tracking.tracked_distances(u_shape, bar, trackers, 4)
    np.testing.assert_allclose(rows, 0.0, atol=1e-6)
    # A tracker stuck in a far basin is replaced by the grid's closer pair.
    far = jnp.array([[1.0, 0.0], [1.0, 0.0]])  # both slots on the bar's far end
    updated = tracking.update_trackers(u_shape, bar, far, 16, 4)
    assert float(jnp.min(tracking.tracked_distances(u_shape, bar, updated, 4))) < 1e-3


def test_refine_only_trackers_descend_but_adopt_no_new_basin():
    # A wide U and a bar through both arms. One tracker starts near the right crossing
    # and descends onto it; the other sits at a stationary pair (the U's bottom middle
    # below the bar's middle, 1 apart) and stays: without the grid search nothing
    # offers it the left crossing.
    u_shape = jnp.array([[0.0, 1.0], [0.0, -1.0], [2.0, -1.0], [2.0, 1.0]])
    bar = jnp.array([[-0.5, 0.5], [2.5, 0.5]])
    start = jnp.array([[0.85, 0.8], [0.5, 0.5]])
    before = np.asarray(tracking.tracked_distances(u_shape, bar, start, 0))
    refined = tracking.refine_trackers(u_shape, bar, start, 4)
    after = np.asarray(tracking.tracked_distances(u_shape, bar, refined, 0))
    assert np.all(after <= before + 1e-12)
    assert after[0] < 1e-3 < before[0]
    np.testing.assert_allclose(after[1], 1.0, atol=1e-9)
    np.testing.assert_allclose(refined[1], start[1], atol=1e-9)


@pytest.mark.slow
def test_local_min_pair_is_the_batched_function_pair_by_pair(rng):
    a, b = (rng.normal(size=(4, 6, 3)) for _ in range(2))
    batched = distance.local_min_distance(a, b, num_samples=16, num_starts=2, refine_steps=3)
    for k in range(4):
        one = tracking.local_min_pair(jnp.asarray(a[k]), jnp.asarray(b[k]), 16, 2, 3)
        np.testing.assert_allclose(
            [float(x) for x in one], [float(x[k]) for x in batched], rtol=1e-12, atol=1e-14
        )
