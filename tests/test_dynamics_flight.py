"""The closed-loop flight: on the plan in calm air, the response to a step in wind that
the gains predict, derivatives through the simulator, and the batched `fly`."""

import dataclasses

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxbez
from jaxbez import dynamics, scenarios
from jaxbez.dynamics import AEROSONDE, Autopilot, _autopilot, _closed_loop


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


def test_a_third_order_solver_flies_within_millimetres_of_tsit5():
    # Bosh3 at 0.2 s against Tsit5 at 0.025 s (whose own error is far below a
    # micrometre), on a 5 km S-turn in a crosswind from a 30 m, 2 m/s start error that
    # the autopilot takes out without saturating: the error of a third-order method,
    # there and millimetres.
    times = jnp.linspace(0.0, 200.0, 201)
    options = dict(wind=[0.0, 3.0, 0.0], start_error=np.array([0.0, 30.0, 0.0, 0.0, 2.0, 0.0]))
    fine, planned, saturated = dynamics.fly_path(s_turn(), 200.0, times, step=0.025, **options)
    fast, _, _ = dynamics.fly_path(
        s_turn(), 200.0, times, step=0.2, solver=diffrax.Bosh3(), **options
    )
    error = float(jnp.max(jnp.linalg.norm(fast - fine, axis=-1)))
    assert float(saturated) == 0.0 and float(jnp.max(jnp.abs(fine - planned))) > 1.0
    assert 1e-7 < error < 5e-3


def test_flights_of_different_durations_share_one_clock_as_if_flown_alone():
    # Two plans of 200 s and 150 s in one batch: one normalised clock, each flight's
    # own time and gusts (read by a gather); alone, each has its duration for the batch
    # (the gusts read by one index). The same flights to round-off.
    durations = np.array([200.0, 150.0])
    ctrl = jnp.asarray(np.stack([s_turn(T) for T in durations]))
    gusts = 1.5 * jax.random.normal(jax.random.key(5), (2, 402, 3))
    wind = jnp.array([[0.0, 3.0, 0.0], [2.0, 0.0, 0.0]])
    fractions = jnp.linspace(0.0, 1.0, 51)
    common = (fractions, 0.5, 400, Autopilot(), AEROSONDE, diffrax.Tsit5())
    together, planned = _closed_loop._fly_batch_compiled(
        ctrl, jnp.asarray(durations), wind, gusts, jnp.zeros((2, 6)), *common
    )
    for k, duration in enumerate(durations):
        alone, alone_planned = _closed_loop._fly_batch_compiled(
            ctrl[k : k + 1],
            jnp.asarray(duration),
            wind[k : k + 1],
            gusts[k : k + 1],
            jnp.zeros((1, 6)),
            *common,
        )
        np.testing.assert_allclose(together.position[k], alone.position[0], rtol=0, atol=1e-8)
        np.testing.assert_allclose(planned[k], alone_planned[0], rtol=0, atol=1e-8)
    assert float(jnp.max(jnp.abs(together.position - planned))) > 1.0  # the gusts act


def free_flight(load, bank, duration=60.0, step=0.05):
    """The point mass with thrust equal to drag (no work but the lift's and gravity's)
    under a constant load factor and bank, in still air, through the simulator's own
    integrator."""
    times = jnp.linspace(0.0, duration, 121)

    def commands(s, t, p, v, lane):
        thrust = _autopilot._drag(jnp.sqrt(v @ v), load, AEROSONDE)
        return thrust, load, (jnp.cos(bank), jnp.sin(bank))

    y0 = jnp.array([0.0, 0.0, 100.0, 25.0, 0.0, 5.0])
    ys = _closed_loop._integrate(
        commands,
        lambda t, v, lane: jnp.zeros(3),
        y0[None],
        {"duration": jnp.full(1, duration)},
        times / duration,
        round(duration / step),
        AEROSONDE,
        diffrax.Tsit5(),
    )[0]
    return np.asarray(times), np.asarray(ys), y0


def test_free_flight_conserves_energy_and_falls_as_a_projectile():
    # The lift is normal to the velocity and thrust cancels drag: a banked glider
    # that pulls less than its weight keeps its total energy v^2 / 2 + g z while it
    # spirals down and speeds up (away from the vertical, where the bank is undefined).
    _, ys, _ = free_flight(load=1.2, bank=np.radians(45.0))
    energy = 0.5 * np.sum(ys[:, 3:] ** 2, -1) + AEROSONDE.gravity * ys[:, 2]
    assert np.ptp(ys[:, 2]) > 1000.0 and np.ptp(ys[:, 3]) > 100.0  # it dives and turns
    np.testing.assert_allclose(energy, energy[0], rtol=1e-9)
    # Without lift it is a projectile: the horizontal momentum is kept and the vertical
    # one falls at g (a polynomial of degree 2: Tsit5 is exact but for round-off).
    t, ys, y0 = free_flight(load=0.0, bank=0.0)
    g = AEROSONDE.gravity
    np.testing.assert_allclose(ys[:, 3:5], np.broadcast_to(y0[3:5], (t.size, 2)), atol=1e-9)
    np.testing.assert_allclose(ys[:, 5], y0[5] - g * t, atol=1e-9)
    np.testing.assert_allclose(ys[:, 2], y0[2] + y0[5] * t - 0.5 * g * t**2, atol=1e-7)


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
    # Two vehicles 80 m apart on parallel S-turns, each through its own gusts: the mean
    # squared tracking error of the first and the two flown paths' smallest distance,
    # smoothed (a soft minimum over the sampled pairs, 1 m wide), against a gain and the
    # wind.
    duration = 40.0
    ctrl = np.stack([s_turn(duration), s_turn(duration) + np.array([0.0, 80.0, 0.0])])
    times = jnp.linspace(0.0, duration, 41)
    gusts = 1.5 * jax.random.normal(jax.random.key(3), (2, int(duration / 0.1) + 2, 3))

    def flown_quantities(gain, wind_y):
        autopilot = Autopilot(position_gain=gain, velocity_gain=0.4)

        def one(path, gust):
            return dynamics.fly_path(
                path,
                duration,
                times,
                wind=jnp.array([0.0, wind_y, 0.0]),
                gusts=gust,
                step=0.1,
                autopilot=autopilot,
            )[:2]

        flown, planned = jax.vmap(one)(jnp.asarray(ctrl), gusts)
        spread = jnp.mean(jnp.sum((flown[0] - planned[0]) ** 2, axis=-1))
        gaps = jnp.linalg.norm(flown[0][:, None] - flown[1][None], axis=-1)
        smallest = -jax.scipy.special.logsumexp(-gaps)  # soft minimum, 1 m wide
        return jnp.stack([spread, smallest])

    value = flown_quantities(0.04, 3.0)
    d_gain, d_wind = jax.jacrev(flown_quantities, argnums=(0, 1))(0.04, 3.0)
    flown_quantities = jax.jit(flown_quantities)  # one compilation for the differences
    assert float(value[0]) > 0.1  # the gusts move the vehicle off the plan
    assert 60.0 < float(value[1]) < 80.0  # ... and towards the other (soft minimum: below)
    h = 1e-5
    fd_gain = (flown_quantities(0.04 + h, 3.0) - flown_quantities(0.04 - h, 3.0)) / (2 * h)
    fd_wind = (flown_quantities(0.04, 3.0 + 1e-4) - flown_quantities(0.04, 3.0 - 1e-4)) / 2e-4
    np.testing.assert_allclose(d_gain, fd_gain, rtol=1e-5)
    np.testing.assert_allclose(d_wind, fd_wind, rtol=1e-5, atol=1e-9)
    assert float(d_gain[0]) < 0  # a stiffer loop tracks the gusts more closely
    assert abs(float(d_gain[1])) > 1.0 and abs(float(d_wind[1])) > 1e-3  # both can tell


@pytest.mark.slow
def test_fly_batches_every_vehicle_and_draw_as_fly_path_does():
    scen = scenarios.generate(0, 4, "paper")
    solution = jaxbez.solve(scen)
    # Scenario 3's plan made non-finite: it is not flown, its outputs are NaN.
    ctrl = np.array(solution.ctrl)
    ctrl[3, :, 2] = np.nan
    solution = dataclasses.replace(solution, ctrl=jnp.asarray(ctrl))
    flight = dynamics.fly(
        scen,
        solution,
        wind=[0.0, 4.0, 0.0],
        turbulence="moderate",
        draws=2,
        step=0.2,
        rate=1.0,
        keep_trajectories=True,
    )
    k = 401  # 400 s at 1 Hz, both ends
    assert flight.times.shape == (4, k) and flight.trajectory.bank.shape == (4, 3, 2, k)
    assert flight.max_deviation.shape == (4, 3, 2) and flight.flown_distance.shape == (4, 3, 2)
    assert np.all(np.isnan(flight.max_deviation[3])) and np.all(np.isnan(flight.kept_share[3]))
    assert not flight.kept[3].any() and np.all(np.isnan(flight.trajectory.position[3]))
    assert np.all(np.isnan(flight.flown_distance[3])) and not flight.trajectory.saturated[3].any()
    # One flight again through fly_path, with the same gusts (the draw's key).
    keys = jax.random.split(jax.random.key(0), 4 * 3 * 2).reshape(4, 3, 2)
    _, gusts = dynamics.turbulence(
        keys[1, 2, 1],
        duration=float(scen.duration.max()),
        step=0.2,
        airspeed=float(np.mean((scen.min_speed + scen.max_speed) / 2)),
        intensity="moderate",
    )
    alone, planned, _ = dynamics.fly_path(
        solution.ctrl[1, 2],
        float(scen.duration[1]),
        flight.times[1],
        wind=[0.0, 4.0, 0.0],
        gusts=gusts,
        step=0.2,
    )
    np.testing.assert_allclose(flight.trajectory.position[1, 2, 1], alone, rtol=1e-9, atol=1e-6)
    deviation = np.linalg.norm(np.asarray(alone - planned), axis=-1)
    np.testing.assert_allclose(flight.max_deviation[1, 2, 1], deviation.max(), rtol=1e-9)
    # A pair's flown distance: the flown polylines' distance corrected by the plan's
    # sampling (its polylines' distance against its certified one).
    i, j = jaxbez.distance.pair_indices(3)
    p, b, d = 1, 1, 0
    flown = flight.trajectory.position[b, :, d]
    plan = np.stack(
        [np.asarray(jaxbez.bezier.evaluate(c, flight.times[b] / 400.0)) for c in ctrl[b]]
    )
    certified = jaxbez.distance.min_distance(ctrl[b, i[p]], ctrl[b, j[p]]).lower
    polyline = dynamics._separation.polyline_distances
    expected = (
        polyline(flown[None, i[p]], flown[None, j[p]])[0]
        - polyline(plan[None, i[p]], plan[None, j[p]])[0]
        + float(certified)
    )
    assert flight.flown_distance[b, p, d] == pytest.approx(expected, rel=1e-9)
    assert flight.planned_distance[b, p] == pytest.approx(float(certified), rel=1e-12)
    np.testing.assert_allclose(flight.flown_separation, flight.flown_distance.min(1))
    np.testing.assert_array_equal(
        flight.kept[:3], flight.flown_separation[:3] >= np.asarray(scen.min_separation)[:3, None]
    )
    assert np.all(flight.closest_approach[:3] >= flight.flown_distance[:3] - 1.0)
    temporal = jaxbez.distance.closest_approach(ctrl[b, i[p]], ctrl[b, j[p]]).lower
    assert flight.planned_closest_approach[b, p] == pytest.approx(float(temporal), rel=1e-12)
    # The tables: one separation row per scenario and draw, one trajectory row per
    # flight and output time.
    rows = dynamics.separation_frame(scen, solution, flight)
    assert tuple(rows.columns) == dynamics.SEPARATION_COLUMNS and len(rows) == 4 * 2
    np.testing.assert_allclose(rows.flown_separation, flight.flown_separation.ravel())
    np.testing.assert_allclose(rows.loss, rows.planned_separation - rows.flown_separation)
    np.testing.assert_allclose(
        rows.planned_closest_approach, np.repeat(flight.planned_closest_approach.min(1), 2)
    )
    np.testing.assert_array_equal(rows.kept, flight.kept.ravel())
    frame = dynamics.flight_frame(scen, solution, flight)
    assert tuple(frame.columns) == dynamics.FLIGHT_COLUMNS and len(frame) == 4 * 3 * 2 * k
    one = frame[(frame.scenario == 1) & (frame.vehicle == 2) & (frame.draw == 1)]
    np.testing.assert_allclose(one[["x", "y", "z"]].to_numpy(), alone, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(one[["planned_x", "planned_y", "planned_z"]], planned, atol=1e-6)
    np.testing.assert_allclose(one.deviation.max(), flight.max_deviation[1, 2, 1], rtol=1e-9)
    # Reproducible from the seed; calm air flies the plan and keeps its separation.
    again = dynamics.fly(
        scen, solution, wind=[0.0, 4.0, 0.0], turbulence="moderate", draws=2, step=0.2, rate=1.0
    )
    np.testing.assert_array_equal(again.flown_distance, flight.flown_distance)
    calm = dynamics.fly(scen, solution, turbulence=None, draws=2, step=0.2, rate=1.0)
    assert np.nanmax(calm.max_deviation) < 1e-5
    np.testing.assert_allclose(
        calm.flown_distance[:3], np.repeat(calm.planned_distance[:3, :, None], 2, 2), atol=1e-5
    )
    # In calm air the vehicles pass each other as planned: the flown closest approach,
    # linear in time between the 1 Hz samples, departs from the plan's by at most the
    # chord's sag, (relative acceleration) (1 s)^2 / 8.
    gap = calm.closest_approach[:3] - calm.planned_closest_approach[:3, :, None]
    sag = 2.0 * np.asarray(scen.max_accel)[:3, None, None] / 8.0
    assert np.all(np.abs(gap) <= sag)
    success = np.asarray(solution.success)[:3]
    assert calm.kept[:3][success].all() and np.all(calm.kept_share[:3][success] == 1.0)
    # Bad input.
    nan = dataclasses.replace(solution, ctrl=jnp.full_like(solution.ctrl, jnp.nan))
    with pytest.raises(ValueError, match="no scenario of the solution has finite paths"):
        dynamics.fly(scen, nan)
    with pytest.raises(ValueError, match="rate must be a finite number"):
        dynamics.fly(scen, solution, rate=0.0)
    with pytest.raises(ValueError, match="draws must be a positive int"):
        dynamics.fly(scen, solution, draws=0)
    with pytest.raises(ValueError, match="wind speed at 20 ft must be finite and >= 0"):
        dynamics.fly(scen, solution, turbulence=-5.0)
    with pytest.raises(ValueError, match="keep_trajectories=True"):
        dynamics.flight_frame(scen, solution, again)


def test_bad_inputs_name_the_argument():
    scen = scenarios.generate(0, 2, "paper")
    with pytest.raises(TypeError, match="solution must be a jaxbez Solution"):
        dynamics.fly(scen, np.zeros((2, 3, 6, 3)))
    with pytest.raises(ValueError, match="position_gain must be finite and > 0"):
        Autopilot(position_gain=-1.0)
    with pytest.raises(ValueError, match="min_specific_thrust must be finite and <"):
        Autopilot(min_specific_thrust=20.0)
    with pytest.raises(ValueError, match="duration, step and gust_interval must be finite"):
        dynamics.fly_path(s_turn(), 200.0, jnp.zeros(2), step=0.0)
    with pytest.raises(TypeError, match="solver must be a diffrax solver"):
        dynamics.fly_path(s_turn(), 200.0, jnp.zeros(2), solver="bosh3")
