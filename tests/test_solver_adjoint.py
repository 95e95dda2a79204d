"""Tests of the differentiable optimum (jaxbez.solver._adjoint and ._lagrangian):
a closed-form optimum, finite differences of warm-started re-solves, jit/vmap
consistency, forward against reverse mode, the NaN policy and its codes."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cases import single_vehicle
from solver_checks import energy_hessian

import jaxbez
from jaxbez import problem, scenarios
from jaxbez.scenarios import FIELDS
from jaxbez.solver import Derivative, SolverConfig, Status
from jaxbez.solver import _lagrangian as lagrangian

pytestmark = pytest.mark.slow  # tight solves and finite differences of re-solves

# Tight tolerances: a finite difference of re-solves is only as good as the solves.
TIGHT = SolverConfig.tight()


def unit_tangent(scen, name, index=None):
    """A Scenario-shaped tangent: 1 in field ``name`` (at ``[:, *index]``), 0 elsewhere."""
    leaves, treedef = jax.tree.flatten(scen)
    out = []
    for field, leaf in zip(FIELDS, leaves, strict=True):
        tangent = np.zeros(leaf.shape)
        if field == name:
            tangent[(slice(None), *index) if index else ...] = 1.0
        out.append(jnp.asarray(tangent))
    return treedef.unflatten(out)


def bumped(scen, name, index, step):
    value = np.array(getattr(scen, name))
    value[(slice(None), *index) if index else ...] += step
    return scen.replace(**{name: value})


# ------------------------------------------------------------- closed form


def closed_form_cost(scen):
    """min over P2..P(n-2) of sum integral |dP/dt|^2 dt for unconstrained vehicles, in jnp
    (independent of jaxbez: Bernstein Gram matrix and a linear solve)."""
    n = scen.degree
    hess = energy_hessian(n)
    free, fixed = np.arange(2, n - 1), np.array([0, 1, n - 1, n])
    step = (scen.duration / n)[:, None, None]
    ends = jnp.stack(
        [
            scen.start,
            scen.start + step * scen.start_velocity,
            scen.final - step * scen.final_velocity,
            scen.final,
        ],
        axis=-2,
    )
    inner = -jnp.einsum(
        "fg,bvgd->bvfd", np.linalg.solve(hess[np.ix_(free, free)], hess[np.ix_(free, fixed)]), ends
    )
    ctrl = jnp.zeros((*ends.shape[:2], n + 1, ends.shape[-1])).at[:, :, fixed].set(ends)
    ctrl = ctrl.at[:, :, free].set(inner)
    energy = jnp.einsum("ij,bvid,bvjd->b", hess, ctrl, ctrl) / scen.duration
    return energy, inner


@pytest.fixture(scope="module")
def lone():
    scen = single_vehicle()
    return scen, jaxbez.solve(scen, config=TIGHT)


def _closed_form_checks(scen, sol, rtol):
    ours = jaxbez.sensitivity(scen, sol, config=TIGHT)
    exact = jax.grad(lambda s: closed_form_cost(s)[0].sum())(scen)
    for name in ("start", "start_velocity", "final", "final_velocity", "duration"):
        got, want = np.asarray(getattr(ours, name)), np.asarray(getattr(exact, name))
        np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol * np.abs(want).max())
    # d x*/d final by forward and by reverse mode, against the closed form's Jacobian.
    jac_exact = jax.jacfwd(lambda f: closed_form_cost(scen.replace(final=f))[1])(scen.final)
    forward = jax.jacfwd(lambda f: jaxbez.optimal_free(scen.replace(final=f), sol, config=TIGHT))(
        scen.final
    )
    reverse = jax.jacrev(lambda f: jaxbez.optimal_free(scen.replace(final=f), sol, config=TIGHT))(
        scen.final
    )
    np.testing.assert_allclose(forward, jac_exact, atol=rtol * np.abs(jac_exact).max())
    np.testing.assert_allclose(reverse, forward, atol=1e-12)
    assert np.abs(jac_exact).max() > 0.1  # the derivative is not trivially zero


def test_derivatives_at_a_known_optimum_match_the_closed_form(lone):
    # At the exact optimum (no constraint active, zero multipliers) the envelope and
    # the implicit derivatives are those of the closed form to round-off.
    scen, sol = lone
    energy, inner = closed_form_cost(scen)
    exact = sol.replace(free=inner, cost=energy, multipliers=jnp.zeros_like(sol.multipliers))
    _closed_form_checks(scen, exact, rtol=1e-8)


def test_derivatives_at_the_solvers_optimum_match_the_closed_form(lone):
    # The same at the solver's answer: as accurate as the solve (stationarity 1e-8 in
    # its scaled units leaves ~1e-6 of the gradient).
    scen, sol = lone
    assert bool(sol.success[0]) and int(sol.status[0]) == Status.CONVERGED
    np.testing.assert_allclose(sol.energy, closed_form_cost(scen)[0], rtol=1e-12)
    _closed_form_checks(scen, sol, rtol=1e-5)


# ----------------------------------------------------- finite differences

# (field, index into the field after the batch axis, step)
# Steps: large against the re-solves' accuracy (~1e-4 m), small against the scales.
PERTURBATIONS = [
    ("min_separation", (), 0.05),
    ("max_accel", (), 1e-4),
    ("duration", (), 0.1),
    ("start", (0, 0), 0.5),
    ("final", (1, 1), 0.5),
]


# The tests that use `paper_solved` run on one pytest-xdist worker (`--dist loadgroup`),
# so that its solves run once per test run, not once per worker (measured in CI: the
# fixture's setup took 86 s and 73 s on the two workers).
ON_ONE_WORKER = pytest.mark.xdist_group("paper_solved")


@pytest.fixture(scope="module")
def paper_solved():
    """Paper scenarios solved tightly, the CONVERGED successes with an OK code kept,
    and every perturbation's +/- re-solve warm-started from the optimum (one batch)."""
    scen = scenarios.generate(0, 12, "paper")
    sol = jaxbez.solve(scen, config=TIGHT)
    codes = np.asarray(jaxbez.derivative_status(scen, sol, config=TIGHT))
    keep = np.flatnonzero(codes == Derivative.OK)[:6]
    assert len(keep) >= 5
    scen, sol = scen[keep], jax.tree.map(lambda x: x[keep], sol)
    batch = [
        bumped(scen, name, index, sign * step)
        for name, index, step in PERTURBATIONS
        for sign in (1, -1)
    ]
    stacked = jax.tree.map(lambda *xs: np.concatenate(xs), *batch)
    warm = np.tile(np.asarray(sol.free), (len(batch), 1, 1, 1))
    again = jaxbez.solve(stacked, config=TIGHT, x0=warm)
    return scen, sol, again


def relative_error(ours, reference):
    """Per-scenario ``|ours - reference| / |reference|`` (rows flattened); where the
    reference is zero to round-off (a field that does not move this optimum, e.g. an
    inactive separation), relative to the field's typical reference instead."""
    ours, reference = (np.asarray(x).reshape(len(x), -1) for x in (ours, reference))
    size = np.linalg.norm(reference, axis=1)
    floor = 1e-6 * np.max(size)
    return np.linalg.norm(ours - reference, axis=1) / np.maximum(size, floor)


def _differences(paper_solved):
    scen, _, again = paper_solved
    size = len(scen)
    for k, (name, index, step) in enumerate(PERTURBATIONS):
        part = slice(2 * k * size, (2 * k + 1) * size)
        plus = jax.tree.map(lambda x, part=part: np.asarray(x[part]), again)
        part = slice((2 * k + 1) * size, (2 * k + 2) * size)
        minus = jax.tree.map(lambda x, part=part: np.asarray(x[part]), again)
        assert plus.success.all() and minus.success.all()
        yield (
            name,
            index,
            (plus.cost - minus.cost) / (2 * step),
            (plus.free - minus.free) / (2 * step),
        )


@ON_ONE_WORKER
def test_cost_gradient_matches_finite_differences_of_warm_re_solves(paper_solved):
    scen, sol, _ = paper_solved
    grads = jaxbez.sensitivity(scen, sol, config=TIGHT)
    for name, index, fd_cost, _ in _differences(paper_solved):
        ours = np.asarray(getattr(grads, name))[(slice(None), *index)]
        error = relative_error(ours, fd_cost)
        assert np.median(error) <= 1e-4, (name, error)
        assert np.abs(fd_cost).max() > 0, name  # the field moves some optimum


@ON_ONE_WORKER
def test_point_derivative_matches_finite_differences_of_warm_re_solves(paper_solved):
    scen, sol, _ = paper_solved

    def jvp(tangent):
        return jax.jvp(lambda s: jaxbez.optimal_free(s, sol, config=TIGHT), (scen,), (tangent,))[1]

    for name, index, _, fd_free in _differences(paper_solved):
        error = relative_error(jvp(unit_tangent(scen, name, index)), fd_free)
        assert np.median(error) <= 1e-3, (name, error)


def test_length_objective_cost_gradient_matches_finite_differences():
    config = dataclasses.replace(TIGHT, objective="length")
    scen = single_vehicle()
    sol = jaxbez.solve(scen, config=config)
    assert bool(sol.success[0]) and int(sol.status[0]) == Status.CONVERGED
    grads = jaxbez.sensitivity(scen, sol, config=config)
    for name, index, step in [("duration", (), 0.1), ("final", (0, 1), 0.5)]:
        plus = jaxbez.solve(bumped(scen, name, index, step), config=config, x0=sol.free)
        minus = jaxbez.solve(bumped(scen, name, index, -step), config=config, x0=sol.free)
        fd = (np.asarray(plus.cost) - np.asarray(minus.cost)) / (2 * step)
        ours = np.asarray(getattr(grads, name))[(slice(None), *index)]
        np.testing.assert_allclose(ours, fd, rtol=1e-5)
        assert np.abs(fd).max() > 1e-3


# ------------------------------------------------ transformations, NaN policy


@ON_ONE_WORKER
def test_gradients_are_batch_independent_and_jit_consistent(paper_solved):
    scen, sol, _ = paper_solved
    batched = jaxbez.sensitivity(scen, sol, config=TIGHT)
    jitted = jax.jit(lambda s: jaxbez.sensitivity(s, sol, config=TIGHT))(scen)
    tangent = unit_tangent(scen, "max_accel")
    point = jax.jvp(lambda s: jaxbez.optimal_free(s, sol, config=TIGHT), (scen,), (tangent,))[1]
    for k in range(2):
        one_scen, one_sol = scen[k : k + 1], jax.tree.map(lambda x, k=k: x[k : k + 1], sol)
        alone = jaxbez.sensitivity(one_scen, one_sol, config=TIGHT)
        for name in FIELDS:
            np.testing.assert_allclose(
                getattr(alone, name)[0], getattr(batched, name)[k], rtol=1e-10, atol=1e-12
            )
        one_point = jax.jvp(
            lambda s, one_sol=one_sol: jaxbez.optimal_free(s, one_sol, config=TIGHT),
            (one_scen,),
            (unit_tangent(one_scen, "max_accel"),),
        )[1]
        np.testing.assert_allclose(one_point[0], point[k], rtol=1e-9, atol=1e-9)
    for name in FIELDS:
        np.testing.assert_allclose(getattr(jitted, name), getattr(batched, name), rtol=1e-12)
    # vmap over a stack of two perturbed copies of the batch.
    stacked = jax.tree.map(lambda x: jnp.stack([x, x]), scen)
    mapped = jax.vmap(lambda s: jaxbez.optimal_cost(s, sol, config=TIGHT))(stacked)
    np.testing.assert_array_equal(mapped, jnp.stack([sol.cost, sol.cost]))


def test_failures_give_nan_derivatives_for_their_scenario_only():
    scen = scenarios.generate(0, 6, "paper")
    separation = np.array(scen.min_separation)
    separation[0] = 3000.0  # proven infeasible: not attempted
    scen = scen.replace(min_separation=separation)
    sol = jaxbez.solve(scen)
    codes = np.asarray(jaxbez.derivative_status(scen, sol))
    assert codes[0] == Derivative.NOT_A_SUCCESS and int(sol.status[0]) == Status.INFEASIBLE
    assert set(codes[~np.asarray(sol.success)]) == {Derivative.NOT_A_SUCCESS}
    unconverged = np.asarray(sol.success & (sol.status != Status.CONVERGED))
    assert np.all(codes[unconverged] == Derivative.NOT_CONVERGED)
    assert (codes == Derivative.OK).sum() >= 2
    grads = jaxbez.sensitivity(scen, sol).max_accel
    cost_ok = np.asarray(sol.success & (sol.status == Status.CONVERGED))
    assert np.all(np.isfinite(grads[cost_ok])) and np.all(np.isnan(grads[~cost_ok]))
    np.testing.assert_array_equal(jaxbez.optimal_cost(scen, sol), sol.cost)  # values kept
    tangent = unit_tangent(scen, "duration")
    value, point = jax.jvp(lambda s: jaxbez.optimal_free(s, sol), (scen,), (tangent,))
    np.testing.assert_array_equal(value, sol.free)
    finite = np.all(np.isfinite(np.asarray(point)).reshape(len(scen), -1), axis=1)
    np.testing.assert_array_equal(finite, codes == Derivative.OK)


def test_wrong_config_and_tracing_solve_raise_clear_errors(lone):
    scen, sol = lone
    with pytest.raises(ValueError, match="pass the config of the solve"):
        jaxbez.optimal_cost(scen, sol, config=SolverConfig(separation_trackers=2, mode="sampled"))
    with pytest.raises(TypeError, match="solution must be a Solution"):
        jaxbez.optimal_cost(scen, tuple(sol))
    for transform in (jax.jit, jax.vmap):
        with pytest.raises(TypeError, match=r"host-driven.*jaxbez\.optimal_cost"):
            transform(jaxbez.solve)(scen)
    with pytest.raises(TypeError, match="host-driven"):
        jax.grad(lambda d: jaxbez.solve(scen.replace(duration=d)).cost.sum())(scen.duration)


def test_warm_start_is_the_first_start_and_is_checked(lone):
    scen, sol = lone
    again = jaxbez.solve(scen, config=TIGHT, x0=sol.free)
    assert int(again.inner_iterations[0]) < int(sol.inner_iterations[0])
    np.testing.assert_allclose(again.free, sol.free, atol=1e-6)
    with pytest.raises(ValueError, match=r"x0 must be real with shape \(B, m, n-3, d\)"):
        jaxbez.solve(scen, x0=np.zeros((1, 1, 3, 3)))


def test_solution_rows_are_the_problems_constraints_in_the_solutions_order(lone):
    scen, sol = lone
    one = scen[0]
    rows = lagrangian.solution_rows(sol.free[0], one, sol.trackers[0], TIGHT)
    blocks = problem.constraints(sol.free[:1], scen, "certified", bound_depth=TIGHT.bound_depth)
    np.testing.assert_allclose(rows, blocks.flat()[0] + TIGHT.constraint_margin, atol=1e-12)


def test_the_optimum_is_differentiable_in_an_airframe_limit():
    # Paper scenarios whose 20-degree climb limit binds at the optimum: d E* / d gamma_max
    # from the adjoint against central differences of tight re-solves.
    limit = np.deg2rad(20.0)
    scen = scenarios.generate(0, 16, "paper")[3:6].replace(max_climb_angle=limit)
    config = TIGHT
    solution = jaxbez.solve(scen, config=config)
    assert np.all(np.asarray(solution.status) == Status.CONVERGED)
    grad = np.asarray(jaxbez.sensitivity(scen, solution, config=config).max_climb_angle)
    h = 1e-4
    up, down = (
        jaxbez.solve(scen.replace(max_climb_angle=limit + sign * h), config=config)
        for sign in (1.0, -1.0)
    )
    central = (np.asarray(up.cost) - np.asarray(down.cost)) / (2 * h)
    assert np.all(grad < 0)  # a looser limit lowers the energy: it binds
    np.testing.assert_allclose(grad, central, rtol=1e-3)


def test_the_optimum_is_differentiable_in_a_zones_radius_and_centre():
    # A tower on the first vehicle's straight line: the path bends around it, and a
    # larger or moved tower changes the optimal energy (adjoint against central
    # differences of tight re-solves).
    scen = scenarios.generate(0, 16, "paper")[5:8]
    middle = (np.asarray(scen.start) + np.asarray(scen.final))[:, 0] / 2
    radius = np.full((3, 1), 300.0)
    zoned = scen.replace(
        zone_centre=middle[:, None, :],
        zone_radius=radius,
        zone_floor=np.full((3, 1), -np.inf),
        zone_ceiling=np.full((3, 1), np.inf),
    )
    solution = jaxbez.solve(zoned, config=TIGHT)
    assert np.all(np.asarray(solution.status) == Status.CONVERGED)
    grad = jaxbez.sensitivity(zoned, solution, config=TIGHT)
    h = 1e-2  # m
    up, down = (
        jaxbez.solve(zoned.replace(zone_radius=radius + sign * h), config=TIGHT)
        for sign in (1.0, -1.0)
    )
    central = (np.asarray(up.cost) - np.asarray(down.cost)) / (2 * h)
    assert np.all(np.asarray(grad.zone_radius)[:, 0] > 0)  # a larger zone costs energy
    np.testing.assert_allclose(np.asarray(grad.zone_radius)[:, 0], central, rtol=1e-3)
    shift = np.zeros((3, 1, 3))
    shift[..., 1] = h
    up, down = (
        jaxbez.solve(zoned.replace(zone_centre=middle[:, None, :] + sign * shift), config=TIGHT)
        for sign in (1.0, -1.0)
    )
    central = (np.asarray(up.cost) - np.asarray(down.cost)) / (2 * h)
    np.testing.assert_allclose(np.asarray(grad.zone_centre)[:, 0, 1], central, rtol=1e-3, atol=1e-3)
