"""Inverse dynamics of a fixed-wing point mass in coordinated flight along a path.

Given a path's velocity and acceleration (from its Bézier control points), the state and
the forces an airframe needs to fly it: airspeed, flight-path angle, heading, turn
rate, bank angle, load factor and specific thrust. The derivation is in
``docs/dynamics.md``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier
from jaxbez._types import Array, ArrayLike
from jaxbez.airframe import GRAVITY

__all__ = ["AEROSONDE", "GRAVITY", "Airframe", "FlightState", "along_paths", "point_mass"]

"""Standard gravity (m/s^2)."""


def _concrete_number(value) -> bool:
    if isinstance(value, jax.core.Tracer) or isinstance(value, bool):
        return False
    return (
        isinstance(value, int | float | np.number | np.ndarray | jax.Array) and np.ndim(value) == 0
    )


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, kw_only=True)
class Airframe:
    """What the inverse dynamics need of an airframe beyond the path (SI units).

    A pytree of scalars, so that a derivative with respect to any of them works (pass
    it to `jax.grad` like any argument). The drag polar is parabolic,
    ``C_D = zero_lift_drag + C_L^2 / (pi * oswald_efficiency * aspect_ratio)``.

    Attributes:
        mass: kg.
        wing_area: reference area ``S`` (m^2).
        wing_span: ``b`` (m); the aspect ratio is ``b^2 / S``.
        zero_lift_drag: ``C_D0`` (dimensionless).
        oswald_efficiency: ``e`` in ``(0, 1]``.
        air_density: ``rho`` (kg/m^3).
        gravity: ``g`` (m/s^2).

    The defaults are `AEROSONDE`.
    """

    mass: float = 13.5
    wing_area: float = 0.55
    wing_span: float = 2.8956
    zero_lift_drag: float = 0.043
    oswald_efficiency: float = 0.9
    air_density: float = 1.2682
    gravity: float = GRAVITY

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not _concrete_number(value):
                continue  # traced (a derivative with respect to it) or a pytree placeholder
            number = float(value)
            if not (math.isfinite(number) and number > 0):
                raise ValueError(f"Airframe.{field.name} must be finite and > 0; got {value!r}.")
            if field.name == "oswald_efficiency" and number > 1.0:
                raise ValueError(f"Airframe.oswald_efficiency must be <= 1; got {value!r}.")

    @property
    def aspect_ratio(self):
        """``b^2 / S`` (dimensionless)."""
        return self.wing_span**2 / self.wing_area

    @property
    def induced_drag_factor(self):
        """``K = 1 / (pi e AR)``: ``C_D = C_D0 + K C_L^2``."""
        return 1.0 / (jnp.pi * self.oswald_efficiency * self.aspect_ratio)


AEROSONDE = Airframe()
"""The Aerosonde small UAV of Beard and McLain, *Small Unmanned Aircraft* (Princeton
University Press, 2012), appendix E: 13.5 kg, 0.55 m^2 of wing of span 2.8956 m,
``C_D0 = 0.043``, ``e = 0.9``, air density 1.2682 kg/m^3."""


class FlightState(NamedTuple):
    """The state and the forces of coordinated flight along a path, per sample.

    Every field has the samples' shape ``(...)``. Angles in radians; the heading and
    the course are counterclockwise from the ``+x`` axis (the convention of the
    scenarios' headings), the flight-path angle positive climbing, the bank positive
    right wing down (a turn to the right, clockwise seen from above).

    Attributes:
        airspeed: ``|v - w|`` (m/s), the speed through the air (ground velocity ``v``,
            wind ``w``).
        ground_speed: ``|v|`` (m/s).
        flight_path_angle: ``gamma`` of the air-relative velocity (rad).
        heading: ``psi``, the direction of the air-relative velocity (rad, in
            ``(-pi, pi]``); it differs from the course by the wind correction angle.
        course: ``chi``, the direction of the ground velocity (rad).
        turn_rate: ``d psi / dt`` (rad/s), positive counterclockwise.
        bank: ``phi`` (rad), the roll of the lift about the air-relative velocity.
        load_factor: ``n = L / (m g)`` (dimensionless; 1 in level straight flight).
        lift_coefficient: ``C_L = L / (q S)`` with ``q = rho |v - w|^2 / 2``.
        specific_thrust: ``T / m`` (m/s^2, N/kg), the thrust along the air-relative
            velocity that the path needs with the airframe's drag polar (negative: the
            path needs a brake).
    """

    airspeed: Array
    ground_speed: Array
    flight_path_angle: Array
    heading: Array
    course: Array
    turn_rate: Array
    bank: Array
    load_factor: Array
    lift_coefficient: Array
    specific_thrust: Array


def _as_vector(x: ArrayLike, name: str):
    """``x`` as float64 ``(..., 3)``, checked on the host when concrete; ``(..., 2)``
    (planar) gets ``z = 0``."""
    traced = isinstance(x, jax.core.Tracer)
    value = jnp.asarray(x, dtype=jnp.float64) if traced else np.asarray(x, dtype=np.float64)
    if value.ndim == 0 or value.shape[-1] not in (2, 3):
        raise ValueError(
            f"{name} must have shape (..., 3) (or (..., 2): planar); got {value.shape}."
        )
    if not traced and not np.all(np.isfinite(value)):
        raise ValueError(f"{name} is not finite.")
    if value.shape[-1] == 2:  # planar: level flight at one altitude
        xp = jnp if traced else np
        value = xp.concatenate([value, xp.zeros((*value.shape[:-1], 1))], axis=-1)
    return value


def _unit(x: Array, tiny: float = 1e-12) -> tuple[Array, Array]:
    """``(x / |x|, |x|)``, NaN where ``|x|`` is below ``tiny`` (no direction)."""
    norm = jnp.sqrt(jnp.sum(x**2, axis=-1))
    safe = jnp.where(norm > tiny, norm, 1.0)
    return jnp.where((norm > tiny)[..., None], x / safe[..., None], jnp.nan), norm


def point_mass(
    velocity: ArrayLike,
    acceleration: ArrayLike,
    *,
    wind: ArrayLike | None = None,
    airframe: Airframe = AEROSONDE,
) -> FlightState:
    """Coordinated flight of a point mass with this ground velocity and acceleration.

    Newton's law for a point mass under gravity, lift ``L`` (normal to the
    air-relative velocity, in the plane of symmetry rolled by the bank), drag ``D``
    (against it) and thrust ``T`` (along it), in a steady wind ``w``:
    ``a + g e_z = (T - D) / m u + L / m n``, ``u = (v - w) / |v - w|``. The specific
    force ``a + g e_z`` splits into its part along ``u`` (thrust minus drag) and its
    normal part (lift, whose direction gives the bank); ``docs/dynamics.md`` has the
    steps and the textbook equations they satisfy.

    Args:
        velocity: ``(..., 3)`` ground velocity ``v`` (m/s); ``(..., 2)`` is level
            flight in the plane.
        acceleration: ``(..., 3)`` acceleration ``a`` (m/s^2), ``z`` up.
        wind: the air's ground velocity ``w`` (m/s), broadcastable to ``velocity``;
            steady (its time derivative is not in ``a``); ``None``: still air.
        airframe: the `Airframe`.

    Returns:
        A `FlightState` of shape ``(...)``. Where the airspeed is zero (the vehicle
        moves with the wind) heading, angles, lift coefficient and thrust are NaN;
        where the flight is vertical, heading, turn rate and bank are NaN.

    Raises:
        ValueError: shapes that are not ``(..., 3)``/``(..., 2)``, or non-finite input.

    Examples:
        >>> import jax.numpy as jnp
        >>> state = point_mass(jnp.array([20.0, 0.0, 0.0]), jnp.array([0.0, 4.0, 0.0]))
        >>> round(float(state.turn_rate), 3)  # v / R with R = v^2 / a = 100 m
        0.2
    """
    v = _as_vector(velocity, "velocity")
    a = _as_vector(acceleration, "acceleration")
    w = np.zeros(3) if wind is None else _as_vector(wind, "wind")
    return _point_mass(v, a, w, airframe)


@jax.jit
def _point_mass(v, a, w, airframe):
    return _coordinated_flight(
        v, a, jnp.broadcast_to(w, jnp.broadcast_shapes(v.shape, w.shape)), airframe
    )


def _coordinated_flight(v: Array, a: Array, w: Array, airframe: Airframe) -> FlightState:
    """`point_mass` of ``(..., 3)`` arrays of one shape (no checks)."""
    g = airframe.gravity
    air = v - w
    u, airspeed = _unit(air)
    horizontal = jnp.sqrt(air[..., 0] ** 2 + air[..., 1] ** 2)
    force = a + jnp.array([0.0, 0.0, 1.0]) * g  # specific force of the air and the engine
    along = jnp.sum(force * u, axis=-1)  # (T - D) / m
    normal = force - along[..., None] * u  # L / m, normal to u
    lift = jnp.sqrt(jnp.sum(normal**2, axis=-1))
    up, _ = _unit(jnp.array([0.0, 0.0, 1.0]) - u[..., 2:3] * u)  # the lift's direction unbanked
    right = jnp.cross(u, up)
    bank = jnp.arctan2(jnp.sum(normal * right, -1), jnp.sum(normal * up, -1))
    horizontal2 = jnp.where(horizontal > 1e-12, horizontal**2, jnp.nan)
    turn_rate = (air[..., 0] * a[..., 1] - air[..., 1] * a[..., 0]) / horizontal2
    dynamic_pressure = (
        0.5 * airframe.air_density * jnp.where(airspeed > 1e-12, airspeed, jnp.nan) ** 2
    )
    lift_coefficient = airframe.mass * lift / (dynamic_pressure * airframe.wing_area)
    drag_coefficient = airframe.zero_lift_drag + airframe.induced_drag_factor * lift_coefficient**2
    drag = dynamic_pressure * airframe.wing_area * drag_coefficient / airframe.mass
    return FlightState(
        airspeed=airspeed,
        ground_speed=jnp.sqrt(jnp.sum(v**2, axis=-1)),
        flight_path_angle=jnp.where(
            airspeed > 1e-12, jnp.arctan2(air[..., 2], horizontal), jnp.nan
        ),
        heading=jnp.where(horizontal > 1e-12, jnp.arctan2(air[..., 1], air[..., 0]), jnp.nan),
        course=jnp.arctan2(v[..., 1], v[..., 0]),
        turn_rate=turn_rate,
        bank=bank,
        load_factor=lift / g,
        lift_coefficient=lift_coefficient,
        specific_thrust=along + drag,
    )


def along_paths(
    ctrl: ArrayLike,
    duration: ArrayLike,
    times: ArrayLike,
    *,
    wind: ArrayLike | None = None,
    airframe: Airframe = AEROSONDE,
) -> FlightState:
    """`point_mass` along Bézier paths flown in ``duration`` seconds, at ``times``.

    Args:
        ctrl: ``(..., n+1, d)`` control points (m), ``d`` 3 (or 2: level flight).
        duration: ``(...)`` or a scalar, the flight time ``T`` of each path (s).
        times: ``(k,)`` times in ``[0, 1]`` as fractions of ``T`` (the curve's
            parameter ``s``; the clock time is ``s T``).
        wind: steady wind (m/s), broadcastable to ``(..., 1, 3)``: ``(3,)`` for one
            wind, ``(..., 1, 3)`` for one per path; ``None``: still air.
        airframe: the `Airframe`.

    Returns:
        A `FlightState` of shape ``(..., k)``.
    """
    ctrl = _as_vector(ctrl, "ctrl")
    if ctrl.ndim < 2:
        raise ValueError(f"ctrl must have shape (..., n+1, d); got {ctrl.shape}.")
    wind = np.zeros(3) if wind is None else _as_vector(wind, "wind")
    return _along_paths(
        ctrl, jnp.asarray(duration, jnp.float64), jnp.asarray(times, jnp.float64), wind, airframe
    )


@jax.jit
def _along_paths(ctrl, duration, s, wind, airframe):
    velocity = bezier.evaluate(bezier.derivative(ctrl, 1, duration=duration), s)
    acceleration = bezier.evaluate(bezier.derivative(ctrl, 2, duration=duration), s)
    wind = jnp.broadcast_to(wind, jnp.broadcast_shapes(velocity.shape, wind.shape))
    return _coordinated_flight(velocity, acceleration, wind, airframe)
