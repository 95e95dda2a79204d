"""Tests of jaxbez.feasibility: the infeasibility proofs against closed forms and paths."""

import numpy as np
import pytest

from jaxbez import bezier, feasibility, problem, scenarios, verify
from jaxbez.feasibility import clearance_bound, kinematic_bound
from jaxbez.scenarios import Scenario


def test_analysis_re_exports_the_proofs():
    assert feasibility.clearance_bound is clearance_bound
    assert feasibility.kinematic_bound is kinematic_bound
    assert feasibility.proven_infeasible is feasibility.proven_infeasible


def _pair(final_offset, heading=(1.0, 0.0, 0.0), duration=400.0, accel=0.8):
    """Two vehicles arriving with the same velocity, ``final_offset`` apart."""
    velocity = 20.0 * np.asarray(heading)
    return Scenario(
        start=[[[-4000.0, -3000.0, 0.0], [-4000.0, 3000.0, 0.0]]],
        start_velocity=[[[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]],
        final=[[[0.0, 0.0, 0.0], list(final_offset)]],
        final_velocity=[[velocity, velocity]],
        duration=[duration],
        min_speed=[10.0],
        max_speed=[40.0],
        max_accel=[accel],
        min_separation=[60.0],
        centre=[[0.0, 0.0, 0.0]],
        radius=[8000.0],
    )


def test_clearance_bound_closed_form_for_a_trail_formation():
    # UAV 2 arrives 150 m ahead of UAV 1 on the same line at 20 m/s: 7.5 s before
    # its end it is at UAV 1's end point, give or take s_max t^2 / 2 = 22.5 m.
    clearance = clearance_bound(_pair([150.0, 0.0, 0.0]))
    assert 22.5 - 1e-9 <= float(clearance.bound[0]) <= 22.5 + 1.0
    assert (int(clearance.first[0]), int(clearance.second[0])) == (0, 1)
    assert (int(clearance.first_end[0]), int(clearance.second_end[0])) == (1, 1)
    # Side by side 150 m apart, nothing gets closer than the offset itself.
    beside = clearance_bound(_pair([0.0, 150.0, 0.0]))
    assert float(beside.bound[0]) == pytest.approx(150.0, abs=1e-9)


def test_clearance_bound_finer_grid_only_tightens_it():
    scen = scenarios.generate(0, 32, "paper")
    coarse = clearance_bound(scen, num_times=97).bound
    fine = clearance_bound(scen, num_times=385).bound  # nested: every 4th point is coarse's
    assert np.all(fine <= coarse + 1e-9)
    assert np.max(coarse - fine) < 2.0


def test_clearance_bound_in_chunks_equals_one_call(monkeypatch):
    scen = scenarios.generate(0, 8, "paper")
    whole = clearance_bound(scen, num_times=17)
    monkeypatch.setattr(feasibility, "_CLEARANCE_CHUNK", 3)  # 3 + 3 + 2 (padded to 3)
    parts = clearance_bound(scen, num_times=17)
    # The same values, up to the last bit of a norm (XLA vectorises a batch of 3
    # differently from one of 8), and the same pair and ends.
    np.testing.assert_allclose(parts.bound, whole.bound, rtol=1e-15, atol=0)
    for field in ("first", "second", "first_end", "second_end"):
        np.testing.assert_array_equal(getattr(parts, field), getattr(whole, field))
    assert whole.bound.shape == (8,)


@pytest.mark.slow
def test_clearance_bound_is_above_the_separation_of_any_admissible_paths():
    # The bound holds for every path whose acceleration is at most s_max. Take the
    # initial-guess paths, measure their certified peak acceleration, and set s_max
    # to it: the true separation (>= verify's certified lower bound) is below the bound.
    scen = scenarios.generate(1, 32, "paper")
    ctrl = problem.control_points(problem.initial_guess(scen, "45deg"), scen)
    check = verify.verify(scen, ctrl)
    peak = np.asarray(scen.max_accel) * np.sqrt(1.0 - np.asarray(check.accel))
    bound = clearance_bound(scen.replace(max_accel=peak * (1 + 1e-9))).bound
    assert np.all(np.asarray(check.min_separation) <= bound + 1e-9)


@pytest.mark.slow
def test_kinematic_bound_closed_form_and_relaxation():
    # A U-turn in T = 40 s: the velocity changes by 40 m/s, so the mean acceleration
    # is 1 m/s^2 = 1.25 s_max and no path meets s_max = 0.8.
    u_turn = _pair([0.0, 150.0, 0.0], heading=(-1.0, 0.0, 0.0), duration=40.0)
    u_turn = u_turn.replace(start=np.array([[[0.0, 0.0, 0.0], [0.0, 150.0, 0.0]]]))
    assert kinematic_bound(u_turn)[0] >= 1.25 - 1e-9
    # A relaxation: below the sampled peak acceleration of paths that keep the speed
    # and airspace rows of the programme.
    scen = scenarios.generate(0, 16, "paper")
    ctrl = np.asarray(problem.control_points(problem.initial_guess(scen, "45deg"), scen))
    samples = np.linspace(0.0, 1.0, 33)
    duration = np.asarray(scen.duration)[:, None]
    accel = np.asarray(bezier.evaluate(bezier.derivative(ctrl, 2, duration), samples))
    speed = np.asarray(bezier.evaluate(bezier.derivative(ctrl, 1, duration), samples))
    admissible = np.all(np.linalg.norm(speed, axis=-1) <= 40.0, axis=(1, 2))
    assert admissible.sum() >= 4
    peak = np.max(np.linalg.norm(accel, axis=-1), axis=(1, 2)) / 0.8
    bound = kinematic_bound(scen)
    assert np.all(bound[admissible] <= peak[admissible] + 1e-7)
    assert np.all((bound > 0) & (bound < 1))  # the paper's budget is not what binds
