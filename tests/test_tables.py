"""Tests of jaxbez.tables and of Solution's indexing by scenario."""

import jax
import numpy as np
import pytest

import jaxbez
from jaxbez import scenarios, tables
from jaxbez.testing import assert_paths_verified


@pytest.fixture(scope="module")
def solved():
    # Heading 0 puts the paper's +x formation in trail: most such scenarios are proven
    # infeasible (not attempted), so both kinds of rows are here.
    trail = scenarios.generate(4, 4, "paper", final_heading=0.0)
    scen = scenarios.concatenate([scenarios.generate(4, 6, "paper"), trail])
    return scen, jaxbez.solve(scen)


@pytest.mark.slow
def test_columns_are_the_solution_per_scenario(solved):
    scen, sol = solved
    assert_paths_verified(scen, sol.ctrl, where=sol.success)  # the successes are real
    frame = jaxbez.to_dataframe(scen, sol)
    assert len(frame) == 10 and list(frame["scenario"]) == list(range(10))
    assert len(set(frame.columns)) == len(frame.columns)
    np.testing.assert_array_equal(frame["min_separation"], 60.0)  # required, not achieved
    np.testing.assert_array_equal(frame["achieved_separation"], np.asarray(sol.achieved_separation))
    np.testing.assert_array_equal(frame["success"], np.asarray(sol.success))
    np.testing.assert_array_equal(frame["max_accel"], np.asarray(scen.max_accel))
    names = [jaxbez.Status(int(s)).name for s in sol.status]
    assert list(frame["status"]) == names
    np.testing.assert_allclose(frame["final_heading_deg"][6:], 0.0, atol=1e-9)
    attempted = ~frame["status"].isin(["INFEASIBLE", "INVALID_INPUT"])
    assert (~attempted).any() and attempted.any()
    assert frame.loc[~attempted, ["cost", "energy", "length"]].isna().all().all()
    np.testing.assert_array_equal(frame.loc[attempted, "cost"], np.asarray(sol.cost)[attempted])
    np.testing.assert_array_equal(frame["proven_infeasible"], frame["status"] == "INFEASIBLE")
    table = jaxbez.to_arrow(scen, sol)
    assert table.num_rows == 10 and table.schema.field("status").type == "string"
    assert table.column_names == list(frame.columns)


def test_columns_check_their_input(solved):
    scen, sol = solved
    with pytest.raises(ValueError, match="10 scenarios but a solution of 3"):
        tables.columns(scen, sol[:3])
    with pytest.raises(TypeError, match="solution must be a jaxbez Solution"):
        tables.columns(scen, sol.as_dict())


def test_solution_indexes_by_scenario(solved):
    _, sol = solved
    assert sol.num_scenarios == len(sol) == 10  # a batch, as Scenario
    mask = np.asarray(sol.success)
    for index in (3, -1, slice(2, 5), mask, np.array([0, 7])):
        part = sol[index]
        assert isinstance(part, jaxbez.Solution)
        for name, field in part.as_dict().items():
            np.testing.assert_array_equal(field, np.asarray(getattr(sol, name))[index])
    with pytest.raises(IndexError, match="Solution index 10 is out of range for 10 rows"):
        sol[10]
    with pytest.raises(IndexError, match="Solution index -11"):
        sol[-11]
    # Iteration goes over the scenarios, as indexing does.
    rows = list(sol)
    assert len(rows) == 10 and all(isinstance(r, jaxbez.Solution) for r in rows)
    np.testing.assert_array_equal(rows[4].cost, np.asarray(sol.cost)[4])
    with pytest.raises(TypeError, match="no length"):
        len(sol[0])
    # A pytree of its fields: tree maps keep the type.
    doubled = jax.tree.map(lambda x: x, sol)
    assert isinstance(doubled, jaxbez.Solution) and len(jax.tree.leaves(sol)) == 16
    assert len(jaxbez.Solution.fields) == 16
    replaced = sol.replace(cost=sol.cost + 1.0)
    np.testing.assert_array_equal(replaced.cost, np.asarray(sol.cost) + 1.0)
    assert replaced.as_dict().keys() == sol.as_dict().keys()
