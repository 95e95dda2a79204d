"""Tests of jaxbez.solver._pool through jaxbez.solve: lanes, refill, packing, repair,
statuses, results independent of the batch, and the paper preset's success rate (no
false success)."""

import jax
import numpy as np
import pytest
from solver_checks import BENCHMARK_SUCCESS, dense_check

import jaxbez.solver._pool as pool_module
from jaxbez import feasibility, scenarios
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig, Status, certify, solve


@pytest.mark.slow
def test_batched_solve_equals_solving_each_alone(monkeypatch):
    scen = scenarios.generate(3, 3, "paper")
    # Two groups of one lane for three instances: the third waits for a free lane, and
    # once only one runs, one group is computed (the other is skipped).
    config = SolverConfig(batch_size=2, group_size=1)
    groups = []
    run_groups = pool_module.run_groups

    def spy(segment, state, lane_x0, lane_scenario, active, width, executor):
        assert state.lane.z.shape[0] == 2 and width == 1  # the pool's lanes, whatever the batch
        groups.append(active)
        return run_groups(segment, state, lane_x0, lane_scenario, active, width, executor)

    monkeypatch.setattr(pool_module, "run_groups", spy)
    batched = solve(scen, config=config)
    monkeypatch.undo()
    assert groups[0] == 2 and groups[-1] == 1, groups
    for k in range(3):
        alone = solve(scen[k : k + 1], config=config)
        for field in ("ctrl", "status", "success", "inner_iterations", "multipliers", "trackers"):
            np.testing.assert_array_equal(getattr(alone, field)[0], getattr(batched, field)[k])
    assert batched.ctrl.shape == (3, 3, 6, 3)
    assert batched.multipliers.shape[0] == 3


@pytest.mark.slow
def test_results_do_not_depend_on_the_batch_or_its_order():
    # An instance's result depends on its scenario, start and config only: 256 paper
    # scenarios in one batch, in 8 batches of 32, and in a shuffled order.
    scen = scenarios.generate(5, 256, "paper")
    whole = solve(scen)
    parts = [solve(scen[k : k + 32]) for k in range(0, 256, 32)]
    order = np.random.default_rng(0).permutation(256)
    shuffled = solve(scen[order])
    for field in ("ctrl", "status", "success", "inner_iterations", "multipliers"):
        reference = np.asarray(getattr(whole, field))
        np.testing.assert_array_equal(
            np.concatenate([np.asarray(getattr(p, field)) for p in parts]), reference
        )
        np.testing.assert_array_equal(
            np.asarray(getattr(shuffled, field))[np.argsort(order)], reference
        )
    assert 0.7 <= float(np.mean(whole.success)) <= 0.9  # a real sample of the preset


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
    assert float(solution.achieved_separation[1]) <= 20.0 + 1e-6
    # Without the screen the solver tries, and fails with its own status.
    tried = solve(broken, config=SolverConfig(screen=False))
    assert not bool(tried.success[1])
    assert int(tried.status[1]) in (Status.STALLED, Status.MAX_ITERATIONS)
    assert int(tried.inner_iterations[1]) > 0
    assert float(tried.max_violation[1]) > 0.6  # 1 - 20/60, less what the margin allows
    assert float(tried.achieved_separation[1]) <= 20.0 + 1e-6
    for out in (solution, tried):
        assert int(out.status[2]) == Status.INVALID_INPUT
        assert not bool(out.success[2])
        assert int(out.outer_iterations[2]) == 0
    # A scenario not attempted has no objective: NaN, as in the table; attempted ones
    # (the screen off: scenario 1 tried) keep theirs.
    for name in ("cost", "energy", "length"):
        assert np.isnan(getattr(solution, name)[1:]).all(), name
        assert np.isnan(getattr(tried, name)[2]) and np.isfinite(getattr(tried, name)[:2]).all()
    # The achieved separation's old name reads the same array, with a warning.
    with pytest.warns(DeprecationWarning, match="achieved_separation"):
        np.testing.assert_array_equal(solution.min_separation, solution.achieved_separation)
    # The healthy scenario of the same batch is unaffected by its neighbours, and
    # the screen changes nothing for it.
    np.testing.assert_allclose(solution.ctrl[0], solve(good).ctrl[0], atol=1e-6)
    np.testing.assert_array_equal(solution.ctrl[0], tried.ctrl[0])


@pytest.fixture(scope="module")
def paper64():
    scen = scenarios.generate(0, 64, "paper")
    return scen, solve(scen)


@pytest.mark.slow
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
    bound = feasibility.clearance_bound(scen).bound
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
        np.testing.assert_array_equal(
            np.asarray(getattr(repaired, field))[~fooled],
            np.asarray(getattr(plain, field))[~fooled],
        )
    assert np.all(repaired.inner_iterations[fooled] > plain.inner_iterations[fooled])
    assert np.all(repaired.outer_iterations[fooled] > plain.outer_iterations[fooled])
    # Most of them are then certified successes (measured: both of them on this sample).
    assert np.asarray(repaired.success)[fooled].mean() >= 0.5
    assert np.all(
        np.asarray(repaired.max_violation)[fooled] <= np.asarray(plain.max_violation)[fooled]
    )
