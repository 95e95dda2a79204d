"""Tests of jaxbez.reference: the scipy reference against the JAX solver."""

import jax
import numpy as np
import pytest
from cases import crossing_pair, single_vehicle, trail_on_one_line

from jaxbez import scenarios, solve
from jaxbez.reference import ReferenceResult, solve_scipy, solve_scipy_batch
from jaxbez.solver import Status


@pytest.mark.slow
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


@pytest.mark.slow
def test_slsqp_solves_temporal_separation_on_the_same_rows():
    # A trail on one line: the uniform straight lines, 150 m apart at every instant.
    scen = trail_on_one_line("temporal")
    ours = solve(scen)
    theirs = solve_scipy(scen[0])
    assert bool(ours.success[0]) and theirs.success
    assert theirs.achieved_separation == pytest.approx(150.0, abs=1e-2)
    np.testing.assert_allclose(theirs.energy, float(ours.energy[0]), rtol=1e-6)


@pytest.mark.slow
def test_slsqp_reports_its_failure_on_the_symmetric_crossing():
    # Both paths start on the symmetry plane's crossing: SLSQP's linearised separation is
    # degenerate there ("Inequality constraints incompatible"). The JAX solver solves it:
    # tests/test_solver_driver.py::test_symmetric_two_vehicle_crossing_keeps_the_symmetry...
    theirs = solve_scipy(crossing_pair()[0])
    assert theirs.status == Status.STALLED and not theirs.success
    assert "incompatible" in theirs.message


def test_budget_exhaustion_is_max_iterations_and_success_is_certified():
    scen = scenarios.generate(0, 1, "paper")[0]
    result = solve_scipy(scen, maxiter=2)
    assert result.status == Status.MAX_ITERATIONS
    assert result.success == (result.max_violation <= 0.0)
    assert result.ctrl.shape == (3, 6, 3)


@pytest.mark.slow
def test_batch_on_two_processes_returns_each_scenario_its_own_result():
    # The workers run single-threaded XLA, the test process does not: float sums differ in
    # their last bits and SLSQP amplifies that (measured: 2.4 mm on one coordinate), so
    # pool results are compared with pool results. One pool (one start of the workers)
    # solves the scenarios and then the same ones reversed: each copy must get the same
    # answer, exactly, at its own place, whichever worker ran it.
    scen = scenarios.generate(1, 3, "paper")
    both = scenarios.concatenate([scen, jax.tree.map(lambda x: x[::-1], scen)])
    results = solve_scipy_batch(both, processes=2, progress=False)
    pooled, backwards = results[:3], results[3:][::-1]
    for k in range(3):
        np.testing.assert_array_equal(pooled[k].ctrl, backwards[k].ctrl)
        assert pooled[k].status == backwards[k].status
        assert pooled[k].success == backwards[k].success
        np.testing.assert_allclose(
            pooled[k].ctrl[:, [0, 1, -2, -1]],
            np.asarray(scenarios.fixed_control_points(scen[k])),
            atol=1e-9,
        )
    assert len({float(r.cost) for r in pooled}) == 3  # three different scenarios


@pytest.mark.slow
def test_a_dead_worker_raises_instead_of_hanging(tmp_path):
    # A script without the main guard: every spawned worker imports it again and dies
    # starting its own batch. The batch must stop with an error that says why.
    import subprocess
    import sys

    script = tmp_path / "unguarded.py"
    script.write_text(
        "import jaxbez\n"
        "from jaxbez import reference\n"
        "scen = jaxbez.scenarios.generate(9, 2, 'paper')\n"
        "reference.solve_scipy_batch(scen, processes=2, progress=False)\n"
    )
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert done.returncode != 0
    assert "a worker process of the reference batch died" in done.stderr
    assert "__main__" in done.stderr


@pytest.mark.slow
def test_the_workers_compile_into_this_processs_cache(tmp_path):
    import jaxbez

    scen = scenarios.generate(9, 2, "paper")
    names = (
        "jax_compilation_cache_dir",
        "jax_persistent_cache_min_compile_time_secs",
        "jax_persistent_cache_min_entry_size_bytes",
        "jax_compilation_cache_max_size",
    )
    saved = {name: getattr(jax.config, name) for name in names}
    try:
        cache = jaxbez.enable_compilation_cache(tmp_path / "cache")
        assert not any(cache.iterdir())
        solve_scipy_batch(scen, processes=2, progress=False)
    finally:
        for name, value in saved.items():
            jax.config.update(name, value)
    assert any(cache.iterdir())  # the workers' compilations, written there


def test_bad_method_raises():
    with pytest.raises(ValueError, match="method"):
        solve_scipy(single_vehicle()[0], method="COBYLA")
