"""Tests of jaxbez.solver.sqp: the elastic QP against scipy, the correction, the solve."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
from solver_checks import dense_check

from jaxbez import scenarios
from jaxbez.solver import SolverConfig, Status, solve, sqp
from jaxbez.solver.linearization import Linearization

# One instance's SQP step, compiled once for the tests that take single steps.
_one_step = jax.jit(sqp.step, static_argnames=("config",))


def _problem(rng, *, offset, num_vehicles=2, rows_per_vehicle=6, local=3, separation=3):
    """A random strictly convex QP in blocks, with two duplicate rows (as the paper's are)."""
    size = num_vehicles * local
    a = rng.normal(size=(size, size))
    hess = a @ a.T / size + 0.3 * np.eye(size)
    kinematic = rng.normal(size=(num_vehicles, rows_per_vehicle, local))
    kinematic[0, 1] = kinematic[0, 0]  # an exact duplicate
    values = rng.normal(size=num_vehicles * rows_per_vehicle + separation) * 0.5 + offset
    values[1] = values[0]
    lin = Linearization(jnp.asarray(values), jnp.asarray(kinematic),
                        jnp.asarray(rng.normal(size=(separation, size))))  # fmt: skip
    return jnp.asarray(hess), jnp.asarray(rng.normal(size=size)), lin


def _elastic_objective(d, hess, grad, lin, weight):
    jac = np.asarray(lin.dense())
    return grad @ d + 0.5 * d @ hess @ d + weight * np.sum(np.maximum(0.0, lin.values + jac @ d))


def _scipy_elastic(hess, grad, lin, weight):
    """The same QP in its smooth form ``(d, t)``, solved by scipy's trust-constr."""
    jac, values = np.asarray(lin.dense()), np.asarray(lin.values)
    rows, num = jac.shape
    big = np.zeros((num + rows, num + rows))
    big[:num, :num] = hess
    linear = np.concatenate([grad, weight * np.ones(rows)])
    # g + J d - t <= 0 and t >= 0.
    constraint = scipy.optimize.LinearConstraint(
        np.block([[jac, -np.eye(rows)], [np.zeros((rows, num)), np.eye(rows)]]),
        np.concatenate([np.full(rows, -np.inf), np.zeros(rows)]),
        np.concatenate([-values, np.full(rows, np.inf)]),
    )
    start = np.concatenate([np.zeros(num), np.maximum(values, 0.0) + 1.0])
    out = scipy.optimize.minimize(
        lambda x: linear @ x + 0.5 * x @ big @ x, start, jac=lambda x: linear + big @ x,
        hess=lambda x: big, constraints=[constraint], method="trust-constr",
        options=dict(gtol=1e-12, xtol=1e-14, maxiter=5000),
    )  # fmt: skip
    return out.fun


@pytest.mark.parametrize("feasible", [True, False])
def test_elastic_qp_matches_scipy_and_its_kkt_conditions(rng, feasible):
    """With d = 0 feasible and a large weight, the hard QP's solution (no elastic
    term left); with violated rows and a small weight, some rows stay elastic."""
    for _ in range(4):
        hess, grad, lin = _problem(rng, offset=0.6)
        if feasible:
            lin = lin._replace(values=-jnp.abs(lin.values) - 0.05)
        weight = 1e3 if feasible else 3.0
        got = sqp.elastic_qp(hess, grad, lin, jnp.asarray(weight), iterations=20)
        best = _scipy_elastic(np.asarray(hess), np.asarray(grad), lin, weight)
        value = _elastic_objective(np.asarray(got.direction), np.asarray(hess), np.asarray(grad),
                                   lin, weight)  # fmt: skip
        assert value <= best + 1e-9 * (1.0 + abs(best))
        mu = np.asarray(got.multipliers)
        assert np.all((mu >= 0.0) & (mu <= weight))
        # The KKT conditions, which make d the minimum of this convex problem:
        # stationarity of the QP's Lagrangian; a row below its bound has no
        # multiplier, one above it (elastic) the weight.
        dual = hess @ got.direction + grad + lin.transpose_times(got.multipliers)
        assert float(jnp.max(jnp.abs(dual))) <= 1e-8
        linear = np.asarray(lin.values + lin.times(got.direction))
        np.testing.assert_allclose(np.asarray(got.violation), np.maximum(linear, 0.0))
        assert np.all(mu[linear < -1e-7] <= 1e-7)
        assert np.all(mu[linear > 1e-7] >= weight - 1e-7)
        if feasible:
            assert float(jnp.max(got.violation)) <= 1e-9
        else:
            assert np.any(mu >= weight - 1e-7)


def test_elastic_qp_with_a_warm_start_reaches_the_same_solution(rng):
    hess, grad, lin = _problem(rng, offset=-0.3)
    cold = sqp.elastic_qp(hess, grad, lin, jnp.asarray(3.0), iterations=20)
    # Warm from the solution of a nearby QP (the rows moved a little).
    nearby = sqp.elastic_qp(hess, grad, lin._replace(values=lin.values + 0.01), jnp.asarray(3.0),
                            iterations=20)  # fmt: skip
    warm = sqp.elastic_qp(hess, grad, lin, jnp.asarray(3.0), iterations=20, warm=nearby.iterate)
    np.testing.assert_allclose(warm.direction, cold.direction, atol=1e-8)


def test_the_correction_meets_the_active_rows_at_their_new_values(rng):
    """The second-order correction: the rows active in the QP, with new values, are met
    by the corrected direction to first order; with unchanged values it changes nothing."""
    hess, grad, lin = _problem(rng, offset=0.0, local=4)
    lin = lin._replace(values=-jnp.abs(lin.values) - 0.2)
    weight = jnp.asarray(1e3)
    qp = sqp.elastic_qp(hess, grad, lin, weight, iterations=25)
    active = np.asarray(qp.multipliers) > 1e-6
    assert 0 < active.sum() < hess.shape[0]
    same = sqp.corrected_direction(hess, grad, lin, weight, qp, lin.values)
    np.testing.assert_allclose(same.direction, qp.direction, atol=1e-8)
    shifted = lin.values + 0.01 * jnp.asarray(rng.normal(size=lin.values.shape))
    corrected = sqp.corrected_direction(hess, grad, lin, weight, qp, shifted)
    rows = np.asarray(shifted + lin.times(corrected.direction))
    assert np.max(np.abs(rows[active])) <= 1e-6  # still on the active rows
    assert np.max(np.abs(rows[active])) < np.max(np.abs(
        np.asarray(shifted + lin.times(qp.direction))[active]
    ))  # fmt: skip


def test_candidate_rows_are_each_vehicles_best_and_every_separation_row(rng):
    """Band by band, in index order within a band (a brute-force stable sort is the
    reference); every separation row; all rows when there are fewer than asked."""
    _, _, lin = _problem(rng, offset=0.0, num_vehicles=3, rows_per_vehicle=7)
    band = jnp.asarray(rng.integers(0, sqp.NUM_BANDS, size=lin.values.shape))
    chosen, sub = sqp.candidate_rows(lin, band, 3)
    chosen = np.asarray(chosen)
    for vehicle in range(3):
        rows = np.arange(7 * vehicle, 7 * vehicle + 7)
        best = rows[np.argsort(np.asarray(band)[rows], kind="stable")[:3]]
        np.testing.assert_array_equal(chosen[3 * vehicle : 3 * vehicle + 3], best)
    np.testing.assert_array_equal(chosen[9:], np.arange(21, 24))  # the separation rows
    np.testing.assert_array_equal(sub.values, np.asarray(lin.values)[chosen])
    np.testing.assert_allclose(sub.dense(), np.asarray(lin.dense())[chosen])
    every, whole = sqp.candidate_rows(lin, band, 100)  # more than there are: all
    np.testing.assert_allclose(whole.dense()[np.argsort(np.asarray(every))], lin.dense())


def test_sqp_solves_paper_scenarios_as_gauss_newton_does_in_fewer_iterations():
    """As many successes as the Gauss-Newton method, every one passing the independent
    dense check, in fewer iterations; started at the Gauss-Newton optima it stays at
    them in a few iterations (the same KKT points to the tolerances), and where it
    moves it moves downhill (its l1 merit falls from a feasible start; measured: one of
    23, to a 0.2 % cheaper point).

    From the 45-degree start the two methods end in different local minima in about
    40 % of the scenarios (``docs/solver.md``), so the cold runs' costs are not
    compared here; ``experiments/bench_solver.py`` reports them.
    """
    scen = scenarios.generate(0, 24, "paper")
    gauss = solve(scen)
    config = SolverConfig(inner="sqp")
    new = solve(scen, config=config)
    dense_check(new, scen)
    attempted = np.asarray(new.status) != int(Status.INFEASIBLE)
    assert int(np.sum(new.success)) >= int(np.sum(gauss.success)) - 1
    assert np.sum(np.asarray(new.inner_iterations)[attempted]) < np.sum(
        np.asarray(gauss.inner_iterations)[attempted]
    )
    assert int(np.max(new.outer_iterations)) == 0  # no multiplier updates: an SQP method
    converged = np.asarray(new.status) == int(Status.CONVERGED)
    assert np.all(np.asarray(new.stationarity)[converged] <= config.stationarity_tol)

    warm = solve(scen, config=config, x0=gauss.free)
    dense_check(warm, scen)
    both = np.asarray(gauss.success & warm.success)
    assert both.sum() >= int(np.sum(gauss.success)) - 1
    rel = (np.asarray(warm.cost) - np.asarray(gauss.cost))[both] / np.asarray(gauss.cost)[both]
    assert float(np.max(rel)) <= 1e-6  # never dearer than its start
    assert float(np.median(np.abs(rel))) <= 1e-6
    assert float(np.median(np.asarray(warm.inner_iterations)[both])) <= 10


def test_sqp_needs_the_energy():
    with pytest.raises(ValueError, match="objective='energy'"):
        SolverConfig(inner="sqp", objective="length")
    with pytest.raises(ValueError, match="qp_iterations"):
        SolverConfig(inner="sqp", qp_iterations=0)
    with pytest.raises(ValueError, match="candidate_rows"):
        SolverConfig(inner="sqp", candidate_rows=0)


def test_convexified_takes_the_smallest_rho_that_makes_the_model_definite():
    """Closed forms: ``diag(1, -1)`` with the second coordinate's row active needs
    ``rho > 1`` (the first of the list above 1 is 10), ``rho > 0.5`` with a damping
    of 0.5 (1); a definite matrix is kept as it
    is; an indefinite one the active rows cannot mend falls back."""
    exact = jnp.diag(jnp.array([1.0, -1.0]))
    row = jnp.outer(jnp.array([0.0, 1.0]), jnp.array([0.0, 1.0]))
    fallback = jnp.diag(jnp.array([2.0, 3.0]))
    rho = min(r for r in sqp.CONVEX_RHOS if r > 1.0)
    np.testing.assert_allclose(sqp.convexified(exact, fallback, row, jnp.asarray(0.0)),
                               np.diag([1.0, -1.0 + rho]))  # fmt: skip
    # With damping 0.5, rho > 0.5 is enough: 1.
    np.testing.assert_allclose(sqp.convexified(exact, fallback, row, jnp.asarray(0.5)),
                               np.diag([1.5, 0.5]))  # fmt: skip
    definite = jnp.array([[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_allclose(sqp.convexified(definite, fallback, row, jnp.asarray(0.1)),
                               definite + 0.1 * np.eye(2))  # fmt: skip
    # -exact = diag(-1, 1) is indefinite along the first coordinate, which no row covers.
    np.testing.assert_allclose(sqp.convexified(-exact, fallback, row, jnp.asarray(0.0)),
                               np.diag([2.0, 3.0]))  # fmt: skip


def test_a_qp_still_elastic_at_the_largest_weight_stalls_the_run():
    """At the 45-degree start (rows violated) with a large damping the step is short,
    the linearised rows stay violated: at the weight's cap the run ends ``STALLED``
    (a local minimum of the violation, no use going on); below it, it goes on."""
    from jaxbez._chunks import take
    from jaxbez.solver import driver

    config = SolverConfig(inner="sqp")
    scen = scenarios.generate(0, 4, "paper")
    x0 = jnp.asarray(driver.initial_guesses(scen, config)[0, 0])
    one = take(scen, 0)
    state = sqp.init(x0, one, config)._replace(damping=jnp.asarray(1e6))
    step = functools.partial(_one_step, x0=x0, scenario=one, config=config)
    capped = step(state._replace(penalty=jnp.asarray(config.penalty_max)))
    below = step(state)
    assert int(capped.status) == int(Status.STALLED)
    assert int(below.status) == -1  # running
    assert float(below.penalty) > float(state.penalty)  # the weight grew: the QP was elastic


def test_the_weight_falls_by_a_tenth_per_step_towards_twice_the_multipliers():
    """Started at a Gauss-Newton optimum (feasible, so the QP is not elastic) with a
    weight of 1e4, one step lowers it to 1e3 (a tenth, the multipliers being ~1e-2);
    a weight just above twice the largest multiplier falls to that bound."""
    from jaxbez._chunks import take

    config = SolverConfig(inner="sqp")
    scen = take(scenarios.generate(0, 4, "paper"), slice(0, 1))
    optimum = solve(scen)
    assert bool(optimum.success[0])
    x0, one = jnp.asarray(optimum.free[0]), take(scen, 0)
    state = sqp.init(x0, one, config)
    step = functools.partial(_one_step, x0=x0, scenario=one, config=config)
    high = step(state._replace(penalty=jnp.asarray(1e4)))
    assert float(high.penalty) == pytest.approx(1e3)
    bound = sqp.WEIGHT_MARGIN * float(np.max(high.multipliers))
    assert 1e-4 < bound < 1.0
    near = step(state._replace(penalty=jnp.asarray(1.05 * bound)))
    assert float(near.penalty) == pytest.approx(
        sqp.WEIGHT_MARGIN * float(np.max(near.multipliers)), rel=1e-6
    )
    assert float(near.penalty) < 1.05 * bound
