"""The closed-loop flight: on the plan in calm air, the response to a step in wind that
the gains predict, derivatives through the simulator, and the batched `fly`."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxbez
from jaxbez import dynamics, scenarios
from jaxbez.dynamics import AEROSONDE, Autopilot


def s_turn(duration=200.0, speed=25.0):
    """A degree-5 path along x at about ``speed`` with a lateral and vertical S."""
    x = np.linspace(0.0, duration * speed, 6)
    y = np.array([0.0, 0.0, 300.0, -300.0, 0.0, 0.0])
    z = np.array([0.0, 0.0, 20.0, -20.0, 0.0, 0.0])
    return np.stack([x, y, z], -1)


def level_drag(airspeed):
    """D / m (N/kg) of the Aerosonde in level flight, written out."""
    q = 0.5 * AEROSONDE.air_density * airspeed**2
    lift_coefficient = AEROSONDE.mass * 9.80665 / (q * AEROSONDE.wing_area)
    polar = AEROSONDE.zero_lift_drag + AEROSONDE.induced_drag_factor * lift_coefficient**2
    return q * AEROSONDE.wing_area * polar / AEROSONDE.mass


def straight(duration, speed):
    return np.stack([np.linspace(0.0, duration * speed, 6), np.zeros(6), np.zeros(6)], -1)


def test_in_calm_air_from_the_plan_the_flight_is_the_plan():
    # The inversion is exact and the closed loop is then linear with the plan as a
    # solution: what remains is the integrator's round-off on a 5 km path.
    ctrl = s_turn()
    times = jnp.linspace(0.0, 200.0, 201)
    flown, planned, saturated = dynamics.fly_path(ctrl, 200.0, times, step=0.5)
    assert float(jnp.max(jnp.linalg.norm(flown - planned, axis=-1))) < 1e-6
    assert float(saturated) == 0.0
    # From an initial error the loop converges back as its gains say (critically damped
    # at sqrt(k_p) = 0.2 rad/s: well inside 1 m after 100 s from a 30 m offset).
    error = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    flown, planned, _ = dynamics.fly_path(ctrl, 200.0, times, step=0.5, start_error=error)
    deviation = np.linalg.norm(np.asarray(flown - planned), axis=-1)
    assert deviation[0] == pytest.approx(30.0) and deviation[100:].max() < 1.0


def test_a_step_in_headwind_gives_the_second_order_response_of_the_gains():
    """A 2 m/s headwind step that the autopilot does not know adds the drag of the
    extra airspeed: a constant disturbance d, and the along-track lag obeys
    e'' + k_d e' + k_p e = d (here critically damped: e = d/k_p (1 - (1 + w t) e^-wt))."""
    duration, speed, step, onset = 120.0, 25.0, 0.05, 20.0
    autopilot = Autopilot(position_gain=0.09, velocity_gain=0.6)  # w = 0.3 rad/s, zeta = 1
    times = jnp.linspace(0.0, duration, 601)
    gust_times = np.arange(int(duration / step) + 2) * step
    gusts = np.zeros((gust_times.size, 3))
    gusts[gust_times >= onset, 0] = -2.0  # against the direction of flight
    flown, planned, _ = dynamics.fly_path(
        straight(duration, speed), duration, times, gusts=gusts, step=step, autopilot=autopilot
    )
    lag = np.asarray(planned[:, 0] - flown[:, 0])
    d = level_drag(speed + 2.0) - level_drag(speed)
    w = np.sqrt(0.09)
    t = np.asarray(times) - onset
    predicted = np.where(t > 0, d / 0.09 * (1 - (1 + w * t) * np.exp(-w * np.maximum(t, 0))), 0.0)
    assert d / 0.09 > 1.0  # a lag of metres: the test can tell
    np.testing.assert_allclose(lag, predicted, atol=0.02 * d / 0.09)
    assert np.abs(np.asarray(flown[:, 1:])).max() < 1e-6  # no lateral or vertical motion


def test_derivatives_through_the_flight_match_finite_differences():
    ctrl, duration = s_turn(40.0), 40.0
    times = jnp.linspace(0.0, duration, 41)
    gusts = 1.5 * jax.random.normal(jax.random.key(3), (int(duration / 0.1) + 2, 3))

    def spread(gain, wind_y):
        autopilot = Autopilot(position_gain=gain, velocity_gain=0.4)
        flown, planned, _ = dynamics.fly_path(
            ctrl,
            duration,
            times,
            wind=jnp.array([0.0, wind_y, 0.0]),
            gusts=gusts,
            step=0.1,
            autopilot=autopilot,
        )
        return jnp.mean(jnp.sum((flown - planned) ** 2, axis=-1))

    value, (d_gain, d_wind) = jax.value_and_grad(spread, argnums=(0, 1))(0.04, 3.0)
    spread = jax.jit(spread)  # one compilation for the four differences
    assert float(value) > 0.1  # the gusts move the vehicle off the plan
    h = 1e-5
    fd_gain = (spread(0.04 + h, 3.0) - spread(0.04 - h, 3.0)) / (2 * h)
    fd_wind = (spread(0.04, 3.0 + 1e-4) - spread(0.04, 3.0 - 1e-4)) / 2e-4
    np.testing.assert_allclose(d_gain, fd_gain, rtol=1e-5)
    np.testing.assert_allclose(d_wind, fd_wind, rtol=1e-5, atol=1e-9)
    assert float(d_gain) < 0  # a stiffer loop tracks the gusts more closely


@pytest.mark.slow
def test_fly_batches_every_vehicle_and_draw_as_fly_path_does():
    scen = scenarios.generate(0, 4, "paper")
    solution = jaxbez.solve(scen)
    flight = dynamics.fly(
        scen,
        solution,
        wind=[0.0, 4.0, 0.0],
        turbulence="light",
        draws=2,
        step=0.2,
        samples=51,
        keep_positions=True,
    )
    assert flight.positions.shape == (4, 3, 2, 51, 3)
    assert flight.max_deviation.shape == (4, 3, 2) and flight.kept.shape == (4, 2)
    # One flight again through fly_path, with the same gusts (the draw's key).
    keys = jax.random.split(jax.random.key(0), 4 * 3 * 2).reshape(4, 3, 2)
    times, gusts = dynamics.turbulence(
        keys[1, 2, 1],
        duration=float(scen.duration.max()),
        step=0.2,
        airspeed=float(np.mean((scen.min_speed + scen.max_speed) / 2)),
        intensity="light",
    )
    del times
    alone, planned, _ = dynamics.fly_path(
        solution.ctrl[1, 2],
        float(scen.duration[1]),
        flight.times[1],
        wind=[0.0, 4.0, 0.0],
        gusts=gusts,
        step=0.2,
    )
    np.testing.assert_allclose(flight.positions[1, 2, 1], alone, rtol=1e-9, atol=1e-6)
    deviation = np.linalg.norm(np.asarray(alone - planned), axis=-1)
    np.testing.assert_allclose(flight.max_deviation[1, 2, 1], deviation.max(), rtol=1e-9)
    # The separation bound: the plan's certified separation less the worst pair's deviations.
    i, j = jaxbez.distance.pair_indices(3)
    worst = (flight.max_deviation[:, i] + flight.max_deviation[:, j]).max(1)
    np.testing.assert_allclose(
        flight.separation_bound, np.asarray(solution.achieved_separation)[:, None] - worst
    )
    np.testing.assert_array_equal(
        flight.kept, flight.separation_bound >= np.asarray(scen.min_separation)[:, None]
    )
    assert np.all(np.isnan(flight.kept_share[~np.asarray(solution.success)]))
    # The flown table: one row per flight and output time, its deviation the distance.
    frame = dynamics.flight_frame(scen, solution, flight)
    assert tuple(frame.columns) == dynamics.FLIGHT_COLUMNS and len(frame) == 4 * 3 * 2 * 51
    worst = frame.groupby(["scenario", "vehicle", "draw"]).deviation.max().to_numpy()
    np.testing.assert_allclose(worst, flight.max_deviation.ravel(), rtol=1e-9)
    rows = frame[(frame.scenario == 1) & (frame.vehicle == 2) & (frame.draw == 1)]
    np.testing.assert_allclose(rows[["x", "y", "z"]].to_numpy(), alone, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(
        rows[["planned_x", "planned_y", "planned_z"]].to_numpy(), planned, atol=1e-6
    )
    # Reproducible from the seed; calm air flies the plan.
    again = dynamics.fly(
        scen, solution, wind=[0.0, 4.0, 0.0], turbulence="light", draws=2, step=0.2, samples=51
    )
    np.testing.assert_array_equal(again.max_deviation, flight.max_deviation)
    calm = dynamics.fly(scen, solution, turbulence=None, draws=2, step=0.2, samples=51)
    assert np.nanmax(calm.max_deviation) < 1e-5


def test_bad_inputs_name_the_argument():
    scen = scenarios.generate(0, 2, "paper")
    with pytest.raises(TypeError, match="solution must be a jaxbez Solution"):
        dynamics.fly(scen, np.zeros((2, 3, 6, 3)))
    with pytest.raises(ValueError, match="position_gain must be finite and > 0"):
        Autopilot(position_gain=-1.0)
    with pytest.raises(ValueError, match="min_specific_thrust must be finite and <"):
        Autopilot(min_specific_thrust=20.0)
    with pytest.raises(ValueError, match="duration and step must be finite"):
        dynamics.fly_path(s_turn(), 200.0, jnp.zeros(2), step=0.0)
