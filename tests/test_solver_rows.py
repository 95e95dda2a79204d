"""Tests of jaxbez.solver.rows: the scaled rows, their closed-form Jacobians, the scaling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbez import distance, problem, scenarios
from jaxbez.distance import tracking
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig, _tracked, rows
from jaxbez.solver._linearization import DENSE_UP_TO


def _planar(scen):
    """The same scenarios projected on x-y (d = 2)."""
    fields = {name: np.array(value) for name, value in scen.as_numpy().items()}
    degree = int(fields.pop("degree"))
    for name in ("start", "start_velocity", "final", "final_velocity", "centre"):
        fields[name] = fields[name][..., :2]
    return Scenario(**fields, degree=degree)


SHAPES = {  # (m, degree, d): the range, ends included
    "paper": lambda: scenarios.generate(7, 1, "paper")[0],
    "m2-degree4-planar": lambda: _planar(
        scenarios.generate(7, 1, "paper", num_vehicles=2, degree=4)
    )[0],
    "m5-degree7": lambda: scenarios.generate(7, 1, "swarm", num_vehicles=5, degree=7)[0],
    # More vehicles than DENSE_UP_TO: the products go through the pair blocks.
    "m10-temporal": lambda: scenarios.generate(
        7, 1, "swarm", num_vehicles=10, separation="temporal"
    )[0],
    # The zones preset: spheres, towers and padding, and the airframe limits' rows after
    # the airspace's (the climb limit NaN: rows -1), at degree 6.
    "zones": lambda: scenarios.generate(7, 1, "zones", degree=6, max_climb_angle=np.nan)[0],
}


@pytest.mark.parametrize(
    ("mode", "shape"),
    [
        pytest.param("certified", "paper", marks=pytest.mark.slow),
        pytest.param("sampled", "paper", marks=pytest.mark.slow),
        pytest.param("certified", "m2-degree4-planar", marks=pytest.mark.slow),
        pytest.param("certified", "m5-degree7", marks=pytest.mark.slow),
        pytest.param("certified", "m10-temporal", marks=pytest.mark.slow),
        pytest.param("certified", "zones", marks=pytest.mark.slow),
    ],
)
def test_closed_form_jacobian_equals_the_dense_one(mode, shape):
    config = SolverConfig(mode=mode)
    scen = SHAPES[shape]()
    x0 = problem.initial_guess(scen, "random", key=jax.random.key(1), spread=500.0)
    scale = rows.scaling(x0, scen, config)
    z = 0.1 * jax.random.normal(jax.random.key(2), (x0.size,))
    trackers = _tracked.initial_trackers(z, scale, scen, config)

    def tracked(z, trackers):
        return _tracked.tracked_rows(z, scale, scen, trackers, config)

    lin = jax.jit(lambda z, t: _tracked.tracked_jacobian(z, scale, scen, t, config))(z, trackers)
    dense = jax.jit(jax.jacfwd(tracked))(z, trackers)
    values = jax.jit(tracked)(z, trackers)
    np.testing.assert_allclose(lin.values, values, rtol=1e-12, atol=1e-14)
    # Where two tracked points touch (planar paths cross) the norm has no gradient
    # and the rows use a separating normal instead (tested on its own below):
    # nonzero, where automatic differentiation gives a direction of round-off.
    touching = np.asarray(values) >= 1.0 + config.constraint_margin - 1e-6
    matrix = np.asarray(lin.dense())
    np.testing.assert_allclose(matrix[~touching], dense[~touching], rtol=1e-10, atol=1e-12)
    assert np.all(np.isfinite(matrix)) and np.all(np.abs(matrix[touching]).max(1) > 0)
    assert lin.dense().shape == (values.shape[0], x0.size)
    # The closed-form rows are problem.constraints' rows (plus the margin) and the
    # distances at the trackers.
    cold = jax.jit(lambda z: rows.cold_rows(z, scale, scen, config))(z)
    order = rows.kinematic_order(
        scen.num_vehicles, scen.degree, config, scen.limits, scen.num_zones
    )
    # (the zones' rows, |P - c|^2 / r^2 of points km away, carry more rounding)
    np.testing.assert_allclose(values[order], cold[: len(order)], rtol=1e-12, atol=1e-12)
    ctrl = problem.control_points(scale.free(z), scen)
    i, j = distance.pair_indices(scen.num_vehicles)
    if scen.separation == "temporal":  # trackers at one instant
        np.testing.assert_array_equal(trackers[..., 0], trackers[..., 1])
    sep = jax.vmap(lambda a, b, t: tracking.tracked_distances(a, b, t, 0))(
        ctrl[i], ctrl[j], trackers
    )
    expected = 1.0 - sep.reshape(-1) / scen.min_separation + config.constraint_margin
    np.testing.assert_allclose(values[len(order) :], expected, atol=1e-13)
    # Along a line (the line search's trials) the closed form is the rows at each point.
    direction = 0.05 * jax.random.normal(jax.random.key(4), z.shape)
    rates = 0.5 ** jnp.arange(11.0)
    along = jax.jit(
        lambda z, t, d, r: _tracked.tracked_rows_along(z, scale, scen, t, d, r, config)
    )(z, trackers, direction, rates)
    points = z + rates[:, None] * direction
    at_each = jax.jit(jax.vmap(tracked, in_axes=(0, None)))(points, trackers)
    np.testing.assert_allclose(along, at_each, rtol=1e-12, atol=1e-13)
    # The structured products are the dense ones.
    assert (scen.num_vehicles > DENSE_UP_TO) == (shape == "m10-temporal")
    weights = jax.random.uniform(jax.random.key(3), values.shape)
    np.testing.assert_allclose(lin.transpose_times(weights), matrix.T @ weights, atol=1e-12)
    np.testing.assert_allclose(lin.times(direction), matrix @ direction, atol=1e-12)
    np.testing.assert_allclose(
        lin.gram(weights), matrix.T @ (weights[:, None] * matrix), atol=1e-11
    )


def test_kinematic_order_is_a_permutation_into_block_order():
    config = SolverConfig()
    order = rows.kinematic_order(3, 5, config)
    sizes = rows.kinematic_sizes(5, config)
    assert sorted(order.tolist()) == list(range(3 * sum(sizes)))
    # Block order: speed_min of vehicles 0, 1, 2, then speed_max, ...; the first row of
    # vehicle 1's speed_min block is vehicle-major row sum(sizes).
    assert order[sizes[0]] == sum(sizes)
    assert order[3 * sizes[0]] == sizes[0]  # speed_max of vehicle 0


def test_scaling_maps_free_points_and_back_and_normalises_the_cost():
    scen = scenarios.generate(2, 1, "paper")[0]
    config = SolverConfig()
    x0 = problem.initial_guess(scen, "45deg")
    scale = rows.scaling(x0, scen, config)
    np.testing.assert_allclose(scale.free(jnp.zeros(x0.size)), x0)
    x = x0 + 123.0
    np.testing.assert_allclose(scale.free(scale.variables(x)), x, rtol=1e-15, atol=1e-9)
    np.testing.assert_allclose(rows.cost(jnp.zeros(x0.size), scale, scen, config), 1.0)
    np.testing.assert_allclose(float(scale.cost), float(problem.objective(x0, scen)), rtol=1e-15)


def test_separating_normal_is_a_unit_normal_of_both_tangents():
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(2, 8, 3))
    normal = np.asarray(_tracked.separating_normal(jnp.asarray(a), jnp.asarray(b)))
    np.testing.assert_allclose(np.linalg.norm(normal, axis=-1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.sum(normal * a, -1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(normal * b, -1), 0.0, atol=1e-12)
    # Parallel tangents: still a unit normal of the tangent; 2-D: the tangent's normal.
    parallel = np.asarray(_tracked.separating_normal(jnp.asarray(a), jnp.asarray(2.0 * a)))
    np.testing.assert_allclose(np.sum(parallel * a, -1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(parallel, axis=-1), 1.0, rtol=1e-12)
    flat = np.asarray(_tracked.separating_normal(jnp.asarray(a[:, :2]), jnp.asarray(b[:, :2])))
    np.testing.assert_allclose(np.sum(flat * a[:, :2], -1), 0.0, atol=1e-12)
