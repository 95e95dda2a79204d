"""The autopilot and the point mass it commands: the tracking law, the clipped commands
(thrust, load factor, bank) and the acceleration they give in the true air.

Each vehicle is the point mass of `jaxbez.dynamics.point_mass`, commanded by thrust, load
factor and bank within its limits; its autopilot tracks the planned path by dynamic
inversion with feedback on the position and velocity errors (``docs/dynamics.md``).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from jaxbez.dynamics._inverse import _concrete_number

__all__ = ["Autopilot"]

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


def _commands(p, v, reference, wind_estimate, autopilot, airframe):
    """Thrust per mass, load factor, bank (clipped; as its cosine and sine) and whether
    any was clipped, to track ``reference = (p_ref, v_ref, a_ref)``."""
    p_ref, v_ref, a_ref = reference
    command = a_ref + autopilot.velocity_gain * (v_ref - v) + autopilot.position_gain * (p_ref - p)
    u, up, airspeed = _frame(v - wind_estimate)
    force = command + airframe.gravity * _UP
    along = force @ u
    normal = force - along * u
    lift_up, lift_side = normal @ up, normal @ jnp.cross(u, up)
    lift = jnp.sqrt(lift_up**2 + lift_side**2)
    load = lift / airframe.gravity
    thrust = along + _drag(airspeed, load, airframe)
    # The bank atan2(lift_side, lift_up) clipped to +-max_bank, without the arctangent.
    cos_max, sin_max = jnp.cos(autopilot.max_bank), jnp.sin(autopilot.max_bank)
    over = lift_up < lift * cos_max
    safe = jnp.where(lift > 0.0, lift, 1.0)
    bank = (
        jnp.where(over, cos_max, jnp.where(lift > 0.0, lift_up / safe, 1.0)),
        jnp.where(over, jnp.where(lift_side < 0.0, -sin_max, sin_max), lift_side / safe),
    )
    clipped = (
        over
        | (load > autopilot.max_load_factor)
        | (thrust < autopilot.min_specific_thrust)
        | (thrust > autopilot.max_specific_thrust)
    )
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
    """The point mass's acceleration (m/s^2) in the true wind under these commands, the
    bank as its ``(cosine, sine)``."""
    u, up, airspeed = _frame(v - wind)
    lift_direction = bank[0] * up + bank[1] * jnp.cross(u, up)
    along = thrust - _drag(airspeed, load, airframe)
    return along * u + load * airframe.gravity * lift_direction - airframe.gravity * _UP
