"""Tests of jaxbez.distance.branch_and_bound: certified enclosures against brute force and
closed forms, budgets, batching."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from distance_cases import DEGREE_PAIRS, TOL, check_certified, random_pair

from jaxbez import bezier, distance
from jaxbez.distance import branch_and_bound


# Every degree pair in 3-D; in the plane (the same search, compiled again per shape) the
# lowest, a mixed and the highest degrees.
@pytest.mark.slow
@pytest.mark.parametrize(
    ("n", "m", "d"), [(n, m, 3) for n, m in DEGREE_PAIRS] + [(1, 1, 2), (4, 5, 2), (9, 1, 2)]
)
def test_min_distance_encloses_brute_force_on_random_pairs(rng, n, m, d):
    pairs = [random_pair(rng, n, m, d) for _ in range(75)]  # 14 groups: 1050 pairs
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    result = distance.min_distance(a, b, tol=TOL)
    assert result.lower.shape == (75,)
    assert bool(jnp.all(result.lower <= result.upper))
    for k, (pa, pb) in enumerate(pairs):
        check_certified(jax.tree.map(lambda x, k=k: x[k], result), pa, pb)
    # On these ordinary pairs the default budget converges.
    assert bool(jnp.all(result.converged))


def _hard_cases():
    line = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    curve = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [2.0, -1.0, 0.0], [3.0, 0.0, 1.0]])
    point = np.array([[0.3, 2.0, 0.0]] * 4)
    km = 1000.0
    return {
        "crossing lines": (line, np.array([[0.5, -1.0, 0.0], [0.5, 1.0, 0.0]]), 0.0),
        "parallel lines": (line, line + np.array([0.0, 0.7, 0.0]), 0.7),
        "parallel, shifted": (line, line + np.array([2.0, 0.7, 0.0]), np.hypot(1.0, 0.7)),
        "collinear overlap": (line, line + np.array([0.5, 0.0, 0.0]), 0.0),
        "identical curves": (curve, curve.copy(), 0.0),
        "reversed curve": (curve, curve[::-1].copy(), 0.0),
        "shared endpoint": (curve, curve[::-1] + (curve[-1] - curve[0]), 0.0),
        "point and line": (point[:2], line, 2.0),
        "point and point": (point, point + np.array([0.0, 0.0, 3.0]), 3.0),
        "degenerate same point": (point, point.copy(), 0.0),
        "elevated line overlaps": (np.asarray(bezier.elevate(line, 5)), line, 0.0),
        "near miss over km": (
            km * np.array([[-5, 0, 0], [-3, 0.1, 0], [0, 0.2, 0], [3, 0.1, 0], [5, 0, 0.0]]),
            km
            * np.array(
                [[0, -5, 0.08], [0.1, -2, 0.08], [0.2, 0, 0.08], [0.1, 2, 0.08], [0, 5, 0.08]]
            ),
            None,
        ),
    }


@pytest.mark.parametrize("case", list(_hard_cases()))
def test_min_distance_hard_cases(case):
    a, b, expected = _hard_cases()[case]
    result = distance.min_distance(a, b, tol=TOL)
    assert bool(result.converged), result
    check_certified(result, a, b, expected)
    if expected is not None:
        assert abs(float(result.upper) - expected) <= TOL + 1e-12


def test_near_miss_paths_typical_of_deconfliction(rng):
    """Kilometre paths passing 50-100 m apart: the case the solver cares about."""
    km = 1000.0
    for _ in range(20):
        gap = rng.uniform(50.0, 100.0)
        base = np.linspace(-5 * km, 5 * km, 6)
        a = np.stack([base, rng.normal(0, 300, 6), np.zeros(6)], -1)
        a[:, 1] -= a[:, 1].max()  # a stays at y <= 0 ...
        b = np.stack([base + rng.normal(0, 100, 6), rng.normal(0, 300, 6), np.zeros(6)], -1)
        b[:, 1] += gap - b[:, 1].min()  # ... b's hull at y >= gap
        result = distance.min_distance(a, b, tol=TOL)
        assert bool(result.converged)
        reference = check_certified(result, a, b)
        assert reference >= gap - 1e-9  # convex hulls are gap apart


@pytest.mark.slow
def test_budget_exhaustion_keeps_the_bound_certified(rng):
    """With a tiny budget the search stops early: still lower <= true <= upper."""
    for _ in range(10):
        a, b = random_pair(rng, 5, 5, 3)
        for kwargs in (dict(max_iterations=0), dict(max_iterations=2, capacity=16, batch=2)):
            result = distance.min_distance(a, b, tol=1e-12, **kwargs)
            check_certified(result, a, b)
    # Capacity overflow: many near-tied pairs (identical long wiggly curves, offset).
    wiggle = np.stack([np.linspace(0, 1, 10), 0.05 * (-1.0) ** np.arange(10)], -1)
    shifted = wiggle + np.array([0.0, 0.3])
    result = distance.min_distance(
        wiggle, shifted, tol=1e-12, capacity=16, batch=4, max_iterations=30
    )
    check_certified(result, wiggle, shifted)


def test_a_new_iteration_budget_runs_the_same_compiled_search(rng):
    """``max_iterations`` is an argument of the compiled search, not a constant in it."""
    a, b = random_pair(rng, 3, 2, 3)
    budget = dict(tol=1e-12, capacity=16, batch=2, retry=False)
    distance.min_distance(a, b, max_iterations=1, **budget)
    compiled = branch_and_bound._min_distance_flat._cache_size()
    for limit in (0, 3, 7):
        result = distance.min_distance(a, b, max_iterations=limit, **budget)
        assert int(result.iterations) == limit  # tol 1e-12 is not reached in 7 steps
        check_certified(result, a, b)
    assert branch_and_bound._min_distance_flat._cache_size() == compiled


@pytest.mark.slow
def test_batched_equals_loop_and_broadcasting(rng):
    pairs = [random_pair(rng, 4, 3, 3) for _ in range(6)]
    a = np.stack([p[0] for p in pairs]).reshape(2, 3, 5, 3)
    b = np.stack([p[1] for p in pairs]).reshape(2, 3, 4, 3)
    batched = distance.min_distance(a, b)
    assert batched.upper.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            single = distance.min_distance(a[i, j], b[i, j])
            np.testing.assert_allclose(batched.upper[i, j], single.upper, rtol=1e-13)
            np.testing.assert_allclose(batched.lower[i, j], single.lower, rtol=1e-13)
    # One curve against a batch broadcasts.
    one = distance.min_distance(a[0, 0], b)
    np.testing.assert_allclose(one.upper[0, 0], batched.upper[0, 0], rtol=1e-13)
    assert one.upper.shape == (2, 3)


@pytest.mark.slow
def test_pairwise_min_distance_orders_pairs(rng):
    ctrl = rng.normal(size=(2, 4, 6, 3)) + np.arange(4)[:, None, None] * 3.0
    result = distance.pairwise_min_distance(ctrl)
    assert result.upper.shape == (2, 6)
    i, j = distance.pair_indices(4)
    np.testing.assert_array_equal(i, [0, 0, 0, 1, 1, 2])
    np.testing.assert_array_equal(j, [1, 2, 3, 2, 3, 3])
    for k in range(6):
        single = distance.min_distance(ctrl[1, i[k]], ctrl[1, j[k]])
        np.testing.assert_allclose(result.upper[1, k], single.upper, rtol=1e-13)


@pytest.mark.slow
def test_jit_and_vmap_of_min_distance(rng):
    a, b = random_pair(rng, 5, 5, 3)
    eager = distance.min_distance(a, b)
    jitted = jax.jit(distance.min_distance)(a, b)
    np.testing.assert_allclose(jitted.upper, eager.upper, rtol=1e-13)
    stacked = jax.vmap(distance.min_distance)(jnp.stack([a, a]), jnp.stack([b, b]))
    np.testing.assert_allclose(stacked.lower, [eager.lower] * 2, rtol=1e-13)


@pytest.mark.slow
def test_retry_converges_side_by_side_paths_and_stays_certified():
    """Formation-like paths 60 m apart: a long near-tie that overflows small frontiers."""
    x = np.linspace(-5000.0, 5000.0, 6)
    a = np.stack([x, 200.0 * np.sin(x / 2000.0), np.zeros(6)], -1)
    b = a + np.array([0.0, 60.0, 0.0]) + np.array([0, 3.0, -2.0, 4.0, -1.0, 0])[:, None] * [0, 1, 0]
    small = dict(capacity=16, batch=2, max_iterations=40)
    once = distance.min_distance(a, b, tol=1e-6, retry=False, **small)
    twice = distance.min_distance(a, b, tol=1e-6, retry=True, **small)
    assert not bool(once.converged)  # the small budget alone does not suffice ...
    check_certified(once, a, b)
    assert float(twice.upper - twice.lower) <= float(once.upper - once.lower)
    check_certified(twice, a, b)  # ... and the retry stays certified
    assert float(twice.lower) >= float(once.lower)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: distance.min_distance(np.zeros((3, 2)), np.zeros((3, 3))), "same dimension"),
        (lambda: distance.min_distance(np.zeros((3, 2)), np.zeros((3, 2)), tol=0.0), "tol"),
        (lambda: distance.min_distance(np.zeros((2, 3, 2)), np.zeros((3, 3, 2))), "broadcast"),
        (
            lambda: distance.min_distance(np.zeros((3, 2)), np.zeros((3, 2)), capacity=8),
            "do not fit capacity",
        ),
        (
            lambda: distance.min_distance(np.zeros((3, 2)), np.zeros((3, 2)), batch=100),
            "batch must be",
        ),
        (lambda: distance.pairwise_min_distance(np.zeros((1, 3, 2))), "m >= 2"),
        (lambda: distance.separation(np.zeros((3, 2)), np.zeros((3, 2)), depth=13), "depth"),
        (lambda: distance.paper_min_distance(np.zeros((3, 2)), np.zeros((3, 2)), -1.0), "e_min"),
    ],
)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_search_of_one_pair_is_min_distance_without_the_retry(rng):
    # The unchecked one-pair search (what the solver's final check vmaps) is the
    # batched function's kernel: the same numbers, pair by pair.
    a, b = random_pair(rng, 5, 5, 3)
    budget = dict(capacity=64, batch=8, max_iterations=200, initial_depth=2)
    one = jax.jit(lambda a, b: branch_and_bound.search(a, b, TOL, **budget))(a, b)
    full = distance.min_distance(a, b, tol=TOL, retry=False, **budget)
    for field in one._fields:
        np.testing.assert_array_equal(np.asarray(getattr(one, field)), getattr(full, field))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_of_the_bounds_is_the_envelope_gradient(seed):
    # Random cubic/quintic pair, well apart so the closest pair is unique: the
    # gradient of lower and upper with respect to both curves' control points equals
    # central differences of the certified minimum itself (searched again each time).
    rng = np.random.default_rng(seed)
    a = jnp.asarray(rng.normal(size=(4, 3)))
    b = jnp.asarray(rng.normal(size=(6, 3)) + np.array([4.0, 0.0, 0.0]))
    tol = 1e-12

    def bound(a, b, side):
        return getattr(distance.min_distance(a, b, tol=tol), side)

    step = 1e-5
    for side in ("lower", "upper"):
        grad_a, grad_b = jax.grad(bound, argnums=(0, 1))(a, b, side)
        for grad, which in ((grad_a, 0), (grad_b, 1)):
            fd = np.zeros(grad.shape)
            for index in np.ndindex(grad.shape):
                args = [a, b]
                plus, minus = list(args), list(args)
                plus[which] = args[which].at[index].add(step)
                minus[which] = args[which].at[index].add(-step)
                fd[index] = (bound(*plus, "upper") - bound(*minus, "upper")) / (2 * step)
            np.testing.assert_allclose(grad, fd, atol=1e-6)
            assert np.abs(grad).max() > 1e-2  # a real gradient, not a silent zero


@pytest.mark.slow
def test_bounds_keep_their_values_and_non_finite_input_stays_marked():
    a = jnp.array([[0.0, 0.0], [1.0, 0.0]])
    b = jnp.array([[0.0, 1.0], [1.0, 2.0]])
    found = distance.min_distance(a, b)
    assert float(found.upper) == 1.0 and float(found.lower) <= 1.0
    broken = distance.min_distance(a.at[0, 0].set(jnp.nan), b)
    assert not bool(jnp.isfinite(broken.upper) & broken.converged)
