"""Inverse dynamics against closed forms (a level circle, a steady climb, a straight
line in crosswind) and against the textbook equations of motion of a point mass."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbez import bezier, dynamics, problem, scenarios
from jaxbez.dynamics import AEROSONDE, GRAVITY, Airframe

G = GRAVITY


def wrapped(angle):
    """An angle difference in (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(angle)))


def drag_per_mass(airspeed, lift_per_mass, airframe=AEROSONDE):
    """D / m of the parabolic polar, written out from the airframe's numbers."""
    q = 0.5 * airframe.air_density * airspeed**2
    cl = airframe.mass * lift_per_mass / (q * airframe.wing_area)
    k = 1.0 / (np.pi * airframe.oswald_efficiency * airframe.wing_span**2 / airframe.wing_area)
    return q * airframe.wing_area * (airframe.zero_lift_drag + k * cl**2) / airframe.mass


def test_a_level_circle_is_the_coordinated_turn_of_the_textbook():
    speed, radius = 25.0, 300.0
    theta = np.linspace(0.0, 2 * np.pi, 9)[:-1]
    velocity = speed * np.stack([-np.sin(theta), np.cos(theta), 0 * theta], -1)  # counterclockwise
    acceleration = speed**2 / radius * np.stack([-np.cos(theta), -np.sin(theta), 0 * theta], -1)
    state = dynamics.point_mass(velocity, acceleration)
    centripetal = speed**2 / (G * radius)
    np.testing.assert_allclose(state.airspeed, speed, rtol=1e-14)
    np.testing.assert_allclose(state.flight_path_angle, 0.0, atol=1e-15)
    np.testing.assert_allclose(state.turn_rate, speed / radius, rtol=1e-14)
    np.testing.assert_allclose(state.load_factor, np.hypot(1.0, centripetal), rtol=1e-14)
    # A left (counterclockwise) turn banks the left wing down: negative bank.
    np.testing.assert_allclose(state.bank, -np.arctan(centripetal), rtol=1e-14)
    np.testing.assert_allclose(wrapped(state.heading - (theta + np.pi / 2)), 0.0, atol=1e-14)
    np.testing.assert_allclose(state.course, state.heading, atol=1e-14)
    lift = G * np.hypot(1.0, centripetal)
    np.testing.assert_allclose(state.specific_thrust, drag_per_mass(speed, lift), rtol=1e-13)
    # The mirror image turns clockwise with the opposite bank.
    mirror = dynamics.point_mass(velocity * [1, -1, 1], acceleration * [1, -1, 1])
    np.testing.assert_allclose(mirror.bank, np.arctan(centripetal), rtol=1e-14)
    np.testing.assert_allclose(mirror.turn_rate, -speed / radius, rtol=1e-14)


def test_a_steady_climb_needs_the_weights_share_along_the_path():
    speed, gamma = 22.0, np.deg2rad(8.0)
    velocity = speed * np.array(
        [np.cos(gamma) * np.cos(0.4), np.cos(gamma) * np.sin(0.4), np.sin(gamma)]
    )
    state = dynamics.point_mass(velocity, np.zeros(3))
    np.testing.assert_allclose(state.flight_path_angle, gamma, rtol=1e-14)
    np.testing.assert_allclose(state.load_factor, np.cos(gamma), rtol=1e-14)
    np.testing.assert_allclose(state.bank, 0.0, atol=1e-15)
    np.testing.assert_allclose(state.turn_rate, 0.0, atol=1e-15)
    np.testing.assert_allclose(state.heading, 0.4, rtol=1e-14)
    thrust = G * np.sin(gamma) + drag_per_mass(speed, G * np.cos(gamma))
    np.testing.assert_allclose(state.specific_thrust, thrust, rtol=1e-13)
    # In a dive at the same angle the weight pulls along the path: less thrust.
    dive = dynamics.point_mass(velocity * [1, 1, -1], np.zeros(3))
    np.testing.assert_allclose(dive.specific_thrust, thrust - 2 * G * np.sin(gamma), rtol=1e-12)


def test_a_straight_line_in_crosswind_flies_crabbed_into_the_wind():
    ground, wind = 20.0, 6.0
    state = dynamics.point_mass(np.array([ground, 0.0, 0.0]), np.zeros(3), wind=[0.0, wind, 0.0])
    np.testing.assert_allclose(state.ground_speed, ground)
    np.testing.assert_allclose(state.airspeed, np.hypot(ground, wind), rtol=1e-14)
    np.testing.assert_allclose(state.course, 0.0, atol=1e-15)
    # The wind blows towards +y: the nose points to -y of the track, by atan(w / v).
    np.testing.assert_allclose(state.heading, -np.arctan2(wind, ground), rtol=1e-14)
    np.testing.assert_allclose(state.load_factor, 1.0, rtol=1e-14)
    np.testing.assert_allclose(state.bank, 0.0, atol=1e-15)
    # A headwind raises the airspeed, a tailwind lowers it.
    head = dynamics.point_mass(np.array([ground, 0.0, 0.0]), np.zeros(3), wind=[-wind, 0, 0])
    tail = dynamics.point_mass(np.array([ground, 0.0, 0.0]), np.zeros(3), wind=[wind, 0, 0])
    np.testing.assert_allclose([head.airspeed, tail.airspeed], [ground + wind, ground - wind])


def _paper_paths():
    scen = scenarios.generate(3, 4, "paper")
    ctrl = problem.control_points(problem.initial_guess(scen, "45deg"), scen)
    return scen, ctrl


def test_along_paths_satisfies_the_point_mass_equations_of_motion():
    """The outputs obey the textbook wind-axes equations (Stevens, Lewis and Johnson,
    sec. 2.5; Beard and McLain, ch. 9): dV/dt = T/m - D/m - g sin(gamma),
    dgamma/dt = g (n cos(phi) - cos(gamma)) / V, dpsi/dt = -g n sin(phi) / (V cos(gamma))
    (heading counterclockwise, bank positive right), with the rates of V and gamma the
    time derivatives of the returned airspeed and angle (forward-mode autodiff)."""
    scen, ctrl = _paper_paths()
    wind = np.array([3.0, -4.0, 0.0])
    duration = scen.duration[:, None]
    s = jnp.linspace(0.05, 0.95, 7)

    def flown(s):
        return dynamics.along_paths(ctrl, duration, s, wind=wind)

    state, rate = jax.jvp(flown, (s,), (jnp.ones_like(s),))  # rates per unit of s
    per_second = 1.0 / np.asarray(duration)[..., None]
    speed, gamma, phi, n = state.airspeed, state.flight_path_angle, state.bank, state.load_factor
    q = 0.5 * AEROSONDE.air_density * speed**2
    drag = drag_per_mass(speed, n * G)
    np.testing.assert_allclose(
        rate.airspeed * per_second, state.specific_thrust - drag - G * np.sin(gamma), atol=1e-12
    )
    np.testing.assert_allclose(
        rate.flight_path_angle * per_second,
        G * (n * np.cos(phi) - np.cos(gamma)) / speed,
        rtol=1e-9,
        atol=1e-14,
    )
    np.testing.assert_allclose(
        state.turn_rate, -G * n * np.sin(phi) / (speed * np.cos(gamma)), rtol=1e-10, atol=1e-14
    )
    np.testing.assert_allclose(rate.heading * per_second, state.turn_rate, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(
        state.lift_coefficient, AEROSONDE.mass * n * G / (q * AEROSONDE.wing_area), rtol=1e-12
    )
    assert float(jnp.max(jnp.abs(state.bank))) > 1e-3  # the paths turn
    assert float(jnp.max(jnp.abs(gamma))) > 1e-3  # and climb or dive


def test_along_paths_is_point_mass_at_the_curves_derivatives():
    scen, ctrl = _paper_paths()
    s = jnp.linspace(0.0, 1.0, 5)
    duration = scen.duration[:, None]
    got = dynamics.along_paths(ctrl, duration, s)
    velocity = bezier.evaluate(bezier.derivative(ctrl, 1, duration=duration), s)
    acceleration = bezier.evaluate(bezier.derivative(ctrl, 2, duration=duration), s)
    want = dynamics.point_mass(velocity, acceleration)
    for a, b in zip(got, want, strict=True):  # one compiled program against another
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
    assert got.airspeed.shape == (4, 3, 5)
    # At the ends the speed is the scenario's boundary speed (no wind).
    np.testing.assert_allclose(
        got.airspeed[..., 0], np.linalg.norm(scen.start_velocity, axis=-1), rtol=1e-12
    )


def test_derivatives_through_the_dynamics_match_finite_differences():
    scen, ctrl = _paper_paths()
    s = jnp.linspace(0.0, 1.0, 9)

    def peak_load(c, mass):
        frame = Airframe(mass=mass)
        return jnp.sum(
            dynamics.along_paths(c, scen.duration[:, None], s, airframe=frame).specific_thrust
        )

    grad_c, grad_m = jax.grad(peak_load, argnums=(0, 1))(ctrl, 13.5)
    direction = jax.random.normal(jax.random.key(0), ctrl.shape)
    h = 1e-3
    fd = (peak_load(ctrl + h * direction, 13.5) - peak_load(ctrl - h * direction, 13.5)) / (2 * h)
    np.testing.assert_allclose(jnp.sum(grad_c * direction), fd, rtol=1e-6)
    fd_m = (peak_load(ctrl, 13.5 + 1e-4) - peak_load(ctrl, 13.5 - 1e-4)) / 2e-4
    np.testing.assert_allclose(grad_m, fd_m, rtol=1e-6)
    assert np.all(np.isfinite(grad_c))


def test_planned_flight_and_the_trajectory_table():
    scen, ctrl = _paper_paths()
    times, state = dynamics.planned_flight(scen, ctrl, samples=11, wind=[0.0, 5.0, 0.0])
    np.testing.assert_allclose(times[:, -1], scen.duration)
    assert state.heading.shape == (4, 3, 11)
    alone = dynamics.along_paths(ctrl[1], scen.duration[1], np.linspace(0, 1, 11), wind=[0, 5.0, 0])
    np.testing.assert_allclose(state.heading[1], alone.heading, rtol=1e-13)

    frame = dynamics.trajectory_frame(scen, ctrl, rate=2.0)
    assert tuple(frame.columns) == dynamics.TRAJECTORY_COLUMNS
    for b in range(4):
        rows = frame[(frame.scenario == b) & (frame.vehicle == 2)]
        duration = float(scen.duration[b])
        expected = np.arange(0.0, duration + 1e-9, 0.5)
        if abs(expected[-1] - duration) > 1e-9:
            expected = np.append(expected, duration)
        np.testing.assert_allclose(rows.time, expected)
        ends = rows[["x", "y", "z"]].to_numpy()[[0, -1]]
        np.testing.assert_allclose(ends, [scen.start[b, 2], scen.final[b, 2]], atol=1e-9)
        np.testing.assert_allclose(
            rows[["vx", "vy", "vz"]].to_numpy()[-1], scen.final_velocity[b, 2], atol=1e-9
        )
    assert len(frame) == 3 * sum(
        len(np.arange(0.0, float(t) + 1e-9, 0.5)) + (abs(float(t) * 2 - round(float(t) * 2)) > 1e-9)
        for t in scen.duration
    )


def test_a_planar_path_flies_level():
    scen = scenarios.generate(0, 2, "paper")
    planar = scenarios.Scenario(
        **{
            k: np.asarray(getattr(scen, k))[..., :2]
            for k in ("start", "start_velocity", "final", "final_velocity", "centre")
        },
        **{
            k: np.asarray(getattr(scen, k))
            for k in ("duration", "min_speed", "max_speed", "max_accel", "min_separation", "radius")
        },
        degree=scen.degree,
    )
    ctrl = problem.control_points(problem.initial_guess(planar, "45deg"), planar)
    _, state = dynamics.planned_flight(planar, ctrl, samples=5)
    np.testing.assert_array_equal(state.flight_path_angle, 0.0)
    np.testing.assert_allclose(state.load_factor, 1 / np.cos(state.bank), rtol=1e-12)
    frame = dynamics.trajectory_frame(planar, ctrl, rate=1.0)
    assert (frame.z == 0).all()


def test_bad_inputs_name_the_argument():
    scen, ctrl = _paper_paths()
    with pytest.raises(ValueError, match="wind is not finite"):
        dynamics.point_mass(np.ones(3), np.zeros(3), wind=[np.nan, 0, 0])
    with pytest.raises(ValueError, match="velocity must have shape"):
        dynamics.point_mass(np.ones(4), np.zeros(4))
    with pytest.raises(ValueError, match="mass must be finite and > 0"):
        Airframe(mass=-1.0)
    with pytest.raises(ValueError, match="oswald_efficiency must be <= 1"):
        Airframe(oswald_efficiency=1.2)
    with pytest.raises(ValueError, match="wind must have shape"):
        dynamics.planned_flight(scen, ctrl, wind=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="paths must be a Solution or control points"):
        dynamics.planned_flight(scen, ctrl[:2])
    with pytest.raises(ValueError, match="non-finite"):
        dynamics.planned_flight(scen, np.where(np.ones_like(ctrl, bool), np.nan, 0.0))
    with pytest.raises(ValueError, match="samples must be"):
        dynamics.planned_flight(scen, ctrl, samples=1)
    with pytest.raises(ValueError, match="rate must be"):
        dynamics.trajectory_frame(scen, ctrl, rate=-1.0)
    # Flying with the wind at the wind's speed: no airspeed, so no heading (NaN, documented).
    still = dynamics.point_mass(np.array([5.0, 0, 0]), np.zeros(3), wind=[5.0, 0, 0])
    assert (
        float(still.airspeed) == 0.0 and np.isnan(still.heading) and np.isnan(still.specific_thrust)
    )
