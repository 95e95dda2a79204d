"""The contract every solving method keeps (jaxbez.solver._core), for each method.

One instance's ``init`` and ``step`` without the pool: the lane at the start, a closed-
form unconstrained optimum, a constrained optimum's KKT conditions, invalid input; and
the shared KKT test and termination rule.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cases import crossing_pair, single_vehicle

from jaxbez import problem
from jaxbez.solver import SQP, AugmentedLagrangian, SolverConfig, Status, _core, _tracked, rows
from jaxbez.solver._solution import RUNNING

METHODS = [AugmentedLagrangian(), SQP()]
# Row evaluations per iteration: the iteration's own rows and every line-search trial
# (the augmented Lagrangian's 11), or the SQP's 11 trials, its correction and the QP's rows.
EVALUATIONS_PER_STEP = {"augmented-lagrangian": 12, "sqp": 13}


@functools.partial(jax.jit, static_argnames="config")
def _loop(x0, scenario, config, steps):
    state = _core.init(x0, scenario, config)

    def body(carry):
        k, st = carry
        here = _core.evaluate(
            st.lane, x0, scenario, config, k % config.separation_search_every == 0
        )
        new = config.method.step(st, here, config)
        return k + 1, jax.tree.map(lambda a, b: jnp.where(st.lane.status == RUNNING, a, b), new, st)

    _, last = jax.lax.while_loop(lambda c: c[0] < steps, body, (0, state))
    return state, last


def run(x0, scenario, config, steps):
    """``steps`` iterations of one instance (the trackers' search every 4th): one
    compilation per config and shape, whatever ``steps``."""
    return _loop(x0, scenario, config=config, steps=jnp.asarray(steps))


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS, ids=lambda m: m.name)
def test_init_gives_a_running_lane_at_the_start(method):
    config = SolverConfig(method=method, stationarity_tol=1e-6)
    scen = crossing_pair()[0]
    x0 = problem.initial_guess(scen, "45deg")
    state, _ = run(x0, scen, config, 0)
    lane = state.lane
    assert int(lane.status) == RUNNING
    assert lane.z.shape == (x0.size,) and not np.any(lane.z)
    assert lane.trackers.shape == (1, config.separation_trackers, 2)
    rows_per_vehicle = len(rows.kinematic_order(2, 5, config))
    assert lane.multipliers.shape == (rows_per_vehicle + config.separation_trackers,)
    assert not np.any(lane.multipliers)
    assert int(lane.steps) == int(lane.outer) == int(lane.evaluations) == 0
    # The cost's Hessian at the start: the energy is quadratic, so it is exact.
    scale = rows.scaling(x0, scen, config)
    expected = jax.hessian(lambda z: rows.cost(z, scale, scen, config))(lane.z)
    np.testing.assert_allclose(state.own.hess_cost, expected, rtol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS, ids=lambda m: m.name)
def test_steps_reach_the_closed_form_optimum_of_an_unconstrained_case(method):
    # One vehicle, no active constraint: both methods are Newton on the energy.
    config = SolverConfig(method=method, stationarity_tol=1e-6)
    scen = single_vehicle()[0]
    x0 = problem.initial_guess(scen, "45deg")
    _, state = run(x0, scen, config, 60)
    lane = state.lane
    assert int(lane.status) == Status.CONVERGED
    assert 1 <= int(lane.steps) < 60
    assert int(lane.evaluations) == EVALUATIONS_PER_STEP[method.name] * int(lane.steps)
    # Unconstrained minimum of the (scaled) quadratic energy, by a linear solve.
    scale = rows.scaling(x0, scen, config)
    grad0 = jax.grad(lambda z: rows.cost(z, scale, scen, config))(jnp.zeros(x0.size))
    hess = np.asarray(state.own.hess_cost)
    exact = -np.linalg.solve(hess, np.asarray(grad0))
    # The KKT stop (|grad| <= stationarity_tol) leaves z within tol / (smallest
    # curvature) of the minimum, per coordinate of the gradient.
    assert float(lane.stationarity) <= config.stationarity_tol
    bound = config.stationarity_tol / np.linalg.eigvalsh(hess)[0] * np.sqrt(x0.size)
    assert float(np.linalg.norm(np.asarray(lane.z) - exact)) <= bound
    assert bound < 1e-3  # kilometres: the test is not vacuous


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS, ids=lambda m: m.name)
def test_crossing_pair_converges_onto_its_separation_constraint(method):
    config = SolverConfig(method=method)
    scen = crossing_pair()[0]
    x0 = problem.initial_guess(scen, "45deg")
    _, state = run(x0, scen, config, 300)
    lane = state.lane
    assert int(lane.status) == Status.CONVERGED
    scale = rows.scaling(x0, scen, config)
    g = _tracked.tracked_rows(lane.z, scale, scen, lane.trackers, config)
    kinematic = len(rows.kinematic_order(2, 5, config))
    # KKT at the returned point: feasible, complementary, the separation active.
    assert float(jnp.max(g)) <= config.feasibility_tol
    assert float(jnp.max(jnp.abs(jnp.minimum(-g, lane.multipliers)))) <= 1e-6
    assert float(jnp.max(lane.multipliers[kinematic:])) > 0
    assert float(lane.stationarity) <= config.stationarity_tol


@pytest.mark.parametrize("method", METHODS, ids=lambda m: m.name)
def test_invalid_input_is_marked_and_not_stepped(method):
    config = SolverConfig(method=method, stationarity_tol=1e-6)
    scen = single_vehicle()[0]
    x0 = problem.initial_guess(scen, "45deg").at[0, 0, 0].set(jnp.nan)
    first, last = run(x0, scen, config, 5)
    assert int(first.lane.status) == Status.INVALID_INPUT
    assert int(last.lane.steps) == 0 and not np.any(np.isnan(last.lane.z))


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        (dict(finite=False, converged=True, stalled=True, spent=True), Status.NON_FINITE),
        (dict(finite=True, converged=True, stalled=True, spent=True), Status.CONVERGED),
        (dict(finite=True, converged=False, stalled=True, spent=True), Status.STALLED),
        (dict(finite=True, converged=False, stalled=False, spent=True), Status.MAX_ITERATIONS),
        (dict(finite=True, converged=False, stalled=False, spent=False), RUNNING),
    ],
)
def test_terminate_gives_the_first_reason_in_priority_order(flags, expected):
    assert int(_core.terminate(**{k: jnp.asarray(v) for k, v in flags.items()})) == int(expected)


def test_kkt_measures_the_lagrangians_gradient_feasibility_and_complementarity():
    """A hand-made evaluation: stationarity is |grad f + J^T lambda|_inf, and each of the
    three conditions alone can fail the test."""
    from jaxbez.solver._linearization import Linearization

    config = SolverConfig()
    lin = Linearization(
        values=jnp.array([-0.5, 0.0, -1e-9]),
        kinematic=jnp.array([[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]]),
        separation=jnp.zeros((0, 1, 2, 2)),
        pairs=jnp.zeros((0, 2), int),
    )
    here = _core.Evaluation(
        None, None, lin, jnp.asarray(0.0), jnp.array([-2.0, -3.0]), None, None, None
    )
    stationarity, converged = _core.kkt(here, jnp.array([0.0, 3.0, 2.0]), config)
    assert float(stationarity) == pytest.approx(2.0)  # |(-2 + 2, -3 + 3 + 2)|_inf
    assert not bool(converged)
    stationarity, converged = _core.kkt(here, jnp.array([0.0, 1.0, 2.0]), config)
    assert float(stationarity) == 0.0 and bool(converged)
    # A multiplier on an inactive row (g = -0.5) breaks complementarity.
    _, converged = _core.kkt(here, jnp.array([1e-3, 1.0, 2.0]), config)
    assert not bool(converged)
    # A violated row breaks feasibility.
    violated = here._replace(lin=lin._replace(values=jnp.array([-0.5, 1e-3, 0.0])))
    _, converged = _core.kkt(violated, jnp.array([0.0, 1.0, 2.0]), config)
    assert not bool(converged)
