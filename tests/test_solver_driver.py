"""Tests of jaxbez.solve (jaxbez.solver._driver): known optima, multi-start, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cases import crossing_pair, single_vehicle, trail_on_one_line
from solver_checks import closed_form_minimum_energy, dense_check

from jaxbez import analysis, distance, problem, scenarios, tables
from jaxbez.solver import SolverConfig, Status, _tracked, initial_guesses, rows, solve
from jaxbez.verify import verify


@pytest.mark.slow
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
    scale = rows.scaling(x0, scen[0], config)
    hessian = jax.hessian(lambda z: rows.cost(z, scale, scen[0], config))(jnp.zeros(x0.size))
    curvature = np.linalg.eigvalsh(hessian)[0]
    bound = config.length_scale * config.stationarity_tol / curvature * np.sqrt(expected.size)
    assert float(np.linalg.norm(np.asarray(solution.free[0, 0]) - expected)) <= bound
    assert bound < 0.5  # metres: the test is not vacuous
    np.testing.assert_allclose(
        solution.energy[0], problem.objective(expected[None, None], scen)[0], rtol=1e-9
    )
    assert float(solution.achieved_separation[0]) == np.inf
    dense_check(solution, scen)


@pytest.mark.slow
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


@pytest.mark.slow
def test_a_trail_on_one_line_is_infeasible_in_space_and_straight_in_time():
    spatial = solve(trail_on_one_line("spatial"))
    assert int(spatial.status[0]) == Status.INFEASIBLE  # the paths coincide: proven
    scen = trail_on_one_line("temporal")
    solution = solve(scen, config=SolverConfig(stationarity_tol=1e-6))  # metres below
    assert bool(solution.success[0])
    assert int(solution.status[0]) == Status.CONVERGED
    # The uniform straight lines (the energy's unconstrained optimum) keep 150 m apart.
    line = np.linspace(0.0, 1.0, 6)[:, None] * np.array([6000.0, 0.0, 0.0])
    expected = np.stack(
        [line + np.array([-3000.0, 0.0, 0.0]), line + np.array([-3150.0, 0.0, 0.0])]
    )
    np.testing.assert_allclose(np.asarray(solution.ctrl[0]), expected, atol=0.5)
    assert float(solution.achieved_separation[0]) == pytest.approx(150.0, abs=1e-2)
    # Its trackers are instants: both parameters of every tracked pair are equal.
    trackers = np.asarray(solution.trackers)
    np.testing.assert_array_equal(trackers[..., 0], trackers[..., 1])
    dense_check(solution, scen)


@pytest.mark.slow
def test_temporal_separation_on_the_paper_preset_is_certified_and_verified():
    scen = scenarios.generate(0, 8, "paper", separation="temporal")
    solution = solve(scen)
    success = np.asarray(solution.success)
    assert success.sum() >= 7
    check = verify(scen, solution.ctrl)
    np.testing.assert_array_equal(np.asarray(check.passed)[success], True)
    # Both certified lower bounds of the same closest approach, to a millimetre.
    np.testing.assert_allclose(
        np.asarray(solution.achieved_separation)[success],
        np.asarray(check.min_separation)[success],
        atol=1e-3,
    )
    e_min = np.asarray(scen.min_separation)[success]
    assert np.all(np.asarray(check.min_separation)[success] >= e_min)
    # The separation is the binding constraint of some scenarios (not a free problem),
    # and what binds is the distance at one instant, not of the paths: those get closer.
    binding = np.asarray(check.min_separation)[success] < e_min * (1 + 1e-3)
    assert binding.any()
    spatial = verify(scen.replace(separation="spatial"), solution.ctrl)
    assert np.any(np.asarray(spatial.min_separation)[success] < e_min - 1.0)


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


def test_the_solvers_own_first_start_as_x0_is_the_same_solve():
    scen = scenarios.generate(0, 4, "paper")
    config = SolverConfig(num_starts=3)
    guesses = initial_guesses(scen, config)
    assert guesses.shape == (4, 3, 3, 2, 3)
    np.testing.assert_allclose(guesses[:, 0], problem.initial_guess(scen, "45deg"), atol=1e-9)
    np.testing.assert_allclose(guesses[:, 1], problem.initial_guess(scen, "line"), atol=1e-9)
    # A scenario's starts do not depend on its batch.
    np.testing.assert_array_equal(initial_guesses(scen[2:3], config)[0], guesses[2])
    plain = solve(scen)
    again = solve(scen, x0=initial_guesses(scen)[:, 0])
    for name, field in plain.as_dict().items():
        np.testing.assert_array_equal(getattr(again, name), field, err_msg=name)
    assert initial_guesses(scen[:0], config).shape == (0, 3, 3, 2, 3)
    with pytest.raises(TypeError, match="Scenario"):
        initial_guesses(np.zeros(3))
    with pytest.raises(TypeError, match="SolverConfig"):
        initial_guesses(scen, {"num_starts": 3})


def test_bad_input_raises():
    with pytest.raises(TypeError, match="Scenario"):
        solve(np.zeros(3))
    with pytest.raises(ValueError, match="batch shape"):
        square = jax.tree.map(lambda x: x.reshape(2, 2, *x.shape[1:]), scenarios.generate(0, 4))
        solve(square)


@pytest.mark.slow
def test_multipliers_are_in_the_true_costs_units_and_the_trackers_give_their_rows():
    config = SolverConfig(stationarity_tol=1e-6)
    scen = crossing_pair()
    solution = solve(scen, config=config)
    assert int(solution.status[0]) == Status.CONVERGED
    one, free = scen[0], solution.free[0]
    assert solution.trackers.shape == (1, 1, config.separation_trackers, 2)
    order = rows.kinematic_order(one.num_vehicles, one.degree, config)
    scale = rows.scaling(free, one, config)  # z = 0 at the solution

    def flat_rows(x):  # (G,) in the Solution's row order, in terms of metres
        tracked = _tracked.tracked_rows(
            scale.variables(x), scale, one, solution.trackers[0], config
        )
        return jnp.concatenate([tracked[order], tracked[len(order) :]])

    grad_f = jax.grad(lambda x: problem.objective(x, one))(free)  # m^2/s per m
    jac = jax.jacfwd(flat_rows)(free)  # (G, m, n-3, d), per m
    lam = solution.multipliers[0]
    residual = grad_f + jnp.tensordot(lam, jac, axes=1)
    # The KKT test passed in the scaled variables (kilometres, cost / cost at start),
    # so in metres the Lagrangian's gradient is at most tol * cost0 / 1000.
    cost0 = float(problem.objective(problem.initial_guess(one, "45deg"), one))
    assert float(jnp.max(jnp.abs(residual))) <= 1.01 * config.stationarity_tol * cost0 / 1000
    assert float(jnp.max(jnp.abs(grad_f))) > 1e3 * float(jnp.max(jnp.abs(residual)))
    # The separation rows (the last K) hold the active multiplier, at distance E_min
    # (less the margin); the kinematic multipliers of inactive rows are zero.
    values = flat_rows(free)
    active = lam > 0
    assert bool(active[len(order) :].any())
    np.testing.assert_allclose(values[active], 0.0, atol=1e-6)
    assert float(jnp.max(values[~active])) < 0.0


@pytest.mark.slow
def test_airframe_limits_are_enforced_certified_and_screened():
    plain = scenarios.generate(0, 8, "paper")
    limit = np.deg2rad(20.0)
    velocity = np.array(plain.start_velocity)  # scenario 7, vehicle 0: a 30-degree climb
    heading = velocity[7, 0, :2] / np.linalg.norm(velocity[7, 0, :2])
    velocity[7, 0] = [*(20.0 * np.cos(np.pi / 6) * heading), 20.0 * np.sin(np.pi / 6)]
    # The climb limit of docs/problem.md's example, with the default config: the same
    # compiled solve (the turn rate and load factor are solved in the zones preset's test).
    limited = plain.replace(start_velocity=velocity, max_climb_angle=limit)
    free_run = solve(plain)
    solution = solve(limited)
    check = verify(limited, solution.ctrl)
    success = np.asarray(solution.success)
    # Every success passes the independent check of the limits (0 rejections) ...
    assert success[:7].sum() >= 4
    assert np.all(np.asarray(check.passed)[success])
    assert np.all(np.asarray(check.climb)[success] >= 0.0)
    # ... the limit binds: paths solved without it climb more steeply somewhere ...
    unlimited = verify(limited, free_run.ctrl).climb
    assert np.any((np.asarray(unlimited) < 0.0) & success)
    assert np.all(
        np.asarray(solution.energy)[success] >= np.asarray(free_run.energy)[success] * (1 - 1e-9)
    )
    # ... and a boundary velocity steeper than the limit is proven infeasible, not tried.
    assert int(solution.status[7]) == Status.INFEASIBLE and not success[7]
    assert int(solution.inner_iterations[7]) == 0


@pytest.mark.slow
def test_the_zones_preset_is_solved_certified_and_screened():
    zoned = scenarios.generate(0, 8, "zones")
    # Scenario 7: its first vehicle starts inside a zone (a proof of infeasibility).
    centre = np.array(zoned.zone_centre)
    radius = np.array(zoned.zone_radius)
    floor, ceiling = np.array(zoned.zone_floor), np.array(zoned.zone_ceiling)
    centre[7, 0], radius[7, 0] = np.asarray(zoned.start)[7, 0] + [50.0, 0.0, 0.0], 100.0
    floor[7, 0] = ceiling[7, 0] = np.nan
    zoned = zoned.replace(
        zone_centre=centre, zone_radius=radius, zone_floor=floor, zone_ceiling=ceiling
    )
    plain = scenarios.generate(0, 8, "paper")
    solution = solve(zoned)
    free_run = solve(plain)
    check = verify(zoned, solution.ctrl)
    success = np.asarray(solution.success)
    assert success[:7].sum() >= 4
    assert np.all(np.asarray(check.passed)[success])  # 0 rejections
    assert np.all(np.asarray(check.zones)[success] >= 0.0)
    # The zones matter: some paths of the paper's solve cross them.
    crossed = np.asarray(verify(zoned, free_run.ctrl).zones) < 0
    assert np.any(crossed & success)
    assert int(solution.status[7]) == Status.INFEASIBLE and not success[7]
    # The table has the limits and the zone counts (padding not counted).
    table = tables.columns(zoned, solution)
    np.testing.assert_array_equal(table["max_climb_angle"], zoned.max_climb_angle)
    np.testing.assert_array_equal(
        table["num_zones"], np.sum(~np.isnan(np.asarray(zoned.zone_radius)), -1)
    )
    assert "num_zones" not in tables.columns(plain, free_run)
    # A block that binds (from the multipliers) is at its bound: its largest certified
    # row, as the solver enforces it (bound_depth 2), is at the margin.
    binds = analysis.binding_blocks(zoned, solution)
    assert set(binds) == set(problem.BLOCKS)
    touching = binds["zones"] & success
    rows = np.asarray(problem.constraints(solution.free, zoned).zones).max(-1)
    assert touching.any() and np.all(rows[touching] > -1e-3)
    assert not np.any(binds["zones"] & success & np.isinf(np.asarray(check.zones)))
