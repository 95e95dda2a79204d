"""The closed loop of one vehicle: the point mass under its autopilot's commands in wind
and turbulence, integrated by diffrax.

Each vehicle is the point mass of `jaxbez.dynamics.point_mass`, commanded by thrust, load
factor and bank within its limits; its autopilot tracks the planned path by dynamic
inversion with feedback on the position and velocity errors (``docs/dynamics.md``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxbez import bezier
from jaxbez._types import Array
from jaxbez.dynamics._inverse import AEROSONDE, Airframe, _concrete_number

__all__ = ["Autopilot", "Trajectory", "fly_path"]

_UP = jnp.array([0.0, 0.0, 1.0])


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, kw_only=True)
class Autopilot:
    """The tracking law and the limits of the commands (a pytree: its gains and limits
    are differentiable).

    The commanded acceleration is the plan's plus proportional-derivative feedback,
    ``a_c = a_ref + velocity_gain (v_ref - v) + position_gain (p_ref - p)``, inverted
    for thrust, load factor and bank with the point-mass model and the mean wind (the
    autopilot does not know the gusts); the commands are then clipped to the limits.
    Without saturation the tracking error obeys ``e'' + k_d e' + k_p e = d`` for a
    disturbance acceleration ``d``: natural frequency ``sqrt(k_p)``, damping ratio
    ``k_d / (2 sqrt(k_p))``.

    Attributes:
        position_gain: ``k_p`` (1/s^2).
        velocity_gain: ``k_d`` (1/s).
        max_bank: bank limit (rad).
        max_load_factor: load-factor limit (g's); the lower limit is 0.
        max_specific_thrust: thrust limit per unit mass (N/kg).
        min_specific_thrust: its lower limit (N/kg); negative is a brake (airbrakes,
            spoilers). The defaults let the point mass fly the ``paper`` preset's
            paths, which climb and dive at up to about 65 degrees and need about 1 g
            of thrust and of braking; a small fixed-wing's engine gives far less, and
            ``min_specific_thrust=0`` has no brake.
    """

    position_gain: float = 0.04
    velocity_gain: float = 0.4
    max_bank: float = math.radians(45.0)
    max_load_factor: float = 3.0
    max_specific_thrust: float = 10.0
    min_specific_thrust: float = -10.0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name == "min_specific_thrust":
                continue
            if _concrete_number(value) and not (math.isfinite(float(value)) and value > 0):
                raise ValueError(f"Autopilot.{field.name} must be finite and > 0; got {value!r}.")
        low, high = self.min_specific_thrust, self.max_specific_thrust
        if (
            _concrete_number(low)
            and _concrete_number(high)
            and not (math.isfinite(low) and low < high)
        ):
            raise ValueError(
                "Autopilot.min_specific_thrust must be finite and < max_specific_thrust; "
                f"got {low!r}."
            )


class Trajectory(NamedTuple):
    """A flown trajectory at its output times ``(..., k)``, in SI units.

    Attributes:
        position: ``(..., k, 3)`` (m).
        velocity: ``(..., k, 3)`` ground velocity (m/s).
        acceleration: ``(..., k, 3)`` (m/s^2), of the clipped commands in the true air.
        airspeed: ``(..., k)`` speed through the air, gusts included (m/s).
        flight_path_angle: ``(..., k)`` of the air-relative velocity (rad).
        heading: ``(..., k)`` direction of the air-relative velocity, counterclockwise
            from ``+x`` (rad).
        bank: ``(..., k)`` commanded bank after clipping, positive right wing down (rad).
        load_factor: ``(..., k)`` commanded load factor after clipping (g's).
        specific_thrust: ``(..., k)`` commanded thrust per mass after clipping (N/kg).
        saturated: ``(..., k)`` whether a command was clipped.
    """

    position: Array
    velocity: Array
    acceleration: Array
    airspeed: Array
    flight_path_angle: Array
    heading: Array
    bank: Array
    load_factor: Array
    specific_thrust: Array
    saturated: Array


_EAST = jnp.array([1.0, 0.0, 0.0])
_MIN_AIRSPEED = 1.0  # m/s: the forces below it are those at it (the model has no stall)


def _direction(x, fallback):
    """``x / |x|``, or ``fallback`` where ``|x|`` is below 1e-9 (no direction): the
    simulation goes on through an instant of zero airspeed or of vertical flight."""
    norm = jnp.sqrt(x @ x)
    return jnp.where(norm > 1e-9, x / jnp.where(norm > 1e-9, norm, 1.0), fallback), norm


def _frame(air):
    """The air-relative direction ``u``, the unbanked lift direction ``up`` normal to it,
    and the airspeed."""
    u, airspeed = _direction(air, _EAST)
    up, _ = _direction(_UP - u[2] * u, _EAST)
    return u, up, airspeed


def _commands(t, p, v, reference, wind_estimate, autopilot, airframe):
    """Thrust per mass, load factor and bank (clipped) and whether any was clipped."""
    p_ref, v_ref, a_ref = reference(t)
    command = a_ref + autopilot.velocity_gain * (v_ref - v) + autopilot.position_gain * (p_ref - p)
    u, up, airspeed = _frame(v - wind_estimate)
    force = command + airframe.gravity * _UP
    along = force @ u
    normal = force - along * u
    bank = jnp.arctan2(normal @ jnp.cross(u, up), normal @ up)
    load = jnp.sqrt(normal @ normal) / airframe.gravity
    thrust = along + _drag(airspeed, load, airframe)
    clipped = (
        (jnp.abs(bank) > autopilot.max_bank)
        | (load > autopilot.max_load_factor)
        | (thrust < autopilot.min_specific_thrust)
        | (thrust > autopilot.max_specific_thrust)
    )
    bank = jnp.clip(bank, -autopilot.max_bank, autopilot.max_bank)
    load = jnp.clip(load, 0.0, autopilot.max_load_factor)
    thrust = jnp.clip(thrust, autopilot.min_specific_thrust, autopilot.max_specific_thrust)
    return thrust, load, bank, clipped


def _drag(airspeed, load, airframe):
    """``D / m`` (N/kg) of the parabolic polar at this airspeed (at least
    ``_MIN_AIRSPEED``) and load factor."""
    q = 0.5 * airframe.air_density * jnp.maximum(airspeed, _MIN_AIRSPEED) ** 2
    lift_coefficient = airframe.mass * load * airframe.gravity / (q * airframe.wing_area)
    drag = airframe.zero_lift_drag + airframe.induced_drag_factor * lift_coefficient**2
    return q * airframe.wing_area * drag / airframe.mass


def _acceleration(v, wind, thrust, load, bank, airframe):
    """The point mass's acceleration (m/s^2) under these commands in the true wind."""
    u, up, airspeed = _frame(v - wind)
    lift_direction = jnp.cos(bank) * up + jnp.sin(bank) * jnp.cross(u, up)
    along = thrust - _drag(airspeed, load, airframe)
    return along * u + load * airframe.gravity * lift_direction - airframe.gravity * _UP


def _gust_at(t, gusts, step):
    """Linear interpolation of ``gusts (k, 3)`` sampled every ``step`` seconds."""
    x = t / step
    i = jnp.clip(jnp.floor(x).astype(jnp.int32), 0, gusts.shape[0] - 2)
    frac = jnp.clip(x - i, 0.0, 1.0)
    return (1 - frac) * gusts[i] + frac * gusts[i + 1]


def _true_wind(t, v, mean_wind, gusts, step):
    """The mean wind plus the gust at ``t``, in the frame of the horizontal flight."""
    gust = _gust_at(t, gusts, step)  # along the flight, to its left, up
    heading, _ = _direction((v - mean_wind) * jnp.array([1.0, 1.0, 0.0]), _EAST)
    left = jnp.array([-heading[1], heading[0], 0.0])
    return mean_wind + gust[0] * heading + gust[1] * left + gust[2] * _UP


def _integrate(commands, wind, y0, duration, times, step, max_steps, airframe):
    """The point mass from ``y0 = (p, v)`` under ``commands(t, p, v) -> (thrust, load,
    bank)`` in the air ``wind(t, v)``: ``(k, 6)`` states at ``times`` (Tsit5, constant
    ``step``)."""
    import diffrax

    def field(t, y, args):
        p, v = y[:3], y[3:]
        thrust, load, bank = commands(t, p, v)
        return jnp.concatenate([v, _acceleration(v, wind(t, v), thrust, load, bank, airframe)])

    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Tsit5(),
        t0=0.0,
        t1=duration,
        dt0=step,
        y0=y0,
        saveat=diffrax.SaveAt(ts=times),
        stepsize_controller=diffrax.ConstantStepSize(),
        max_steps=max_steps,
    )
    return solution.ys


def _fly_one(
    ctrl, duration, mean_wind, gusts, start_error, times, step, max_steps, autopilot, airframe
):
    """One vehicle's flight: ``(Trajectory (k,), planned positions (k, 3))``."""
    velocity_ctrl = bezier.derivative(ctrl, 1, duration=duration)
    accel_ctrl = bezier.derivative(ctrl, 2, duration=duration)

    def reference(t):
        s = jnp.clip(t / duration, 0.0, 1.0)[None]
        return (
            bezier.evaluate(ctrl, s)[0],
            bezier.evaluate(velocity_ctrl, s)[0],
            bezier.evaluate(accel_ctrl, s)[0],
        )

    def commands(t, p, v):
        return _commands(t, p, v, reference, mean_wind, autopilot, airframe)[:3]

    def wind(t, v):
        return _true_wind(t, v, mean_wind, gusts, step)

    p0, v0, _ = reference(0.0)
    y0 = jnp.concatenate([p0, v0]) + start_error
    ys = _integrate(commands, wind, y0, duration, times, step, max_steps, airframe)

    def record(t, y):
        p, v = y[:3], y[3:]
        thrust, load, bank, clipped = _commands(t, p, v, reference, mean_wind, autopilot, airframe)
        air = v - wind(t, v)
        airspeed = jnp.sqrt(air @ air)
        return Trajectory(
            position=p,
            velocity=v,
            acceleration=_acceleration(v, wind(t, v), thrust, load, bank, airframe),
            airspeed=airspeed,
            flight_path_angle=jnp.arcsin(
                jnp.clip(air[2] / jnp.maximum(airspeed, 1e-12), -1.0, 1.0)
            ),
            heading=jnp.arctan2(air[1], air[0]),
            bank=bank,
            load_factor=load,
            specific_thrust=thrust,
            saturated=clipped,
        )

    planned = jax.vmap(lambda t: reference(t)[0])(times)
    return jax.vmap(record)(times, ys), planned


def fly_path(
    ctrl,
    duration: float,
    times,
    *,
    wind=None,
    gusts=None,
    step: float = 0.05,
    start_error=None,
    autopilot: Autopilot | None = None,
    airframe: Airframe = AEROSONDE,
) -> tuple[Array, Array, Array]:
    """One vehicle's closed-loop flight along one planned path, in pure JAX.

    The building block of `fly`: differentiable (``jax.grad`` with respect to the path,
    the wind, the gusts, the autopilot's gains and limits and the airframe) and
    vmappable over paths and draws.

    Args:
        ctrl: ``(n+1, 3)`` control points of the plan (m).
        duration: its flight time ``T`` (s), a number (it sets the step count).
        times: ``(k,)`` output times in ``[0, T]`` (s).
        wind: the mean wind ``(3,)`` (m/s), known to the autopilot; ``None``: still air.
        gusts: ``(k_g, 3)`` gusts sampled every ``step`` from ``t = 0`` (m/s; along
            the horizontal direction of flight, to its left, up; e.g. from
            [`turbulence`][jaxbez.dynamics.turbulence]), unknown to the autopilot and
            interpolated linearly; ``None``: none.
        step: the integration step (s), diffrax's Tsit5 at a constant step.
        start_error: ``(6,)`` initial position (m) and velocity (m/s) error.
        autopilot: the `Autopilot`; default ``Autopilot()``.
        airframe: the [`Airframe`][jaxbez.dynamics.Airframe].

    Returns:
        ``(flown, planned, saturated)``: ``(k, 3)`` flown and planned positions (m) at
        ``times``, and the share of ``times`` with a clipped command.
    """
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0) or not (math.isfinite(step) and step > 0):
        raise ValueError(f"duration and step must be finite and > 0; got {duration!r}, {step!r}.")
    gusts = jnp.zeros((2, 3)) if gusts is None else jnp.asarray(gusts, jnp.float64)
    wind = jnp.zeros(3) if wind is None else jnp.asarray(wind, jnp.float64)
    error = jnp.zeros(6) if start_error is None else jnp.asarray(start_error, jnp.float64)
    trajectory, planned = _fly_one_compiled(
        jnp.asarray(ctrl, jnp.float64),
        duration,
        wind,
        gusts,
        error,
        jnp.asarray(times, jnp.float64),
        step,
        math.ceil(duration / step) + 1,
        Autopilot() if autopilot is None else autopilot,
        airframe,
    )
    return trajectory.position, planned, jnp.mean(trajectory.saturated)


# One compiled program per shape and step count (the setup around diffrax's solve would
# otherwise run operation by operation).
_fly_one_compiled = jax.jit(_fly_one, static_argnums=7)
