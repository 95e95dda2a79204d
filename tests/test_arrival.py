"""jaxbez.arrival: the free arrival time, checked against re-solves at fixed durations
around the answer (each from the solver's own start), the independent verifier, the
straight-line bound on the shortest duration, and a batch against its single scenario."""

import numpy as np
import pytest

import jaxbez
from jaxbez import arrival
from jaxbez.solver._solution import check_solution_of

WEIGHT = 300.0  # m^2/s^2: the order of the paper preset's |dE*/dT|
WEIGHTS = np.array([WEIGHT, np.inf, WEIGHT])
RTOL = 1e-3  # the solver's accuracy on the objective (jaxbez.testing's default rtol)


@pytest.fixture(scope="module")
def scenarios():
    return jaxbez.scenarios.generate(1, 3, "paper")


@pytest.fixture(scope="module")
def result(scenarios):
    return arrival.solve_free_time(scenarios, time_weight=WEIGHTS, num_grid=7)


def _fixed(scenarios, index, durations):
    """Cold solves of scenario ``index[k]`` at ``durations[k]``."""
    batch = scenarios[np.asarray(index)].replace(duration=np.asarray(durations, float))
    return jaxbez.solve(batch)


def test_every_answer_is_certified_and_verified(scenarios, result):
    assert result.found.all()
    assert np.asarray(result.solution.success).all()
    np.testing.assert_array_equal(np.asarray(result.scenarios.duration), result.duration)
    check_solution_of(result.scenarios, result.solution)  # its fixed points are T*'s
    assert np.asarray(jaxbez.verify.verify(result.scenarios, result.solution.ctrl).passed).all()
    low, high = 0.5 * np.asarray(scenarios.duration), 2.0 * np.asarray(scenarios.duration)
    assert np.all((low <= result.duration) & (result.duration <= high))
    assert np.all(result.bracket <= 1.0)  # the default tol
    energy = np.asarray(result.solution.cost)
    expected = np.where(np.isinf(WEIGHTS), result.duration, energy + WEIGHTS * result.duration)
    np.testing.assert_allclose(result.objective, expected, rtol=1e-12)


def test_a_weighted_duration_beats_fixed_durations_around_it(scenarios, result):
    """``J(T*)`` is no worse (beyond the solver's accuracy) than cold solves 1 and 4 s
    either side, and much better than at the scenario's own duration where the grid
    moved ``T`` far from it."""
    weighted = np.flatnonzero(np.isfinite(WEIGHTS))
    offsets = np.array([-4.0, -1.0, 1.0, 4.0, 0.0])
    index = np.repeat(weighted, len(offsets))
    durations = (result.duration[weighted, None] + offsets).ravel()
    durations[len(offsets) - 1 :: len(offsets)] = np.asarray(scenarios.duration)[weighted]
    fixed = _fixed(scenarios, index, durations)
    assert np.asarray(fixed.success).all()
    j = (np.asarray(fixed.cost) + WEIGHT * durations).reshape(len(weighted), -1)
    assert np.all(result.objective[weighted, None] <= j * (1 + RTOL))
    assert np.any(result.objective[weighted] < j[:, -1] * (1 - 10 * RTOL))


def test_the_shortest_duration_is_the_first_certified_one(scenarios, result):
    """Cold solves 1 and 5 s below the bracket are not certified, the answer is, and no
    path is shorter than the straight line at the top speed."""
    k = int(np.flatnonzero(np.isinf(WEIGHTS))[0])
    shortest = result.duration[k]
    assert result.bracket[k] > 0  # not the range's lower bound: bisection ran
    durations = [shortest, shortest - result.bracket[k] - 1.0, shortest - result.bracket[k] - 5.0]
    fixed = _fixed(scenarios, [k, k, k], durations)
    np.testing.assert_array_equal(np.asarray(fixed.success), [True, False, False])
    one = scenarios[k]
    straight = np.linalg.norm(np.asarray(one.final - one.start), axis=-1).max()
    assert shortest >= straight / float(one.max_speed)


def test_a_batch_gives_what_each_scenario_gives_alone(scenarios, result):
    alone = arrival.solve_free_time(scenarios[1:2], time_weight=WEIGHTS[1], num_grid=7)
    assert alone.duration[0] == result.duration[1]
    assert alone.bracket[0] == result.bracket[1]
    np.testing.assert_array_equal(np.asarray(alone.solution.ctrl[0]), result.solution.ctrl[1])


def test_a_fixed_range_is_the_plain_solve(scenarios, capsys):
    one = scenarios[:1]
    got = arrival.solve_free_time(
        one, time_weight=WEIGHT, min_duration=420.0, max_duration=420.0, num_grid=2, progress=True
    )
    assert "jaxbez.solve_free_time" in capsys.readouterr().err  # the progress bar
    plain = jaxbez.solve(one.replace(duration=np.array([420.0])))
    assert got.duration[0] == 420.0 and got.bracket[0] == 0.0 and got.solves[0] == 2
    np.testing.assert_array_equal(np.asarray(got.solution.cost), np.asarray(plain.cost))
    assert got.objective[0] == float(plain.cost[0]) + WEIGHT * 420.0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"time_weight": -1.0}, "time_weight"),
        ({"time_weight": np.nan}, "time_weight"),
        ({"time_weight": [1.0, 2.0, 3.0]}, "time_weight must be a scalar or have shape"),
        ({"min_duration": 0.0}, "scenario 0"),
        ({"min_duration": 500.0, "max_duration": 450.0}, "min_duration and max_duration"),
        ({"max_duration": np.inf}, "finite"),
        ({"num_grid": 1}, "num_grid"),
        ({"num_grid": 3.0}, "num_grid"),
        ({"tol": 0.0}, "tol"),
    ],
)
def test_bad_arguments_are_refused_before_any_solve(changes, message):
    two = jaxbez.scenarios.generate(0, 2, "paper")
    kwargs = {"time_weight": WEIGHT, **changes}
    with pytest.raises(ValueError, match=message):
        arrival.solve_free_time(two, **kwargs)


def test_not_a_batch_is_refused():
    with pytest.raises(TypeError, match="Scenario"):
        arrival.solve_free_time({"duration": 1.0}, time_weight=WEIGHT)


def test_the_range_is_cut_where_a_fixed_control_point_leaves_the_airspace():
    """The cut is the validation's boundary: valid at it, refused just beyond it; a
    ``min_duration`` beyond it is refused by name."""
    scen = jaxbez.scenarios.generate(0, 64, "paper")
    longest = arrival._longest_in_airspace(scen)
    assert np.all(longest >= np.asarray(scen.duration))  # each scenario is valid as given
    k = int(np.argmin(longest))
    assert longest[k] < 2 * float(scen.duration[k])  # the default range is cut here
    scen[k : k + 1].replace(duration=np.array([longest[k]]))  # valid
    with pytest.raises(ValueError, match="outside the airspace"):
        scen[k : k + 1].replace(duration=np.array([longest[k] * 1.0001]))
    with pytest.raises(ValueError, match="stay in the airspace"):
        arrival.solve_free_time(scen[k : k + 1], time_weight=WEIGHT, min_duration=longest[k] + 1)
