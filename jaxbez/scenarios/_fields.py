"""The fields of a [`Scenario`][jaxbez.scenarios.Scenario] and its fixed control points."""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp

from jaxbez._types import Array

if TYPE_CHECKING:
    from jaxbez.scenarios._scenario import Scenario

_VEHICLE_FIELDS = ("start", "start_velocity", "final", "final_velocity")


_SCALAR_FIELDS = ("duration", "min_speed", "max_speed", "max_accel", "min_separation", "radius")


_DATA_FIELDS = (
    *_VEHICLE_FIELDS,
    "duration",
    "min_speed",
    "max_speed",
    "max_accel",
    "min_separation",
    "centre",
    "radius",
)


# Optional airframe limits, one value per scenario (``None``: the field is absent;
# NaN in a scenario: no limit there). Present ones are pytree leaves after the data
# fields; which are present is part of the static structure.
_LIMIT_FIELDS = ("max_climb_angle", "max_turn_rate", "max_load_factor")

# Each limit's open range of values (rad, rad/s, dimensionless).
_LIMIT_RANGES = {
    "max_climb_angle": (0.0, 1.5707963267948966),
    "max_turn_rate": (0.0, float("inf")),
    "max_load_factor": (1.0, float("inf")),
}


# Optional no-fly zones, ``Z`` per scenario (padded: NaN radius = no zone), all four
# fields present or none: a sphere (NaN floor and ceiling) or a vertical cylinder around
# the axis through ``zone_centre``'s x, y from ``zone_floor`` to ``zone_ceiling`` (m;
# -inf and +inf for no floor or ceiling).
_ZONE_FIELDS = ("zone_centre", "zone_radius", "zone_floor", "zone_ceiling")

_OPTIONAL_FIELDS = (*_LIMIT_FIELDS, *_ZONE_FIELDS)


def data_fields(s: Scenario) -> tuple[str, ...]:
    """The data fields of ``s`` in pytree order: the required ones, then the optional
    ones present (limits, zones)."""
    return (*_DATA_FIELDS, *s.optional)


def fixed_control_points(s: Scenario) -> Array:
    """The four fixed control points ``P0, P1, P(n-1), Pn`` of every path.

    ``P1 = p0 + (T/n) v0`` and ``P(n-1) = pf - (T/n) vf`` make the hodograph at the
    ends equal the given velocities exactly.

    Returns:
        ``(..., m, 4, d)`` control points in metres.
    """
    step = (s.duration / s.degree)[..., None, None]
    return jnp.stack(
        [s.start, s.start + step * s.start_velocity, s.final - step * s.final_velocity, s.final],
        axis=-2,
    )
