"""Tests of jaxbez.verify: tight, certified acceptance and rejection of paths."""

import jax.numpy as jnp
import numpy as np
import pytest
from cases import PAPER_LIMITS

from jaxbez import bezier, scenarios
from jaxbez.scenarios import Scenario
from jaxbez.verify import MARGINS, Verification, verify

DURATION, DEGREE = 400.0, 5


def along_x(x_points, offset_y=0.0):
    """A degree-5 path on the line y = offset_y, z = 0, with the given x control points."""
    ctrl = np.zeros((DEGREE + 1, 3))
    ctrl[:, 0], ctrl[:, 1] = x_points, offset_y
    return ctrl


# Interior x control points P2, P3 (P1, P4 give 20 m/s at the ends) whose speed has a strict
# interior minimum / maximum that 32 equally spaced samples miss by 0.3 % / 0.2 % (found by
# a grid search; the test checks it).
SLOW_MIDDLE, FAST_MIDDLE = (1700.0, 6313.0), (4483.0, 3529.0)


def pair_and_scenario(middle=(2700.0, 5600.0), **limits):
    """Two parallel, 100 m apart paths along x whose speed varies."""
    x = np.array([0.0, 1600.0, *middle, 6400.0, 8000.0])
    ctrl = np.stack([along_x(x), along_x(x, 100.0)])[None]  # (1, 2, 6, 3)
    fields = dict(
        start=ctrl[:, :, 0],
        final=ctrl[:, :, -1],
        start_velocity=np.tile([20.0, 0.0, 0.0], (1, 2, 1)),
        final_velocity=np.tile([20.0, 0.0, 0.0], (1, 2, 1)),
        duration=[DURATION],
        min_speed=[10.0],
        max_speed=[40.0],
        max_accel=[0.8],
        min_separation=[60.0],
        centre=[[4000.0, 0.0, 0.0]],
        radius=[4500.0],
    )
    fields.update({name: [value] for name, value in limits.items()})
    return Scenario(**fields), jnp.asarray(ctrl)


def dense_extremes(ctrl, samples=200_001):
    """Brute-force extremes of speed and acceleration (independent of the bounds)."""
    s = jnp.linspace(0.0, 1.0, samples)
    speed = jnp.linalg.norm(bezier.evaluate(bezier.derivative(ctrl, 1, DURATION), s), axis=-1)
    accel = jnp.linalg.norm(bezier.evaluate(bezier.derivative(ctrl, 2, DURATION), s), axis=-1)
    return float(speed.min()), float(speed.max()), float(accel.max()), s, speed, accel


def test_feasible_paths_pass_with_the_expected_margins():
    scen, ctrl = pair_and_scenario()
    result = verify(scen, ctrl, bound_depth=8)
    assert isinstance(result, Verification)
    assert bool(result.passed[0])
    lo, hi, acc, *_ = dense_extremes(ctrl[0, 0])
    np.testing.assert_allclose(result.speed_min[0], lo**2 / 100.0 - 1.0, rtol=1e-3)
    np.testing.assert_allclose(result.speed_max[0], 1.0 - hi**2 / 1600.0, rtol=1e-3)
    np.testing.assert_allclose(result.accel[0], 1.0 - acc**2 / 0.64, rtol=1e-3, atol=1e-4)
    np.testing.assert_allclose(result.min_separation[0], 100.0, atol=1e-3)
    np.testing.assert_allclose(result.separation[0], 100.0 / 60.0 - 1.0, atol=1e-4)
    assert float(result.boundary_error[0]) < 1e-9
    index, margin = result.worst()
    assert MARGINS[int(index[0])] in MARGINS and float(margin[0]) > 0


@pytest.mark.slow
@pytest.mark.parametrize("constraint", ["speed_min", "speed_max", "accel"])
def test_a_small_violation_is_rejected_even_between_sample_points(constraint):
    middle = SLOW_MIDDLE if constraint == "speed_min" else FAST_MIDDLE
    _, ctrl = pair_and_scenario(middle)
    lo, hi, acc, s, speed, _ = dense_extremes(ctrl[0, 0])
    coarse = speed[np.round(np.linspace(0.0, 1.0, 32) * (len(s) - 1)).astype(int)]
    if constraint == "speed_min":
        limits = dict(min_speed=lo * (1 + 1e-4))
        assert float(coarse.min()) >= lo * (1 + 1e-4)  # invisible to 32 samples
    elif constraint == "speed_max":
        limits = dict(max_speed=hi * (1 - 1e-4))
        assert float(coarse.max()) <= hi * (1 - 1e-4)  # invisible to 32 samples
    else:  # the acceleration peaks at an end here; the bound must still be tight
        limits = dict(max_accel=acc * (1 - 1e-4))
    scen, ctrl = pair_and_scenario(middle, **limits)
    result = verify(scen, ctrl)
    assert not bool(result.passed[0])
    assert float(getattr(result, constraint)[0]) < 0
    # ... and the same limits loosened by 1 % pass (the bounds are tight at depth 8).
    loose = {
        name: value * (0.99 if name == "min_speed" else 1.01) for name, value in limits.items()
    }
    scen, ctrl = pair_and_scenario(middle, **loose)
    assert bool(verify(scen, ctrl, bound_depth=8).passed[0])


def test_separation_airspace_and_boundary_violations_are_rejected():
    scen, ctrl = pair_and_scenario(min_separation=100.01)  # the paths are 100 m apart
    result = verify(scen, ctrl, distance_tol=1e-6)
    assert not bool(result.passed[0]) and float(result.separation[0]) < 0
    scen, ctrl = pair_and_scenario(min_separation=99.99)
    assert bool(verify(scen, ctrl, distance_tol=1e-6).passed[0])
    # Airspace: a free control point pushed just outside the sphere.
    scen, ctrl = pair_and_scenario()
    outside = ctrl.at[0, 0, 2, 1].set(np.sqrt(4500.0**2 - 1300.0**2) + 0.01)
    result = verify(scen, outside)
    assert not bool(result.passed[0]) and float(result.airspace[0]) < 0
    # Boundary: the start moved by 1 mm.
    moved = ctrl.at[0, 1, 0, 2].add(1e-3)
    result = verify(scen, moved)
    assert not bool(result.passed[0])
    np.testing.assert_allclose(result.boundary_error[0], 1e-3, rtol=1e-6)


def test_non_finite_paths_fail_and_shapes_are_checked():
    scen, ctrl = pair_and_scenario()
    result = verify(scen, ctrl.at[0, 0, 3, 0].set(np.nan))
    assert not bool(result.passed[0])
    with pytest.raises(ValueError, match="shape"):
        verify(scen, ctrl[:, :1])
    with pytest.raises(TypeError, match="Scenario"):
        verify(ctrl, ctrl)


@pytest.mark.slow
def test_verify_accepts_every_solver_success_on_the_paper_preset():
    from jaxbez import solve

    scen = scenarios.generate(0, 64, "paper")  # the shape test_solver compiles too
    solution = solve(scen)
    result = verify(scen, solution.ctrl)
    # Every success of the solver's own certified check passes the independent one.
    assert np.all(np.asarray(result.passed)[np.asarray(solution.success)])
    assert np.asarray(solution.success).sum() >= 40


def _crossing_lines(b_start_y):
    """Straight uniform paths at 20 m/s: ``a`` along x through the origin at s = 1/2,
    ``b`` along y from ``(0, b_start_y)``: their paths cross at the origin."""
    s = np.linspace(0.0, 1.0, DEGREE + 1)[:, None]
    a = np.concatenate([-4000.0 + 8000.0 * s, 0 * s, 0 * s], -1)
    b = np.concatenate([0 * s, b_start_y + 8000.0 * s, 0 * s], -1)
    ctrl = np.stack([a, b])[None]
    fields = dict(
        start=ctrl[:, :, 0],
        final=ctrl[:, :, -1],
        start_velocity=[[[20.0, 0.0, 0.0], [0.0, 20.0, 0.0]]],
        final_velocity=[[[20.0, 0.0, 0.0], [0.0, 20.0, 0.0]]],
        duration=[DURATION],
        **PAPER_LIMITS,
    )
    return Scenario(**fields), jnp.asarray(ctrl)


def test_temporal_separation_passes_paths_that_cross_at_different_times():
    # b reaches the origin at s = 1/4, a at s = 1/2: the closest approach at one instant
    # is at s = 3/8, sqrt(2) km apart; the paths themselves meet.
    spatial, ctrl = _crossing_lines(-2000.0)
    temporal = spatial.replace(separation="temporal")
    check = verify(temporal, ctrl)
    assert bool(check.passed[0])
    assert float(check.min_separation[0]) <= np.sqrt(2.0) * 1000.0
    assert float(check.min_separation[0]) == pytest.approx(np.sqrt(2.0) * 1000.0, abs=1e-3)
    assert float(check.separation[0]) == pytest.approx(np.sqrt(2.0) * 1000.0 / 60.0 - 1.0)
    paths = verify(spatial, ctrl)
    assert not bool(paths.passed[0])
    assert float(paths.min_separation[0]) <= 1e-3


def test_temporal_separation_rejects_a_pass_closer_than_e_min_at_one_instant():
    # b starts 59.9 m further back than a collision course: at the instant of closest
    # approach the vehicles are 59.9 / sqrt(2) = 42.4 m apart.
    scen, ctrl = _crossing_lines(-4000.0 - 59.9)
    check = verify(scen.replace(separation="temporal"), ctrl)
    assert not bool(check.passed[0])
    assert float(check.min_separation[0]) <= 59.9 / np.sqrt(2.0)
    assert float(check.min_separation[0]) == pytest.approx(59.9 / np.sqrt(2.0), abs=1e-3)
    with pytest.raises(ValueError, match="temporal_depth"):
        verify(scen.replace(separation="temporal"), ctrl, temporal_depth=21)


def test_airframe_limits_are_verified_against_dense_flight_quantities():
    # A path that climbs 5.7 degrees, then levels off and turns: its margins against
    # the limits read off dense samples of the flight quantities.
    scen, ctrl = pair_and_scenario()
    assert np.isinf(verify(scen, ctrl).climb[0])  # no limits: +inf, and nothing changes
    climbing = ctrl.at[..., 2, 2].set(150.0).at[..., 3, 2].set(150.0)
    s = jnp.linspace(0.0, 1.0, 200_001)
    velocity = bezier.evaluate(bezier.derivative(climbing[0], 1, DURATION), s)  # (2, K, 3)
    angle = float(
        jnp.max(jnp.arctan2(jnp.abs(velocity[..., 2]), jnp.linalg.norm(velocity[..., :2], axis=-1)))
    )
    for factor, passes in ((1.002, True), (0.998, False)):
        limited, _ = pair_and_scenario(max_climb_angle=factor * angle)
        result = verify(limited, climbing, bound_depth=10)
        assert bool(result.passed[0]) == passes, factor
        assert np.isinf(result.turn_rate[0]) and np.isinf(result.load_factor[0])
        assert (float(result.climb[0]) >= 0) == passes
    # NaN: no limit in that scenario.
    none, _ = pair_and_scenario(max_climb_angle=np.nan)
    result = verify(none, climbing)
    assert np.isinf(result.climb[0]) and bool(result.passed[0])
    # The load factor of a path that accelerates: exact at depth 10.
    limited, _ = pair_and_scenario(max_load_factor=1.5)
    result = verify(limited, ctrl, bound_depth=10)
    accel = bezier.evaluate(bezier.derivative(ctrl[0], 2, DURATION), s) + jnp.array([0, 0, 9.80665])
    load = float(jnp.max(jnp.linalg.norm(accel, axis=-1))) / 9.80665
    np.testing.assert_allclose(result.load_factor[0], 1.0 - (load / 1.5) ** 2, atol=1e-6)


def _with_zone(scen, centre, radius, floor=np.nan, ceiling=np.nan):
    return scen.replace(
        zone_centre=np.array([[centre, [0.0, 0.0, 0.0]]]),
        zone_radius=np.array([[radius, np.nan]]),
        zone_floor=np.array([[floor, np.nan]]),
        zone_ceiling=np.array([[ceiling, np.nan]]),
    )


def test_zones_are_verified_against_the_exact_distance_to_a_straight_path():
    # The lower path runs along y = 0, z = 0 from x = 0 to 8000 m, x(s) monotone: a zone
    # centred at (4000, -d, 0) is exactly d from the path's line, reached at x = 4000.
    scen, ctrl = pair_and_scenario()
    assert np.isinf(verify(scen, ctrl).zones[0])
    for d, radius, passes in ((300.0, 299.0, True), (300.0, 301.0, False)):
        zoned = _with_zone(scen, [4000.0, -d, 0.0], radius)
        result = verify(zoned, ctrl, bound_depth=10)
        assert bool(result.passed[0]) == passes
        np.testing.assert_allclose(result.zones[0], d / radius - 1.0, atol=1e-5)
    # A tower there is as close (horizontally); a cylinder under the path is passed over,
    # one above it passed under; one that spans the path's height is not.
    for floor, ceiling, passes in (
        (-np.inf, np.inf, False),
        (-500.0, -10.0, True),
        (10.0, 500.0, True),
        (-10.0, 10.0, False),
    ):
        zoned = _with_zone(scen, [4000.0, -250.0, 0.0], 300.0, floor, ceiling)
        result = verify(zoned, ctrl, bound_depth=8)
        assert bool(result.passed[0]) == passes, (floor, ceiling)
    np.testing.assert_allclose(
        verify(_with_zone(scen, [4000.0, -250.0, 0.0], 300.0, -500.0, -10.0), ctrl).zones[0],
        10.0 / 300.0,
        atol=1e-9,
    )  # 10 m over the cylinder's ceiling
