"""Tests of jaxbez.solver.al: one instance's init, step and terminate, without the pool."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cases import crossing_pair, single_vehicle

from jaxbez import problem
from jaxbez.solver import SolverConfig, Status, al, rows
from jaxbez.solver.solution import RUNNING

CONFIG = SolverConfig(stationarity_tol=1e-6)


@functools.partial(jax.jit, static_argnums=(2, 3))
def run(x0, scenario, config, steps):
    """``steps`` AL iterations of one instance (the trackers' search every 4th)."""
    state = al.init(x0, scenario, config)

    def body(k, st):
        new = al.step(st, x0, scenario, config, k % config.separation_search_every == 0)
        return jax.tree.map(lambda a, b: jnp.where(st.status == RUNNING, a, b), new, st)

    return state, jax.lax.fori_loop(0, steps, body, state)


def test_init_gives_a_running_state_at_the_start():
    scen = crossing_pair()[0]
    x0 = problem.initial_guess(scen, "45deg")
    state, _ = run(x0, scen, CONFIG, 0)
    assert int(state.status) == RUNNING
    assert state.z.shape == (x0.size,) and not np.any(state.z)
    assert state.trackers.shape == (1, CONFIG.separation_trackers, 2)
    assert state.multipliers.shape == (
        len(rows.kinematic_order(2, 5, CONFIG)) + CONFIG.separation_trackers,
    )
    assert not np.any(state.multipliers) and float(state.penalty) > 0
    # The cost's Hessian at the start: the energy is quadratic, so it is exact.
    scale = rows.scaling(x0, scen, CONFIG)
    expected = jax.hessian(lambda z: rows.cost(z, scale, scen, CONFIG))(state.z)
    np.testing.assert_allclose(state.hess_f0, expected, rtol=1e-12)


def test_steps_reach_the_closed_form_optimum_of_an_unconstrained_case():
    # One vehicle, no active constraint: the AL iteration is Newton on the energy.
    scen = single_vehicle()[0]
    x0 = problem.initial_guess(scen, "45deg")
    _, state = run(x0, scen, CONFIG, 60)
    assert int(state.status) == Status.CONVERGED
    assert 1 <= int(state.steps) < 60 and int(state.outer) >= 1
    assert int(state.evaluations) == 12 * int(state.steps)  # 11 trials + the rows
    # Unconstrained minimum of the (scaled) quadratic energy, by a linear solve.
    scale = rows.scaling(x0, scen, CONFIG)
    grad0 = jax.grad(lambda z: rows.cost(z, scale, scen, CONFIG))(jnp.zeros(x0.size))
    hess = np.asarray(state.hess_f0)
    exact = -np.linalg.solve(hess, np.asarray(grad0))
    # The KKT stop (|grad| <= stationarity_tol) leaves z within tol / (smallest
    # curvature) of the minimum, per coordinate of the gradient.
    assert float(state.stationarity) <= CONFIG.stationarity_tol
    bound = CONFIG.stationarity_tol / np.linalg.eigvalsh(hess)[0] * np.sqrt(x0.size)
    assert float(np.linalg.norm(np.asarray(state.z) - exact)) <= bound
    assert bound < 1e-3  # kilometres: the test is not vacuous


def test_crossing_pair_converges_onto_its_separation_constraint():
    scen = crossing_pair()[0]
    x0 = problem.initial_guess(scen, "45deg")
    _, state = run(x0, scen, SolverConfig(), 300)
    assert int(state.status) == Status.CONVERGED
    scale = rows.scaling(x0, scen, SolverConfig())
    g = rows.tracked_rows(state.z, scale, scen, state.trackers, SolverConfig())
    kinematic = len(rows.kinematic_order(2, 5, SolverConfig()))
    # KKT at the returned point: feasible, complementary, the separation active.
    assert float(jnp.max(g)) <= SolverConfig().feasibility_tol
    assert float(jnp.max(jnp.abs(jnp.minimum(-g, state.multipliers)))) <= 1e-6
    assert float(jnp.max(state.multipliers[kinematic:])) > 0


def test_invalid_input_is_marked_and_not_stepped():
    scen = single_vehicle()[0]
    x0 = problem.initial_guess(scen, "45deg").at[0, 0, 0].set(jnp.nan)
    first, last = run(x0, scen, CONFIG, 5)
    assert int(first.status) == Status.INVALID_INPUT
    assert int(last.steps) == 0 and not np.any(np.isnan(last.z))


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        (dict(finite=False, converged=True, stalled=True), Status.NON_FINITE),
        (dict(finite=True, converged=True, stalled=True), Status.CONVERGED),
        (dict(finite=True, converged=False, stalled=True), Status.STALLED),
        (dict(finite=True, converged=False, stalled=False, outer=40), Status.MAX_ITERATIONS),
        (dict(finite=True, converged=False, stalled=False, steps=300), Status.MAX_ITERATIONS),
        (dict(finite=True, converged=False, stalled=False), RUNNING),
    ],
)
def test_terminate_gives_the_first_reason_in_priority_order(flags, expected):
    arguments = dict(outer=3, steps=10) | flags
    arguments = {k: jnp.asarray(v) for k, v in arguments.items()}
    assert int(al.terminate(**arguments, config=SolverConfig())) == int(expected)
