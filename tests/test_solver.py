"""Tests of jaxbez.solve: known optima, batching, statuses, multi-start, the paper preset.

Every test uses the default SolverConfig (one compilation per batch shape, shared
between tests); the batch shapes are few and small to keep the suite fast.
"""

from math import comb

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cases import crossing_pair, single_vehicle

from jaxbez import analysis, bezier, distance, problem, scenarios
from jaxbez.scenarios import Scenario
from jaxbez.solver import Solution, SolverConfig, Status, certify, scaled_problem, solve

# Success rate of the default config on the paper preset, measured by
# experiments/bench_solver.py on 4096 scenarios (docs/benchmarks.md).
BENCHMARK_SUCCESS = 0.795


def closed_form_minimum_energy(ctrl):
    """argmin of integral |P'|^2 over P2..P(n-2) with the other points fixed (linear algebra)."""
    n = ctrl.shape[0] - 1
    diff = np.zeros((n, n + 1))
    diff[np.arange(n), np.arange(n)], diff[np.arange(n), np.arange(1, n + 1)] = -n, n
    gram = np.array(
        [[comb(n - 1, i) * comb(n - 1, j) / (comb(2 * n - 2, i + j) * (2 * n - 1))
          for j in range(n)] for i in range(n)]
    )  # fmt: skip
    hessian = diff.T @ gram @ diff
    free, fixed = np.arange(2, n - 1), np.array([0, 1, n - 1, n])
    return np.linalg.solve(hessian[np.ix_(free, free)], -hessian[np.ix_(free, fixed)] @ ctrl[fixed])


def dense_check(solution: Solution, scen: Scenario, samples=2001):
    """An independent check of the successes: dense samples and certified distances."""
    s = jnp.linspace(0.0, 1.0, samples)
    for k in np.flatnonzero(np.asarray(solution.success)):
        ctrl, one = solution.ctrl[k], scen[k]
        speed = jnp.linalg.norm(
            bezier.evaluate(bezier.derivative(ctrl, 1, one.duration), s), axis=-1
        )
        accel = jnp.linalg.norm(
            bezier.evaluate(bezier.derivative(ctrl, 2, one.duration), s), axis=-1
        )
        assert float(speed.min()) >= float(one.min_speed) * (1 - 1e-9)
        assert float(speed.max()) <= float(one.max_speed) * (1 + 1e-9)
        assert float(accel.max()) <= float(one.max_accel) * (1 + 1e-9)
        assert float(jnp.max(jnp.linalg.norm(ctrl - one.centre, axis=-1))) <= float(one.radius)
        if one.num_vehicles >= 2:
            i, j = distance.pair_indices(one.num_vehicles)
            lower = distance.min_distance(ctrl[i], ctrl[j], tol=1e-6).lower
            assert float(lower.min()) >= float(one.min_separation) * (1 - 1e-9)


def test_single_vehicle_without_active_constraint_is_the_closed_form_optimum():
    scen = single_vehicle()
    ctrl0 = np.asarray(problem.control_points(problem.initial_guess(scen), scen))[0, 0]
    expected = closed_form_minimum_energy(ctrl0)
    # The closed-form optimum must be strictly feasible for the test to mean anything.
    assert float(problem.constraints(expected[None, None], scen).flat().max()) < -0.05
    config = SolverConfig(stationarity_tol=1e-6)  # tight: the bound below is in metres
    solution = solve(scen, config=config)
    assert bool(solution.success[0])
    assert int(solution.status[0]) == Status.CONVERGED
    # KKT stop: |grad| <= stationarity_tol in the scaled variables, so the distance to
    # the optimum is at most tol / (smallest Hessian eigenvalue), times the scale.
    x0 = problem.initial_guess(scen)[0]
    scaled = scaled_problem(x0, scen[0], config)
    curvature = np.linalg.eigvalsh(jax.hessian(scaled.cost)(jnp.zeros(scaled.size)))[0]
    bound = config.length_scale * config.stationarity_tol / curvature * np.sqrt(expected.size)
    assert float(np.linalg.norm(np.asarray(solution.free[0, 0]) - expected)) <= bound
    assert bound < 0.5  # metres: the test is not vacuous
    np.testing.assert_allclose(
        solution.energy[0], problem.objective(expected[None, None], scen)[0], rtol=1e-9
    )
    assert float(solution.min_separation[0]) == np.inf
    dense_check(solution, scen)


def test_symmetric_two_vehicle_crossing_keeps_the_symmetry_and_touches_e_min():
    scen = crossing_pair()
    solution = solve(scen)
    assert bool(solution.success[0])
    assert int(solution.status[0]) == Status.CONVERGED
    ctrl = np.asarray(solution.ctrl[0])
    # Separation is the active constraint: E_min apart (plus the solver's margin), not more.
    certified = distance.min_distance(ctrl[0], ctrl[1], tol=1e-6)
    assert 60.0 <= float(certified.lower) <= 60.0 * (1 + 2e-3)
    # The two paths are mirror images under (y, z) -> (-y, -z), as the problem is.
    np.testing.assert_allclose(ctrl[1] * np.array([1.0, -1.0, -1.0]), ctrl[0], atol=0.5)
    dense_check(solution, scen)


def test_batched_solve_equals_solving_each_alone(monkeypatch):
    import jaxbez.solver as solver_module

    scen = scenarios.generate(3, 3, "paper")
    # Two lanes for three instances: the third waits for a free lane, and the last
    # one running moves to a pool of one lane (the tail).
    lane_counts = []
    compiled = solver_module._compiled_segment

    def spy(key):
        segment, init = compiled(key)

        def counted(state, *args):
            lane_counts.append(state.z.shape[0])
            return segment(state, *args)

        return counted, init

    monkeypatch.setattr(solver_module, "_compiled_segment", spy)
    batched = solve(scen, config=SolverConfig(batch_size=2, tail_lanes=1))
    monkeypatch.undo()
    assert lane_counts[0] == 2 and lane_counts[-1] == 1, lane_counts
    for k in range(3):
        alone = solve(scen[k : k + 1])
        for field in ("ctrl", "status", "success", "inner_iterations", "multipliers"):
            np.testing.assert_allclose(
                getattr(alone, field)[0], getattr(batched, field)[k], atol=1e-6
            )
    assert batched.ctrl.shape == (3, 3, 6, 3)
    assert batched.multipliers.shape[0] == 3


def test_infeasible_and_non_finite_scenarios_get_their_status():
    good = scenarios.generate(3, 3, "paper")
    fields = {name: np.array(value) for name, value in good.as_numpy().items()}
    degree = int(fields.pop("degree"))
    # Scenario 1: two vehicles start 20 m apart, closer than E_min = 60 m: infeasible.
    fields["start"][1, 1] = fields["start"][1, 0] + np.array([20.0, 0.0, 0.0])
    infeasible = Scenario(**fields, degree=degree)
    # Scenario 2: a NaN (only reachable by bypassing validation, as transformations do).
    leaves, treedef = jax.tree.flatten(infeasible)
    leaves[0] = leaves[0].at[2, 0, 0].set(np.nan)  # leaf 0 is `start`
    broken = jax.tree.unflatten(treedef, leaves)
    solution = solve(broken)
    # The clearance screen proves scenario 1 infeasible (its start points are 20 m
    # apart): not attempted, and the certified check of its initial guess fails.
    assert int(solution.status[1]) == Status.INFEASIBLE
    assert int(solution.inner_iterations[1]) == 0
    assert not bool(solution.success[1])
    assert float(solution.max_violation[1]) > 0.6  # 1 - 20/60
    assert float(solution.min_separation[1]) <= 20.0 + 1e-6
    # Without the screen the solver tries, and fails with its own status.
    tried = solve(broken, config=SolverConfig(screen=False))
    assert not bool(tried.success[1])
    assert int(tried.status[1]) in (Status.STALLED, Status.MAX_ITERATIONS)
    assert int(tried.inner_iterations[1]) > 0
    assert float(tried.max_violation[1]) > 0.6  # 1 - 20/60, less what the margin allows
    assert float(tried.min_separation[1]) <= 20.0 + 1e-6
    for out in (solution, tried):
        assert int(out.status[2]) == Status.INVALID_INPUT
        assert not bool(out.success[2])
        assert int(out.outer_iterations[2]) == 0
    # The healthy scenario of the same batch is unaffected by its neighbours, and
    # the screen changes nothing for it.
    np.testing.assert_allclose(solution.ctrl[0], solve(good).ctrl[0], atol=1e-6)
    np.testing.assert_array_equal(solution.ctrl[0], tried.ctrl[0])


def test_multi_start_is_never_worse_and_reports_the_winner():
    scen = scenarios.generate(3, 1, "paper")
    one = solve(scen)
    three = solve(scen, config=SolverConfig(num_starts=3))
    assert int(three.start_index[0]) in (0, 1, 2)
    if bool(one.success[0]):
        assert bool(three.success[0])
        assert float(three.cost[0]) <= float(one.cost[0]) * (1 + 1e-9)
    # The winner's result is the one its start gives alone (start 0 is the default guess).
    if int(three.start_index[0]) == 0:
        np.testing.assert_allclose(three.ctrl, one.ctrl, atol=1e-6)


@pytest.fixture(scope="module")
def paper64():
    scen = scenarios.generate(0, 64, "paper")
    return scen, solve(scen)


def test_paper_preset_success_rate_and_no_false_success(paper64):
    scen, solution = paper64
    rate = float(np.mean(solution.success))
    assert abs(rate - BENCHMARK_SUCCESS) <= 0.08, rate
    # success is exactly the certified re-check, and an independent dense check agrees.
    max_violation, _ = certify(solution.free, scen)
    np.testing.assert_array_equal(np.asarray(max_violation <= 0.0), np.asarray(solution.success))
    dense_check(solution, scen, samples=501)
    assert set(np.unique(solution.status)) <= {int(s) for s in Status}
    # The screen: what it skips, the default (finer) clearance grid proves infeasible.
    screened = np.asarray(solution.status) == Status.INFEASIBLE
    assert screened.sum() >= 4  # about 1 in 6 paper scenarios
    bound = analysis.clearance_bound(scen).bound
    assert np.all(bound[screened] < np.asarray(scen.min_separation)[screened])
    assert not np.any(np.asarray(solution.success)[screened])
    assert np.all(np.asarray(solution.inner_iterations)[screened] == 0)
    # The default line search evaluates all its 11 trial steps in every iteration (and
    # the iteration's own rows once): the count is exact.
    np.testing.assert_array_equal(
        np.asarray(solution.function_evaluations), 12 * np.asarray(solution.inner_iterations)
    )


def test_repair_solves_converged_but_uncertified_runs_again(paper64):
    scen, repaired = paper64
    plain = solve(scen, config=SolverConfig(repair=False))  # same lanes: no new compile
    fooled = (np.asarray(plain.status) == Status.CONVERGED) & ~np.asarray(plain.success)
    assert fooled.sum() >= 2  # the in-loop distance tracked the wrong minima
    # Only those instances change; their counts are the sums of both passes.
    for field in ("ctrl", "status", "success", "inner_iterations", "multipliers"):
        np.testing.assert_array_equal(np.asarray(getattr(repaired, field))[~fooled],
                                      np.asarray(getattr(plain, field))[~fooled])  # fmt: skip
    assert np.all(repaired.inner_iterations[fooled] > plain.inner_iterations[fooled])
    assert np.all(repaired.outer_iterations[fooled] > plain.outer_iterations[fooled])
    # Most of them are then certified successes (measured: both of them on this sample).
    assert np.asarray(repaired.success)[fooled].mean() >= 0.5
    assert np.all(
        np.asarray(repaired.max_violation)[fooled] <= np.asarray(plain.max_violation)[fooled]
    )


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(inner="bfgs"), "inner"),
        (dict(max_steps=0), "max_steps"),
        (dict(separation_search_every=0), "separation_search_every"),
        (dict(tail_lanes=-1), "tail_lanes"),
        (dict(linesearch="zoom"), "linesearch"),
        (dict(penalty_growth=1.0), "penalty_growth"),
        (dict(constraint_margin=-1e-3), "constraint_margin"),
        (dict(feasibility_tol=float("nan")), "feasibility_tol"),
    ],
)
def test_bad_config_raises_value_error(changes, message):
    with pytest.raises(ValueError, match=message):
        SolverConfig(**changes)


def test_bad_input_raises():
    with pytest.raises(TypeError, match="Scenario"):
        solve(np.zeros(3))
    with pytest.raises(ValueError, match="batch shape"):
        square = jax.tree.map(lambda x: x.reshape(2, 2, *x.shape[1:]), scenarios.generate(0, 4))
        solve(square)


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
    "m8-degree9": lambda: scenarios.generate(7, 1, "swarm", degree=9)[0],
}


@pytest.mark.parametrize(
    ("mode", "shape"),
    [
        ("certified", "paper"),
        ("sampled", "paper"),
        ("certified", "m2-degree4-planar"),
        ("certified", "m8-degree9"),
    ],
)
def test_closed_form_jacobian_equals_the_dense_one(mode, shape):
    config = SolverConfig(mode=mode)
    for scen in (SHAPES[shape](),):
        x0 = problem.initial_guess(scen, "random", key=jax.random.key(1), spread=500.0)
        scaled = scaled_problem(x0, scen, config)
        z = 0.1 * jax.random.normal(jax.random.key(2), (scaled.size,))
        trackers = scaled.initial_trackers(z)
        lin = jax.jit(scaled.tracked_jacobian)(z, trackers)
        dense = jax.jit(jax.jacfwd(scaled.tracked_residuals))(z, trackers)
        rows = jax.jit(scaled.tracked_residuals)(z, trackers)
        np.testing.assert_allclose(lin.values, rows, rtol=1e-12, atol=1e-14)
        # Where two tracked points touch (planar paths cross) the norm has no gradient
        # and the rows use a separating normal instead (tested on its own below):
        # nonzero, where automatic differentiation gives a direction of round-off.
        touching = np.asarray(rows) >= 1.0 + config.constraint_margin - 1e-6
        matrix = np.asarray(lin.dense())
        np.testing.assert_allclose(matrix[~touching], dense[~touching], rtol=1e-10, atol=1e-12)
        assert np.all(np.isfinite(matrix)) and np.all(np.abs(matrix[touching]).max(1) > 0)
        assert lin.dense().shape == (rows.shape[0], scaled.size)
        # The closed-form rows are problem.constraints' rows (plus the margin) and the
        # distances at the trackers.
        cold = jax.jit(scaled.residuals)(z)
        kinematic = len(scaled.kinematic_order)
        np.testing.assert_allclose(rows[scaled.kinematic_order], cold[:kinematic], atol=1e-13)
        ctrl = problem.control_points(scaled.free(z), scen)
        i, j = distance.pair_indices(scen.num_vehicles)
        sep = jax.vmap(lambda a, b, t: distance._tracked_distances(a, b, t, 0))(
            ctrl[i], ctrl[j], trackers
        )
        expected = 1.0 - sep.reshape(-1) / scen.min_separation + config.constraint_margin
        np.testing.assert_allclose(rows[kinematic:], expected, atol=1e-13)
        # Along a line (the line search's trials) the closed form is the rows at each point.
        direction = 0.05 * jax.random.normal(jax.random.key(4), z.shape)
        rates = 0.5 ** jnp.arange(11.0)
        along = jax.jit(scaled.tracked_residuals_along)(z, trackers, direction, rates)
        points = z + rates[:, None] * direction
        at_each = jax.jit(jax.vmap(scaled.tracked_residuals, in_axes=(0, None)))(points, trackers)
        np.testing.assert_allclose(along, at_each, rtol=1e-12, atol=1e-13)
        # The structured products are the dense ones.
        weights = jax.random.uniform(jax.random.key(3), rows.shape)
        np.testing.assert_allclose(lin.transpose_times(weights), matrix.T @ weights, atol=1e-12)
        np.testing.assert_allclose(
            lin.gram(weights), matrix.T @ (weights[:, None] * matrix), atol=1e-11
        )


def test_separating_normal_is_a_unit_normal_of_both_tangents():
    from jaxbez.solver import _separating_normal

    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(2, 8, 3))
    normal = np.asarray(_separating_normal(jnp.asarray(a), jnp.asarray(b)))
    np.testing.assert_allclose(np.linalg.norm(normal, axis=-1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.sum(normal * a, -1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(normal * b, -1), 0.0, atol=1e-12)
    # Parallel tangents: still a unit normal of the tangent; 2-D: the tangent's normal.
    parallel = np.asarray(_separating_normal(jnp.asarray(a), jnp.asarray(2.0 * a)))
    np.testing.assert_allclose(np.sum(parallel * a, -1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(parallel, axis=-1), 1.0, rtol=1e-12)
    flat = np.asarray(_separating_normal(jnp.asarray(a[:, :2]), jnp.asarray(b[:, :2])))
    np.testing.assert_allclose(np.sum(flat * a[:, :2], -1), 0.0, atol=1e-12)
