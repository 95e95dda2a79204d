"""Tests of jaxbez.testing and its pytest plugin (jaxbez_pytest)."""

import subprocess
import sys

import numpy as np
import pytest

import jaxbez
from jaxbez import problem, testing
from jaxbez.testing import assert_matches_reference, assert_paths_verified

CONFIG = jaxbez.SolverConfig()


@pytest.fixture(scope="module")
def solved(jaxbez_scenarios):
    scen = jaxbez_scenarios(24, seed=2)
    return scen, jaxbez.solve(scen, config=CONFIG)


def test_the_plugin_fixtures(paper_scenarios, jaxbez_scenarios):
    assert paper_scenarios.batch_shape == (16,) and paper_scenarios.num_vehicles == 3
    assert jaxbez_scenarios(16) is paper_scenarios  # cached for the session
    assert jaxbez_scenarios(4, preset="crossing").num_vehicles == 4
    code = "import sys, jaxbez_pytest; print('jax' in sys.modules, 'jaxbez' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]  # loading the plugin imports nothing


@pytest.mark.slow
def test_assert_paths_verified_names_scenarios_and_constraints(solved):
    scen, sol = solved
    assert_paths_verified(scen, sol.ctrl, where=sol.success)  # every success passes
    ok = np.flatnonzero(np.asarray(sol.success))[:2]
    ctrl = np.array(sol.ctrl)
    ctrl[ok[0], 1] = ctrl[ok[0], 0]  # vehicle 1 flies vehicle 0's path: separation 0
    ctrl[ok[1], 0, 2] += 1e5  # a free point 100 km out: airspace, speed, acceleration
    with pytest.raises(AssertionError) as error:
        assert_paths_verified(scen, ctrl, where=sol.success)
    message = str(error.value)
    assert message.startswith(f"2 of {int(sol.success.sum())} paths fail the independent check")
    first = next(line for line in message.splitlines() if f"scenario {ok[0]}: " in line)
    assert "boundary conditions off by" in first  # vehicle 1 no longer ends at its end
    assert "separation -1 (paths 0 m apart, E_min 60 m)" in first
    assert f"scenario {ok[1]}: " in message and "airspace" in message and "accel" in message
    assert "array(" not in message


def test_matching_answers_pass(solved):
    scen, sol = solved
    same = testing.References(
        np.asarray(sol.free), np.asarray(sol.cost) * (1 + 1e-5), np.asarray(sol.success)
    )
    comparison = assert_matches_reference(scen, sol, same, rtol=1e-3)
    np.testing.assert_array_equal(comparison.common, np.asarray(sol.success))
    assert comparison.same.sum() == comparison.common.sum() and not comparison.not_a_minimum.any()


def test_a_reference_stopped_short_of_a_minimum_fails(solved):
    scen, sol = solved
    guess = np.asarray(problem.initial_guess(scen, "45deg"))  # not a minimum
    cost = np.asarray(problem.objective(guess, scen, "energy"))
    short = testing.References(guess, cost, np.asarray(sol.success))
    with pytest.raises(AssertionError, match="the reference's answer polished by jaxbez") as error:
        assert_matches_reference(scen, sol, short, rtol=1e-3)
    # The message gives both objectives and the polished one, jaxbez's below the guess's.
    line = next(x for x in str(error.value).splitlines() if "polished by jaxbez" in x)
    polished = float(line.rsplit(": ", 1)[1])
    k = int(line.split("scenario ")[1].split(":")[0])
    assert polished < cost[k] * (1 - 1e-3) and f"reference {cost[k]:.6g}" in line
    # As a test of jaxbez (fail_on="jaxbez") the reference's shortfall is reported, not
    # failed; the polish and the shortfall are in the Comparison.
    comparison = assert_matches_reference(scen, sol, short, rtol=1e-3, fail_on="jaxbez")
    assert comparison.reference_short.any()
    np.testing.assert_array_equal(comparison.reference_short, comparison.not_a_minimum)
    shortfall = np.flatnonzero(comparison.reference_short)
    assert np.all(comparison.polished[shortfall] < cost[shortfall])


def test_bad_arguments_of_the_assertions_fail_clearly(solved):
    scen, sol = solved
    refs = testing.References(np.asarray(sol.free), np.asarray(sol.cost), np.asarray(sol.success))
    for rtol in (-1.0, np.nan, "1e-3"):
        with pytest.raises(ValueError, match="rtol must be a finite number >= 0"):
            assert_matches_reference(scen, sol, refs, rtol=rtol)
    with pytest.raises(ValueError, match="fail_on must be"):
        assert_matches_reference(scen, sol, refs, fail_on="reference")
    with pytest.raises(TypeError, match="reference must be a list"):
        assert_matches_reference(scen, sol, {"cost": refs.cost})
    first = np.flatnonzero(refs.success)[0]
    nan_cost = refs._replace(cost=np.where(np.arange(len(refs.cost)) == first, np.nan, refs.cost))
    with pytest.raises(ValueError, match=rf"without a finite cost: scenarios \[{first}\]"):
        assert_matches_reference(scen, sol, nan_cost)
    ctrl = np.asarray(sol.ctrl)
    for where in ([False], [5] * len(sol), np.ones(len(sol), int)):
        with pytest.raises(ValueError, match="where must be a"):
            assert_paths_verified(scen, ctrl, where=where)


@pytest.mark.slow
def test_a_jaxbez_minimum_that_the_references_polish_leaves_is_another_minimum(solved, monkeypatch):
    """An interior-point polish can leave a strict local minimum for a cheaper basin
    (IPOPT does on scenario 6 of the paper fixture): jaxbez's own tight polish decides."""
    from jaxbez.testing import _asserts

    scen, sol = solved
    ok = np.flatnonzero(np.asarray(sol.success))[:3]
    sub, mine = scen[ok], sol[ok]
    cheaper = np.asarray(mine.cost) * 0.99  # a reference answer 1 % below, elsewhere
    better = testing.References(np.asarray(mine.free) + 1.0, cheaper, np.ones(3, bool))
    monkeypatch.setattr(_asserts, "_polish_with_reference", lambda *args: cheaper)
    comparison = assert_matches_reference(sub, mine, better, rtol=1e-3, fail_on="jaxbez")
    assert comparison.other_minimum.all() and not comparison.not_a_minimum.any()
    np.testing.assert_allclose(comparison.self_polished, np.asarray(mine.cost), rtol=1e-3)
    # An answer that is not a minimum (the initial guess, claimed as jaxbez's): its own
    # polish improves it, so the reference's improvement is a failure.
    guess = np.asarray(problem.initial_guess(sub, "45deg"))
    cost = np.asarray(problem.objective(guess, sub, "energy"))
    short = mine.replace(free=guess, cost=cost)
    reference = testing.References(np.asarray(mine.free), np.asarray(mine.cost), np.ones(3, bool))
    monkeypatch.setattr(_asserts, "_polish_with_reference", lambda *args: np.asarray(mine.cost))
    with pytest.raises(AssertionError, match="jaxbez's own tight polish"):
        assert_matches_reference(sub, short, reference, rtol=1e-3, fail_on="jaxbez")


@pytest.mark.slow
def test_different_local_minima_are_told_apart(solved):
    scen, sol = solved
    # The same solver from the straight-line guess: a converged answer of its own, in
    # another basin for some scenarios.
    line = jaxbez.solve(scen, config=CONFIG, x0=np.asarray(problem.initial_guess(scen, "line")))
    both = np.asarray(sol.success) & np.asarray(line.success)
    worse = both & (np.asarray(line.cost) > np.asarray(sol.cost) * (1 + 1e-3))
    assert worse.any(), "no scenario with two minima in this batch"
    keep = np.flatnonzero(worse | (both & np.isclose(line.cost, sol.cost, rtol=1e-6)))
    other = testing.References(
        np.asarray(line.free)[keep], np.asarray(line.cost)[keep], np.asarray(line.success)[keep]
    )
    comparison = assert_matches_reference(scen[keep], sol[keep], other, config=CONFIG)
    assert comparison.other_minimum.sum() == worse.sum() and not comparison.not_a_minimum.any()


def test_stack_references_from_scipy_results(solved):
    scen, _ = solved
    from jaxbez.reference import solve_scipy

    results = [solve_scipy(scen[0], config=CONFIG)] * 2
    stacked = testing.stack_references(results)
    assert stacked.free.shape == (2, 3, 2, 3)
    np.testing.assert_array_equal(stacked.cost, [r.cost for r in results])
