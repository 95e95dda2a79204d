"""Tests of jaxbez.solver._sqp and _sqp_rows: the Hessian, the weight, the candidate rows,
the solve."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from solver_checks import dense_check, random_block_qp

from jaxbez import scenarios
from jaxbez._chunks import take
from jaxbez.solver import SQP, SolverConfig, Status, _core, _driver, _sqp, solve
from jaxbez.solver import _sqp_rows as sqp_rows

SQP_CONFIG = SolverConfig(method="sqp")


@functools.partial(jax.jit, static_argnames="config")
def _one_step(state, x0, scenario, config):
    """One instance's SQP step, compiled once for the tests that take single steps."""
    return config.method.step(state, _core.evaluate(state.lane, x0, scenario, config), config)


# One instance's initial state, compiled (eager, its grid search and Hessian dispatch
# hundreds of small programs).
_init = jax.jit(_core.init, static_argnames="config")


def _with_weight(state, weight):
    return state._replace(own=state.own._replace(weight=jnp.asarray(weight)))


def test_candidate_rows_are_each_vehicles_best_and_every_separation_row(rng):
    """Band by band, in index order within a band (a brute-force stable sort is the
    reference); every separation row; all rows when there are fewer than asked."""
    _, _, lin = random_block_qp(rng, offset=0.0, num_vehicles=3, rows_per_vehicle=7)
    band = jnp.asarray(rng.integers(0, sqp_rows.NUM_BANDS, size=lin.values.shape))
    chosen, sub = sqp_rows.candidate_rows(lin, band, 3)
    chosen = np.asarray(chosen)
    for vehicle in range(3):
        rows = np.arange(7 * vehicle, 7 * vehicle + 7)
        best = rows[np.argsort(np.asarray(band)[rows], kind="stable")[:3]]
        np.testing.assert_array_equal(chosen[3 * vehicle : 3 * vehicle + 3], best)
    np.testing.assert_array_equal(chosen[9:], np.arange(21, 24))  # the separation rows
    np.testing.assert_array_equal(sub.values, np.asarray(lin.values)[chosen])
    np.testing.assert_allclose(sub.dense(), np.asarray(lin.dense())[chosen])
    every, whole = sqp_rows.candidate_rows(lin, band, 100)  # more than there are: all
    np.testing.assert_allclose(whole.dense()[np.argsort(np.asarray(every))], lin.dense())


@pytest.mark.slow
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
    config = SQP_CONFIG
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


def test_sqp_needs_the_energy_and_checks_its_options():
    with pytest.raises(ValueError, match="objective='energy'"):
        SolverConfig(method="sqp", objective="length")
    with pytest.raises(ValueError, match="qp_iterations"):
        SQP(qp_iterations=0)
    with pytest.raises(ValueError, match="candidate_rows"):
        SQP(candidate_rows=0)
    with pytest.raises(ValueError, match="max_weight"):
        SQP(max_weight=0.0)
    assert hash(SQP()) == hash(SQP(qp_iterations=12)) and SQP(qp_iterations=5) != SQP()


def test_convexified_takes_the_smallest_rho_that_makes_the_model_definite():
    """Closed forms: ``diag(1, -1)`` with the second coordinate's row active needs
    ``rho > 1`` (the first of the list above 1 is 10), ``rho > 0.5`` with a damping
    of 0.5 (1); a definite matrix is kept as it
    is; an indefinite one the active rows cannot mend falls back."""
    exact = jnp.diag(jnp.array([1.0, -1.0]))
    row = jnp.outer(jnp.array([0.0, 1.0]), jnp.array([0.0, 1.0]))
    fallback = jnp.diag(jnp.array([2.0, 3.0]))
    rho = min(r for r in sqp_rows.CONVEX_RHOS if r > 1.0)
    np.testing.assert_allclose(
        sqp_rows.convexified(exact, fallback, row, jnp.asarray(0.0)), np.diag([1.0, -1.0 + rho])
    )
    # With damping 0.5, rho > 0.5 is enough: 1.
    np.testing.assert_allclose(
        sqp_rows.convexified(exact, fallback, row, jnp.asarray(0.5)), np.diag([1.5, 0.5])
    )
    definite = jnp.array([[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_allclose(
        sqp_rows.convexified(definite, fallback, row, jnp.asarray(0.1)), definite + 0.1 * np.eye(2)
    )
    # -exact = diag(-1, 1) is indefinite along the first coordinate, which no row covers.
    np.testing.assert_allclose(
        sqp_rows.convexified(-exact, fallback, row, jnp.asarray(0.0)), np.diag([2.0, 3.0])
    )


@pytest.mark.slow
def test_a_qp_still_elastic_at_the_largest_weight_stalls_the_run():
    """At the 45-degree start (rows violated) with a large damping the step is short,
    the linearised rows stay violated: at the weight's cap the run ends ``STALLED``
    (a local minimum of the violation, no use going on); below it, it goes on."""
    config = SQP_CONFIG
    scen = scenarios.generate(0, 4, "paper")
    x0 = jnp.asarray(_driver.initial_guesses(scen, config)[0, 0])
    one = take(scen, 0)
    state = _init(x0, one, config=config)
    state = state._replace(own=state.own._replace(damping=jnp.asarray(1e6)))
    step = functools.partial(_one_step, x0=x0, scenario=one, config=config)
    capped = step(_with_weight(state, config.method.max_weight))
    below = step(state)
    assert int(capped.lane.status) == int(Status.STALLED)
    assert int(below.lane.status) == -1  # running
    assert float(below.own.weight) > float(state.own.weight)  # grew: the QP was elastic


def test_the_weight_falls_by_a_tenth_per_step_towards_twice_the_multipliers():
    """Started at a Gauss-Newton optimum (feasible, so the QP is not elastic) with a
    weight of 1e4, one step lowers it to 1e3 (a tenth, the multipliers being ~1e-2);
    a weight just above twice the largest multiplier falls to that bound."""
    config = SQP_CONFIG
    scen = take(scenarios.generate(0, 4, "paper"), slice(0, 1))
    optimum = solve(scen)
    assert bool(optimum.success[0])
    x0, one = jnp.asarray(optimum.free[0]), take(scen, 0)
    state = _init(x0, one, config=config)
    step = functools.partial(_one_step, x0=x0, scenario=one, config=config)
    high = step(_with_weight(state, 1e4))
    assert float(high.own.weight) == pytest.approx(1e3)
    bound = _sqp.WEIGHT_MARGIN * float(np.max(high.lane.multipliers))
    assert 1e-4 < bound < 1.0
    near = step(_with_weight(state, 1.05 * bound))
    assert float(near.own.weight) == pytest.approx(
        _sqp.WEIGHT_MARGIN * float(np.max(near.lane.multipliers)), rel=1e-6
    )
    assert float(near.own.weight) < 1.05 * bound
