"""Tests of jaxbez.feasibility: the infeasibility proofs against closed forms and paths."""

import math

import numpy as np
import pytest

from jaxbez import analysis, bezier, feasibility, problem, scenarios, verify
from jaxbez.feasibility import clearance_bound, kinematic_bound
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig
from jaxbez.solver._driver import screen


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


def test_temporal_clearance_counts_only_the_same_instant():
    # The trail formation: UAV 2 ends 150 m ahead on UAV 1's line, so UAV 1's end point
    # is on UAV 2's path (spatial proof, 22.5 m), but at the end both are 150 m apart.
    trail = _pair([150.0, 0.0, 0.0])
    assert float(clearance_bound(trail).bound[0]) < 60.0
    temporal = clearance_bound(trail.replace(separation="temporal"))
    assert float(temporal.bound[0]) == pytest.approx(150.0, abs=1e-9)
    assert int(temporal.first_end[0]) == int(temporal.second_end[0])  # one end for both
    # Two vehicles that start 30 m apart side by side: no path separates them in time.
    close = Scenario(
        **{**trail.as_numpy(), "start": [[[-4000.0, 0.0, 0.0], [-4000.0, 30.0, 0.0]]]},
    ).replace(separation="temporal")
    assert float(clearance_bound(close).bound[0]) == pytest.approx(30.0, abs=1e-9)


def _two_of(scen, k, i, j, separation):
    """Scenario ``k``'s vehicles ``i`` and ``j`` alone."""
    fields = {n: np.asarray(getattr(scen, n))[k : k + 1] for n in scenarios.FIELDS}
    for name in ("start", "final", "start_velocity", "final_velocity"):
        fields[name] = fields[name][:, [i, j]]
    return Scenario(**fields, separation=separation)


def test_temporal_clearance_is_above_the_spatial_one_and_a_fleet_is_its_pairs():
    scen = scenarios.generate(0, 16, "swarm", num_vehicles=12)  # 66 pairs: the looped grid
    spatial = clearance_bound(scen).bound
    temporal = clearance_bound(scen.replace(separation="temporal")).bound
    assert np.all(temporal >= spatial - 1e-9)
    # A fleet's bound is its pairs' smallest, each pair on its own (the unrolled grid).
    for kind, fleet in (("spatial", spatial), ("temporal", temporal)):
        for k in range(2):
            pairs = [
                clearance_bound(_two_of(scen, k, i, j, kind)).bound[0]
                for i in range(12)
                for j in range(i + 1, 12)
            ]
            assert fleet[k] == pytest.approx(min(pairs), abs=1e-9)


@pytest.mark.slow
def test_temporal_clearance_is_above_the_closest_approach_of_admissible_paths():
    # As for the spatial bound: s_max set to the guesses' certified peak acceleration.
    scen = scenarios.generate(1, 32, "paper", separation="temporal")
    ctrl = problem.control_points(problem.initial_guess(scen, "45deg"), scen)
    check = verify.verify(scen, ctrl)
    peak = np.asarray(scen.max_accel) * np.sqrt(1.0 - np.asarray(check.accel))
    bound = clearance_bound(scen.replace(max_accel=peak * (1 + 1e-9))).bound
    assert np.all(np.asarray(check.min_separation) <= bound + 1e-9)


def test_end_climb_margin_proves_a_steep_boundary_velocity_infeasible():
    base = scenarios.generate(0, 3, "paper")
    assert np.all(np.isinf(feasibility.end_climb_margin(base)))  # no climb limit
    velocity = np.array(base.start_velocity)
    heading = velocity[1, 0, :2] / np.linalg.norm(velocity[1, 0, :2])
    velocity[1, 0] = [*(np.sqrt(20.0**2 - 5.0**2) * heading), 5.0]  # climbs at 5 m/s of 20
    steep = base.replace(start_velocity=velocity)
    angle = np.arctan2(5.0, np.linalg.norm(velocity[1, 0, :2]))
    for limit, infeasible in ((angle * 1.001, False), (angle * 0.999, True)):
        limited = steep.replace(max_climb_angle=np.array([0.1, limit, np.nan]))
        margin = feasibility.end_climb_margin(limited)
        np.testing.assert_allclose(margin[:2], [0.1, limit - angle], atol=1e-12)
        assert np.isinf(margin[2])
        assert (margin[1] < 0) == infeasible
    # Any path of that scenario has the boundary velocity, so the proof is sound: the
    # verifier rejects the initial guess for the same reason.
    limited = steep.replace(max_climb_angle=np.array([0.1, 0.999 * angle, np.nan]))
    ctrl = problem.control_points(problem.initial_guess(limited), limited)
    assert float(verify.verify(limited, ctrl).climb[1]) < 0


def test_zone_end_margin_is_the_signed_distance_of_the_ends_from_the_zones():
    base = scenarios.generate(0, 1, "paper")
    start = np.asarray(base.start)[0, 0]
    assert np.isinf(feasibility.zone_end_margin(base))[0]

    def with_zone(centre, radius, floor=np.nan, ceiling=np.nan):
        return base.replace(
            zone_centre=np.array([[centre, [0.0, 0.0, 0.0]]]),
            zone_radius=np.array([[radius, np.nan]]),
            zone_floor=np.array([[floor, np.nan]]),
            zone_ceiling=np.array([[ceiling, np.nan]]),
        )

    sphere = with_zone(start + np.array([100.0, 0.0, 0.0]), 150.0)  # the start is 50 m inside
    np.testing.assert_allclose(feasibility.zone_end_margin(sphere), [-50.0], atol=1e-9)
    outside = with_zone(start + np.array([200.0, 0.0, 0.0]), 150.0)
    assert 0.0 < feasibility.zone_end_margin(outside)[0] <= 50.0 + 1e-9  # or a nearer end
    tower = with_zone(start + np.array([100.0, 0.0, 0.0]), 150.0, -np.inf, np.inf)
    assert feasibility.zone_end_margin(tower)[0] == pytest.approx(-50.0)
    above = with_zone(
        start + np.array([100.0, 0.0, 0.0]), 150.0, start[2] + 30.0, np.inf
    )  # under its floor
    assert 0.0 < feasibility.zone_end_margin(above)[0] <= 30.0 + 1e-9


def _bernstein_points(ctrl, s):
    """Points of Bézier curves ``(..., n+1, 3)`` at ``s``, by the binomial formula (an
    independent evaluation)."""
    n = ctrl.shape[-2] - 1
    basis = np.stack([math.comb(n, i) * s**i * (1 - s) ** (n - i) for i in range(n + 1)], -1)
    return np.einsum("si,...id->...sd", basis, ctrl)


def _depth_inside_zones(points, scenario):
    """``(..., Z)`` the deepest a sampled path goes into each zone (> 0: inside)."""
    centre, radius = np.asarray(scenario.zone_centre)[0], np.asarray(scenario.zone_radius)[0]
    floor, ceiling = np.asarray(scenario.zone_floor)[0], np.asarray(scenario.zone_ceiling)[0]
    depths = []
    for c, r, lo, hi in zip(centre, radius, floor, ceiling, strict=True):
        gap = points - c
        if np.isnan(r):
            depths.append(np.full(points.shape[:-2], -np.inf))
        elif np.isnan(lo) and np.isnan(hi):
            depths.append((r - np.linalg.norm(gap, axis=-1)).max(-1))
        else:
            beside = r - np.linalg.norm(gap[..., :2], axis=-1)
            depth = np.minimum(beside, np.minimum(points[..., 2] - lo, hi - points[..., 2]))
            depths.append(depth.max(-1))
    return np.stack(depths, -1)


def test_zone_cut_margin_is_a_proof_every_admissible_path_enters_a_zone():
    """On a zones-preset scenario the proof holds for: 2000 random paths whose free points
    meet the acceleration bound at both ends (the only condition the proof uses) all
    enter a zone (dense samples, an independent evaluation). Scenarios without zones
    have no proof, and the solver screens a proven one."""
    zoned = scenarios.generate(0, 64, "zones")
    margin = feasibility.zone_cut_margin(zoned)
    proven = np.flatnonzero(margin < 0)
    has_zones = ~np.isnan(np.asarray(zoned.zone_radius)).all(-1)
    assert len(proven) >= 1 and np.all(np.isfinite(margin[has_zones]))
    assert np.all(np.isposinf(margin[~has_zones]))  # padding only: no proof
    assert np.all(np.isinf(feasibility.zone_cut_margin(scenarios.generate(0, 4, "paper"))))
    one = zoned[proven[:1]]
    fixed = np.asarray(scenarios.fixed_control_points(one))[0]  # (m, 4, 3)
    n, duration, accel = one.degree, float(one.duration[0]), float(one.max_accel[0])
    rho = accel * duration**2 / (n * (n - 1))
    rng = np.random.default_rng(3)
    draws = 2000
    directions = rng.normal(size=(draws, fixed.shape[0], 2, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    offsets = directions * rho * rng.uniform(size=(draws, fixed.shape[0], 2, 1)) ** (1 / 3)
    second = 2 * fixed[:, 1] - fixed[:, 0] + offsets[..., 0, :]
    third = 2 * fixed[:, 2] - fixed[:, 3] + offsets[..., 1, :]
    ctrl = np.stack(
        [*np.broadcast_arrays(fixed[:, 0], fixed[:, 1], second, third, fixed[:, 2], fixed[:, 3])],
        axis=-2,
    )  # (draws, m, 6, 3)
    # The end accelerations are within the bound, as the proof assumes ...
    for a, b, c in ((0, 1, 2), (5, 4, 3)):
        end = n * (n - 1) / duration**2 * (ctrl[..., c, :] - 2 * ctrl[..., b, :] + ctrl[..., a, :])
        assert np.all(np.linalg.norm(end, axis=-1) <= accel * (1 + 1e-12))
    # ... and every one of these paths enters some zone.
    points = _bernstein_points(ctrl, np.linspace(0.0, 1.0, 2001))  # (draws, m, S, 3)
    entered = (_depth_inside_zones(points, one) > 0).any(axis=(-2, -1))
    assert entered.all()
    # The screen (proven scenarios are not attempted) and the failure cause.
    assert screen(zoned, SolverConfig())[proven].all()
    assert analysis.ends_infeasible(zoned)[proven].all()
