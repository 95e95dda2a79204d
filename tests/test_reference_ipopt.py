"""Tests of the IPOPT reference (jaxbez.reference._ipopt and _ipopt_problem): its CasADi
problem against the JAX rows, its answers against the JAX solver and the verifier."""

import dataclasses

import jax
import numpy as np
import pytest

import jaxbez
from jaxbez import problem, scenarios
from jaxbez.reference import METHODS, solve_ipopt, solve_reference, solve_scipy_batch
from jaxbez.reference import _ipopt as ipopt
from jaxbez.reference import _ipopt_problem as ipopt_problem
from jaxbez.solver import SolverConfig, Status
from jaxbez.solver import rows as solver_rows
from jaxbez.testing import assert_matches_reference, assert_paths_verified

pytestmark = pytest.mark.slow  # IPOPT loops

casadi = pytest.importorskip("casadi")  # in the test extra: never skipped in CI


@pytest.fixture(scope="module")
def paper():
    return scenarios.generate(0, 4, "paper")


def problem_at(scen, config, slots=2):
    """The CasADi rows as a function, the parameters' pieces and a random point."""
    x0 = np.asarray(problem.initial_guess(scen, "45deg"))
    quadratics = ipopt_problem.vehicle_quadratics(
        ipopt_problem.exact_quadratics(x0, scen, config), scen, config
    )
    temporal = scen.separation == "temporal"
    nlp = ipopt_problem.problem_expressions(
        scen.num_vehicles, scen.degree, scen.dim, quadratics[3].shape[1], slots, temporal
    )
    rows = casadi.Function("rows", [nlp["x"], nlp["p"]], [nlp["g"]])
    cost = casadi.Function("cost", [nlp["x"], nlp["p"]], [nlp["f"]])
    return x0, quadratics, ipopt_problem.geometry(x0, scen, config), rows, cost


@pytest.mark.parametrize("separation", ["spatial", "temporal", "zones"])
def test_the_casadi_problem_is_the_jax_problem(paper, rng, separation):
    config = SolverConfig()
    if separation == "zones":  # the zones preset: its zones' rows and the airframe limits'
        scen = scenarios.generate(0, 4, "zones")[1]
    else:
        scen = paper[1].replace(separation=separation)
    x0, quadratics, shape, rows, cost = problem_at(scen, config)
    z = 0.3 * rng.standard_normal(x0.size)
    scale = solver_rows.scaling(x0, scen, config)
    # Anchors at the pairs' closest points at z (slot 0), slot 1 inactive.
    _, s, t = map(np.asarray, ipopt._closest(z, x0, scen, config))
    anchors = np.zeros((len(s), 2, 5))
    anchors[:, 0] = [ipopt_problem.make_anchor(*st) for st in zip(s, t, strict=True)]
    p = ipopt_problem.parameters(quadratics, shape, anchors, config.constraint_margin)
    values = np.asarray(rows(z, p)).reshape(-1)
    kinematic = np.asarray(solver_rows.cold_kinematic_rows(z, scale, scen, config))
    order = np.argsort(
        solver_rows.kinematic_order(
            scen.num_vehicles, scen.degree, config, scen.limits, scen.num_zones
        )
    )
    # The quadratics are exact: the rows at a point far from z = 0 agree to round-off.
    np.testing.assert_allclose(values[: len(kinematic)], kinematic[order], rtol=1e-12, atol=1e-10)
    jax_cost = float(solver_rows.cost(z, scale, scen, config))
    np.testing.assert_allclose(float(cost(z, p)), jax_cost, rtol=1e-12)
    dist, _, _ = map(np.asarray, solver_rows.cold_separation(z, scale, scen, config))
    separation = values[len(kinematic) :].reshape(len(s), 2)
    expected = (1 + config.constraint_margin) ** 2 - (dist / scen.min_separation) ** 2
    np.testing.assert_allclose(separation[:, 0], expected, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(separation[:, 1], -1.0)  # inactive slot


SHIFT = 1e-3


def test_a_shifted_temporal_anchor_still_gives_the_closest_approach(paper):
    # At one instant the anchor moves in u = s = t: from 0.001 away, the row's error in
    # the squared distance is far below that of a row at the fixed anchor.
    config = SolverConfig()
    scen = paper[1].replace(separation="temporal")
    x0, quadratics, shape, rows, _ = problem_at(scen, config, slots=1)
    z = np.zeros(x0.size)
    _, s, t = map(np.asarray, ipopt._closest(z, x0, scen, config))
    np.testing.assert_array_equal(s, t)
    interior = (s > 0.05) & (s < 0.95)
    assert interior.any()
    anchors = np.array([ipopt_problem.make_anchor(u + SHIFT, u + SHIFT) for u in s])
    p = ipopt_problem.parameters(quadratics, shape, anchors[:, None], config.constraint_margin)
    model = np.asarray(rows(z, p)).reshape(-1)[-len(s) :]
    scale = solver_rows.scaling(x0, scen, config)
    dist, _, _ = map(np.asarray, solver_rows.cold_separation(z, scale, scen, config))
    truth = (1 + config.constraint_margin) ** 2 - (dist / scen.min_separation) ** 2
    ctrl = np.asarray(problem.control_points(scale.free(z), scen)) / float(scen.min_separation)
    pair_i, pair_j = jaxbez.distance.pair_indices(scen.num_vehicles)
    fixed = [
        np.sum((jaxbez.bezier.evaluate(ctrl[i] - ctrl[j], np.array([u + SHIFT]))) ** 2)
        for i, j, u in zip(pair_i, pair_j, s, strict=True)
    ]
    at_anchor = (1 + config.constraint_margin) ** 2 - np.array(fixed)
    assert np.all(np.abs(model - truth)[interior] * 50 <= np.abs(at_anchor - truth)[interior])


@pytest.mark.slow
def test_ipopt_solves_temporal_separation_and_matches_the_jax_solver(paper):
    temporal = paper.replace(separation="temporal")[:3]
    solution = jaxbez.solve(temporal)
    results = [solve_ipopt(temporal[k]) for k in range(len(temporal))]
    success = np.array([r.success for r in results])
    assert success.sum() >= 2
    assert_paths_verified(temporal, np.stack([r.ctrl for r in results]), where=success)
    comparison = assert_matches_reference(temporal, solution, results, rtol=1e-5, method="ipopt")
    assert comparison.common.sum() >= 2


def test_a_shifted_anchor_still_gives_the_minimum_to_second_order(paper, rng):
    # The row follows the pair's minimum: from an anchor 0.001 away from the closest
    # points (in s and t), its error in the squared distance is 5e-6 to 1e-4 E_min^2 on
    # these three pairs, 500-5000x below that of a row at the fixed anchor (2e-2 to 5e-2).
    config = SolverConfig()
    scen = paper[1]
    x0, quadratics, shape, rows, _ = problem_at(scen, config, slots=1)
    z = np.zeros(x0.size)
    _, s, t = map(np.asarray, ipopt._closest(z, x0, scen, config))
    interior = (s > 0.05) & (s < 0.95) & (t > 0.05) & (t < 0.95)
    assert interior.any()
    anchors = np.array(
        [ipopt_problem.make_anchor(a + SHIFT, b - SHIFT) for a, b in zip(s, t, strict=True)]
    )
    p = ipopt_problem.parameters(quadratics, shape, anchors[:, None], config.constraint_margin)
    model = np.asarray(rows(z, p)).reshape(-1)[-len(s) :]
    scale = solver_rows.scaling(x0, scen, config)
    dist, _, _ = map(np.asarray, solver_rows.cold_separation(z, scale, scen, config))
    truth = (1 + config.constraint_margin) ** 2 - (dist / scen.min_separation) ** 2
    ctrl = np.asarray(problem.control_points(scale.free(z), scen)) / float(scen.min_separation)
    pair_i, pair_j = jaxbez.distance.pair_indices(scen.num_vehicles)
    fixed = [
        np.sum(
            (
                jaxbez.bezier.evaluate(ctrl[i], np.array([a + SHIFT]))
                - jaxbez.bezier.evaluate(ctrl[j], np.array([b - SHIFT]))
            )
            ** 2
        )
        for i, j, a, b in zip(pair_i, pair_j, s, t, strict=True)
    ]
    at_anchor = (1 + config.constraint_margin) ** 2 - np.array(fixed)
    model_error = np.abs(model - truth)[interior]
    fixed_error = np.abs(at_anchor - truth)[interior]
    assert np.all(model_error * 50 <= fixed_error)


def test_ipopt_answers_are_verified_and_match_the_jax_solver(paper):
    solution = jaxbez.solve(paper)
    results = [solve_ipopt(paper[k]) for k in range(len(paper))]
    success = np.array([r.success for r in results])
    assert success.sum() >= 3
    ctrl = np.stack([r.ctrl for r in results])
    assert_paths_verified(paper, ctrl, where=success)
    for r in results:
        assert r.iterations > 0 and r.function_evaluations > 0
        assert r.status in {Status.CONVERGED, Status.STALLED, Status.MAX_ITERATIONS}
        assert "exchange round" in r.message
        if r.success and r.status == Status.CONVERGED:
            assert r.scipy_status == 0
    comparison = assert_matches_reference(paper, solution, results, rtol=1e-5, method="ipopt")
    # Measured: 4 common successes, 3 within 1e-5 of each other, one other local minimum.
    assert comparison.common.sum() >= 3 and comparison.same.sum() >= 2


def test_batch_runs_ipopt_in_scenario_order(paper):
    two = paper[2:4]
    results = solve_scipy_batch(two, method="ipopt", processes=1, progress=False)
    for k, result in enumerate(results):
        alone = solve_reference(two[k], method="ipopt")
        np.testing.assert_array_equal(result.ctrl, alone.ctrl)
        np.testing.assert_allclose(
            result.ctrl[:, [0, 1, -2, -1]],
            np.asarray(scenarios.fixed_control_points(two[k])),
            atol=1e-9,
        )
    assert "ipopt" in METHODS


def test_ipopt_budget_exhaustion_is_max_iterations(paper):
    result = solve_ipopt(paper[0], maxiter=3)
    assert result.status == Status.MAX_ITERATIONS and result.iterations <= 3
    assert result.success == (result.max_violation <= 0.0)


def test_ipopt_bad_inputs_raise(paper):
    with pytest.raises(ValueError, match="objective"):
        solve_ipopt(paper[0], config=dataclasses.replace(SolverConfig(), objective="length"))
    with pytest.raises(ValueError, match="batch shape"):
        solve_ipopt(paper)
    with pytest.raises(ValueError, match="maxiter"):
        solve_ipopt(paper[0], maxiter=0)
    with pytest.raises(ValueError, match="method"):
        solve_reference(paper[0], method="knitro")
    with pytest.raises(ValueError, match="method"):
        solve_scipy_batch(paper, method="knitro")


def test_single_vehicle_needs_no_exchange():
    scen = scenarios.generate(0, 1, "paper", num_vehicles=1)[0]
    result = solve_ipopt(scen)
    assert result.success and result.status == Status.CONVERGED
    assert "after 1 exchange round" in result.message
    # The minimum-speed rows make even one vehicle non-convex: the two solvers may end in
    # different local minima (seen here: 0.2 % apart), which the polish tells apart.
    batch = jax.tree.map(lambda x: x[None], scen)
    comparison = assert_matches_reference(
        batch, jaxbez.solve(batch), [result], rtol=1e-6, method="ipopt"
    )
    assert comparison.common.all() and (comparison.same | comparison.other_minimum).all()
