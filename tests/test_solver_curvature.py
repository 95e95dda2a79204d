"""Tests of jaxbez.solver._curvature: the rows' weighted second derivatives against autodiff."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbez import bezier, distance, problem, scenarios
from jaxbez.distance import temporal, tracking
from jaxbez.solver import SolverConfig, _tracked, rows
from jaxbez.solver import _curvature as curvature

CONFIG = SolverConfig()


def _instance(seed=0, k=1, **kwargs):
    scen = scenarios.generate(seed, k + 1, "paper", **kwargs)[k]
    x0 = problem.initial_guess(scen)
    scale = rows.scaling(x0, scen, CONFIG)
    z = 0.3 * jax.random.normal(jax.random.key(seed + 1), (x0.size,))
    return scen, scale, z


def _stationary_trackers(z, scale, scen):
    """Trackers refined to stationary points (where the following curvature is exact)."""
    ctrl = problem.control_points(scale.free(z), scen)
    pair_i, pair_j = distance.pair_indices(scen.num_vehicles)
    start = _tracked.initial_trackers(z, scale, scen, CONFIG)
    if scen.separation == "temporal":
        return jax.vmap(lambda a, b, t: temporal.refine_trackers(a, b, t, 30))(
            ctrl[pair_i], ctrl[pair_j], start
        )
    return jax.vmap(lambda a, b, t: tracking.refine_pairs(a, b, t, 30)[0])(
        ctrl[pair_i], ctrl[pair_j], start
    )


@pytest.mark.slow
@pytest.mark.parametrize("degree, extra", [(7, "none"), (6, "airframe-and-zones")])
def test_kinematic_curvature_is_the_hessian_of_the_weighted_rows(degree, extra):
    scen, scale, z = _instance(degree=degree)
    if extra != "none":  # every airframe limit, a sphere, a tower and a padded slot
        mid = np.asarray(scen.start[0] + scen.final[0]) / 2
        scen = scen.replace(
            max_turn_rate=0.05,
            max_load_factor=1.2,
            max_climb_angle=0.3,
            zone_centre=np.stack([mid, mid + 300.0, mid]),
            zone_radius=np.array([200.0, 150.0, np.nan]),
            zone_floor=np.array([np.nan, -np.inf, np.nan]),
            zone_ceiling=np.array([np.nan, np.inf, np.nan]),
        )
    trackers = _tracked.initial_trackers(z, scale, scen, CONFIG)
    values = _tracked.tracked_rows(z, scale, scen, trackers, CONFIG)
    count = values.shape[0] - trackers.shape[0] * trackers.shape[1]
    weights = jax.random.uniform(jax.random.key(5), values.shape).at[count:].set(0.0)

    def weighted(v):
        return weights @ _tracked.tracked_rows(v, scale, scen, trackers, CONFIG)

    expected = jax.jit(jax.hessian(weighted))(z)
    got = jax.jit(curvature.row_curvature, static_argnums=5)(
        z, scale, scen, trackers, weights, CONFIG
    )
    np.testing.assert_allclose(got, expected, atol=1e-12 * float(jnp.max(jnp.abs(expected))))
    # Block-diagonal: one vehicle's rows do not couple its variables with another's.
    local = got.shape[0] // scen.num_vehicles
    assert float(jnp.max(jnp.abs(got[:local, local:]))) == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("separation", ["spatial", "temporal"])
def test_separation_curvature_is_the_hessian_of_the_local_minimum_distance(separation):
    """With the trackers following the curves (the implicit function theorem at a
    stationary pair), the curvature is that of the local minimum of the distance
    (for temporal separation, of the distance at one instant)."""
    scen, scale, z = _instance(separation=separation)
    kind, _ = rows.tracker_kind(scen)
    trackers = _stationary_trackers(z, scale, scen)
    values = _tracked.tracked_rows(z, scale, scen, trackers, CONFIG)
    count = values.shape[0] - trackers.shape[0] * trackers.shape[1]
    pair_i, pair_j = distance.pair_indices(scen.num_vehicles)
    ctrl = problem.control_points(scale.free(z), scen)

    def half_distance2(st, p):
        if separation == "temporal":  # one parameter: the instant
            st = jnp.stack([st[0], st[0]])
        diff = bezier.evaluate(ctrl[pair_i[p]], st[:1]) - bezier.evaluate(ctrl[pair_j[p]], st[1:])
        return 0.5 * jnp.sum(diff**2)

    def followed(v, weights):
        ctrl = problem.control_points(scale.free(v), scen)
        moved, _ = jax.vmap(kind.follow_trackers)(ctrl[pair_i], ctrl[pair_j], trackers)
        return weights @ _tracked.tracked_rows(v, scale, scen, moved, CONFIG)

    @jax.jit
    def both(v, weights):  # one compilation for every row
        expected = jax.hessian(followed)(v, weights)
        return expected, curvature.row_curvature(v, scale, scen, trackers, weights, CONFIG)

    slope_of = jax.jit(jax.grad(half_distance2), static_argnums=1)
    tested = 0
    for row in range(count, values.shape[0]):
        p, k = divmod(row - count, trackers.shape[1])
        # Only at stationary pairs (interior parameters with a zero gradient): a
        # tracker held at an end with a nonzero slope in the other parameter is not.
        slope = slope_of(trackers[p, k], p)
        if separation == "temporal":
            slope = slope[:1]
            if not 1e-6 < float(trackers[p, k, 0]) < 1.0 - 1e-6:  # at an end: fixed points
                continue
        if float(jnp.max(jnp.abs(slope))) > 1e-4:
            continue
        tested += 1
        weights = jnp.zeros_like(values).at[row].set(1.0)
        expected, got = both(z, weights)
        # The refined trackers are stationary to ~1e-8 (the exact formula assumes 0).
        np.testing.assert_allclose(got, expected, atol=1e-6 * float(jnp.max(jnp.abs(expected))))
    assert tested >= 4


def test_one_vehicle_has_only_kinematic_rows():
    alone = scenarios.generate(0, 1, "paper", num_vehicles=1)[0]
    x0 = problem.initial_guess(alone)
    scale = rows.scaling(x0, alone, CONFIG)
    no_pairs = jnp.zeros((0, CONFIG.separation_trackers, 2))
    z = jnp.zeros(x0.size)
    count = _tracked.tracked_rows(z, scale, alone, no_pairs, CONFIG).shape[0]
    weights = jnp.linspace(0.0, 1.0, count)
    expected = jax.jit(
        jax.hessian(lambda v: weights @ _tracked.tracked_rows(v, scale, alone, no_pairs, CONFIG))
    )(z)
    got = jax.jit(curvature.row_curvature, static_argnums=5)(
        z, scale, alone, no_pairs, weights, CONFIG
    )
    np.testing.assert_allclose(got, expected, atol=1e-12 * float(jnp.max(jnp.abs(expected))))
