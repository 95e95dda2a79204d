"""Tests of jaxbez.reference: the scipy reference against the JAX solver."""

import numpy as np
import pytest
from cases import crossing_pair, single_vehicle

from jaxbez import scenarios, solve
from jaxbez.reference import ReferenceResult, solve_scipy, solve_scipy_batch
from jaxbez.solver import Status


@pytest.mark.parametrize("method", ["SLSQP", "trust-constr"])
def test_scipy_and_jax_agree_on_easy_scenarios(method):
    # The single vehicle has a closed-form optimum; both solvers reach the same local
    # minimum of paper scenario 1 of seed 0 (on scenario 0 they find different ones).
    paper = scenarios.generate(0, 2, "paper")[1:2]
    cases = [single_vehicle()] + ([paper] if method == "SLSQP" else [])
    for scen in cases:
        ours = solve(scen)
        theirs = solve_scipy(scen[0], method=method)
        assert isinstance(theirs, ReferenceResult)
        assert bool(ours.success[0]) and theirs.success
        assert theirs.status == Status.CONVERGED
        np.testing.assert_allclose(theirs.energy, float(ours.energy[0]), rtol=1e-5)
        assert theirs.iterations > 0 and theirs.function_evaluations >= theirs.iterations


def test_slsqp_reports_its_failure_on_the_symmetric_crossing():
    # Both paths start on the symmetry plane's crossing: SLSQP's linearised separation is
    # degenerate there ("Inequality constraints incompatible"); the JAX solver solves it.
    theirs = solve_scipy(crossing_pair()[0])
    assert theirs.status == Status.STALLED and not theirs.success
    assert "incompatible" in theirs.message
    assert bool(solve(crossing_pair()).success[0])


def test_budget_exhaustion_is_max_iterations_and_success_is_certified():
    scen = scenarios.generate(0, 1, "paper")[0]
    result = solve_scipy(scen, maxiter=2)
    assert result.status == Status.MAX_ITERATIONS
    assert result.success == (result.max_violation <= 0.0)
    assert result.ctrl.shape == (3, 6, 3)


def test_batch_on_two_processes_equals_one_by_one():
    scen = scenarios.generate(1, 2, "paper")
    pooled = solve_scipy_batch(scen, processes=2, progress=False)
    for k in range(2):
        alone = solve_scipy(scen[k])
        np.testing.assert_allclose(pooled[k].ctrl, alone.ctrl, atol=1e-6)
        assert pooled[k].status == alone.status and pooled[k].success == alone.success


def test_bad_method_raises():
    with pytest.raises(ValueError, match="method"):
        solve_scipy(single_vehicle()[0], method="COBYLA")
