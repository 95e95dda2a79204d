"""Tests of jaxbez.distance.separation: the differentiable separations and their bounds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from distance_cases import np_evaluate, random_pair
from jax.test_util import check_grads

from jaxbez import bezier, distance


@pytest.mark.slow
def test_polygon_deviation_bounds_curve_to_polygon_distance(rng):
    """The Nairn-Peters-Lutterkort bound, checked pointwise at Greville pairing."""
    s = np.linspace(0.0, 1.0, 401)
    for n in range(1, 10):
        for depth in (0, 2):
            ctrl = rng.normal(size=(n + 1, 3))
            bound = float(distance.polygon_deviation(ctrl, depth=depth))
            worst = 0.0
            for piece in np.asarray(bezier.subdivide(ctrl, depth)):
                curve = np_evaluate(piece, s)
                polygon = np.stack(
                    [np.interp(s, np.linspace(0, 1, n + 1), piece[:, k]) for k in range(3)], -1
                )
                worst = max(worst, np.max(np.linalg.norm(curve - polygon, axis=-1)))
            assert worst <= bound * (1 + 1e-12) + 1e-15
            if n == 2 and depth == 0:  # sharp for quadratics
                assert worst >= 0.999 * bound


@pytest.mark.slow
@pytest.mark.parametrize("depth", [1, 2, 3, 4])
def test_separation_error_within_its_margin(rng, depth):
    pairs = [random_pair(rng, 5, 5, 3) for _ in range(60)]
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    sep = distance.separation(a, b, depth=depth)
    margin = distance.separation_margin(a, b, depth=depth)
    certified = distance.min_distance(a, b, tol=1e-9)
    scale = jnp.maximum(jnp.max(jnp.abs(a), (-2, -1)), jnp.max(jnp.abs(b), (-2, -1)))
    slack = 1e-12 * scale + 1e-9
    assert bool(jnp.all(sep - margin <= certified.upper + slack))
    assert bool(jnp.all(sep + margin >= certified.lower - slack))
    # The polygon's segments contain points on the curve (piece endpoints) ...
    assert bool(jnp.all(sep <= distance.paper_min_distance(a, b, 1e9, max_depth=depth)[0] + slack))


@pytest.mark.slow
@pytest.mark.parametrize("depth", [1, 3])
def test_certified_separation_is_a_tighter_lower_bound(rng, depth):
    pairs = [random_pair(rng, 5, 4, 3) for _ in range(60)]
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    bound = distance.certified_separation(a, b, depth=depth)
    global_bound = distance.separation(a, b, depth=depth) - distance.separation_margin(
        a, b, depth=depth
    )
    certified = distance.min_distance(a, b, tol=1e-9)
    scale = jnp.maximum(jnp.max(jnp.abs(a), (-2, -1)), jnp.max(jnp.abs(b), (-2, -1)))
    assert bool(jnp.all(bound <= certified.upper + 1e-12 * scale + 1e-9))
    assert bool(jnp.all(bound >= global_bound - 1e-12 * scale))
    assert bool(jnp.any(bound > global_bound + 1e-6 * scale))  # strictly tighter somewhere
    pairwise = distance.pairwise_certified_separation(jnp.stack([a[:5], a[5:10]], 1))
    np.testing.assert_allclose(pairwise[:, 0], distance.certified_separation(a[:5], a[5:10]))


def test_separation_margin_shrinks_fourfold_per_level(rng):
    ctrl = jnp.asarray(rng.normal(size=(6, 3)))
    margins = [float(distance.polygon_deviation(ctrl, depth=k)) for k in range(2, 8)]
    ratios = np.array(margins[:-1]) / np.array(margins[1:])
    assert np.all(ratios > 3.0)
    assert np.all(ratios < 5.0)


@pytest.mark.slow
def test_separation_gradient_matches_finite_differences(rng):
    functions = [
        jax.jit(lambda x, y, f=f: f(x, y, depth=3))
        for f in (distance.separation, distance.separation_margin, distance.certified_separation)
    ]
    checked = 0
    while checked < 8:
        a, b = random_pair(rng, 5, 5, 3)
        a, b = a / np.max(np.abs(a)), b / np.max(np.abs(a))
        if float(distance.separation(a, b)) < 0.1:
            continue  # intersecting pairs have a zero, kinked distance
        for fn in functions:
            check_grads(fn, (a, b), order=1, modes=("rev",), eps=1e-7, atol=1e-5, rtol=1e-5)
        checked += 1


def test_separation_gradient_is_finite_when_curves_touch():
    line = jnp.array([[0.0, 0.0], [1.0, 0.0]])
    other = jnp.array([[0.5, -1.0], [0.5, 1.0]])
    grads = jax.grad(lambda x, y: distance.separation(x, y), argnums=(0, 1))(line, other)
    assert float(distance.separation(line, other)) == 0.0
    assert all(np.all(np.isfinite(np.asarray(g))) for g in grads)


@pytest.mark.slow
def test_pairwise_separation_matches_pairs(rng):
    ctrl = jnp.asarray(rng.normal(size=(3, 4, 6, 3)))
    value, margin = distance.pairwise_separation(ctrl, depth=2)
    assert value.shape == margin.shape == (3, 6)
    i, j = distance.pair_indices(4)
    for k in range(6):
        np.testing.assert_allclose(
            value[:, k], distance.separation(ctrl[:, i[k]], ctrl[:, j[k]], depth=2), rtol=1e-14
        )
        np.testing.assert_allclose(
            margin[:, k],
            distance.separation_margin(ctrl[:, i[k]], ctrl[:, j[k]], depth=2),
            rtol=1e-14,
        )


@pytest.mark.slow
def test_pruned_certified_separation_is_certified_and_matches_full_search(rng):
    pairs = [random_pair(rng, 5, 5, 3) for _ in range(40)]
    a = jnp.asarray(np.stack([p[0] for p in pairs]))
    b = jnp.asarray(np.stack([p[1] for p in pairs]))
    certified = distance.min_distance(a, b, tol=1e-9)
    scale = jnp.maximum(jnp.max(jnp.abs(a), (-2, -1)), jnp.max(jnp.abs(b), (-2, -1)))
    for depth, keep in [(2, 2), (3, 8), (5, 16)]:
        bound = distance.pruned_certified_separation(a, b, depth=depth, keep=keep)
        assert bound.shape == (40,)
        assert bool(jnp.all(bound <= certified.upper + 1e-12 * scale + 1e-9))
    # Examining every piece pair gives the full certified_separation.
    full = distance.pruned_certified_separation(a, b, depth=2, keep=10_000)
    np.testing.assert_allclose(full, distance.certified_separation(a, b, depth=2), rtol=1e-12)
    # Deeper is tighter in the median (deviations shrink 4x per level).
    coarse = distance.pruned_certified_separation(a, b, depth=2, keep=8)
    fine = distance.pruned_certified_separation(a, b, depth=5, keep=16)
    assert float(jnp.median(fine - coarse)) > 0.0
    check_grads(
        jax.jit(lambda x, y: distance.pruned_certified_separation(x, y, depth=4, keep=8)),
        (a[0] / scale[0], b[0] / scale[0]),
        order=1,
        modes=("rev",),
        eps=1e-7,
        atol=1e-5,
        rtol=1e-5,
    )
