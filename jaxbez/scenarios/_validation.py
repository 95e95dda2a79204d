"""The physical conditions of a scenario: `validate` on the host, `is_valid` traced."""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp
import numpy as np

from jaxbez._types import Array
from jaxbez.scenarios._fields import (
    _DATA_FIELDS,
    _LIMIT_RANGES,
    _SCALAR_FIELDS,
    _VEHICLE_FIELDS,
    fixed_control_points,
)

if TYPE_CHECKING:
    from jaxbez.scenarios._scenario import Scenario


def _where(mask: np.ndarray, batch: tuple[int, ...]) -> str:
    """'scenario (i, j)' for the first True entry of a batch-shaped (or longer) mask."""
    flat = int(np.flatnonzero(mask.reshape(-1))[0])
    index = np.unravel_index(flat, mask.shape)
    scenario = index[: len(batch)]
    rest = index[len(batch) :]
    label = f"scenario {scenario[0] if len(scenario) == 1 else tuple(int(i) for i in scenario)}"
    if len(batch) == 0:
        label = "the scenario"
    if rest:
        label += f", vehicle {int(rest[0])}"
    return label


def validate(s: Scenario) -> None:
    """Checks every physical condition of a scenario on the host.

    Raises:
        ValueError: naming the field and the first offending scenario (and vehicle):
            non-finite values; non-positive duration, limits or radius;
            ``min_speed >= max_speed``; boundary speeds outside
            ``[min_speed, max_speed]``; fixed control points outside the airspace;
            an airframe limit outside its range (``max_climb_angle`` in ``(0, pi/2)``
            rad, ``max_turn_rate > 0`` rad/s, ``max_load_factor > 1``; NaN is no
            limit). A boundary velocity steeper than the climb limit is not an error
            but a proven infeasibility ([`jaxbez.feasibility`][]). Zones: a radius
            that is not NaN (padding) or finite and ``> 0``, a centre that is not
            finite, a floor and ceiling that are neither both NaN (a sphere) nor
            ``floor < ceiling``, a zone that does not reach into the airspace. A
            start or final point inside a zone is a proven infeasibility too.
    """
    batch = tuple(s.duration.shape)
    values = {name: np.asarray(getattr(s, name)) for name in _DATA_FIELDS}
    for name, value in values.items():
        bad = ~np.isfinite(value)
        if bad.any():
            where = _where(bad.any(-1) if name == "centre" else bad, batch)
            raise ValueError(f"{name} is not finite in {where}.")
    for name in s.limits:
        value = np.asarray(getattr(s, name))
        low, high = _LIMIT_RANGES[name]
        bad = ~np.isnan(value) & ~((value > low) & (value < high))
        if bad.any():
            rule = f"in ({low:.6g}, {high:.6g})" if np.isfinite(high) else f"finite and > {low:g}"
            raise ValueError(
                f"{name} must be {rule} or NaN (no limit); {_where(bad, batch)} has "
                f"{value[bad][0]}."
            )
    for name in _SCALAR_FIELDS:
        bad = values[name] <= 0
        if bad.any():
            raise ValueError(
                f"{name} must be > 0; {_where(bad, batch)} has {values[name][bad][0]}."
            )
    bad = values["min_speed"] >= values["max_speed"]
    if bad.any():
        raise ValueError(
            f"min_speed must be < max_speed; {_where(bad, batch)} has "
            f"{values['min_speed'][bad][0]} >= {values['max_speed'][bad][0]} m/s."
        )
    lo, hi = values["min_speed"][..., None], values["max_speed"][..., None]
    for name in ("start_velocity", "final_velocity"):
        speed = np.linalg.norm(values[name], axis=-1)
        bad = (speed < lo * (1 - 1e-12)) | (speed > hi * (1 + 1e-12))
        if bad.any():
            raise ValueError(
                f"{name} speed must lie in [min_speed, max_speed]; {_where(bad, batch)} "
                f"flies at {speed[bad][0]:.6g} m/s."
            )
    if s.num_zones:
        _check_zones(s, batch)
    _check_precision(values, s.degree, batch)
    fixed = np.asarray(fixed_control_points(s))  # (..., m, 4, d)
    distance = np.linalg.norm(fixed - values["centre"][..., None, None, :], axis=-1)
    outside = distance > values["radius"][..., None, None] * (1 + 1e-12)
    if outside.any():
        where = _where(outside.any(-1), batch)
        first = np.unravel_index(int(np.flatnonzero(outside.reshape(-1))[0]), outside.shape)
        k = int(first[-1])
        label = ("P0", "P1", f"P{s.degree - 1}", f"P{s.degree}")[k]
        raise ValueError(
            f"fixed control point {label} lies outside the airspace (radius "
            f"{values['radius'][first[:-2]]:.6g} m) in {where}: start/final positions and "
            f"velocities put it {distance[first]:.6g} m from the centre."
        )


def is_valid(s: Scenario) -> Array:
    """Whether each scenario meets the physical conditions of `validate`, traceable.

    The same conditions (finite values, positive duration, limits and radius,
    ``min_speed < max_speed``, boundary speeds within them, the fixed control points
    inside the airspace, airframe limits in range or NaN) as a ``batch_shape`` bool
    array instead of an error, for code that may meet a Scenario built without
    validation (by a JAX transformation, or from a pytree's leaves): the solver does
    not attempt an invalid scenario and its certified check never accepts one. The
    float64 precision check of the end velocities is not repeated.
    """
    finite = [jnp.isfinite(getattr(s, name)) for name in _DATA_FIELDS]
    ok = jnp.all(finite[_DATA_FIELDS.index("centre")], axis=-1)
    for name, f in zip(_DATA_FIELDS, finite, strict=True):
        if name in _VEHICLE_FIELDS:
            ok &= jnp.all(f, axis=(-2, -1))
        elif name != "centre":
            ok &= f
    for name in _SCALAR_FIELDS:
        ok &= getattr(s, name) > 0
    ok &= s.min_speed < s.max_speed
    lo, hi = s.min_speed[..., None], s.max_speed[..., None]
    for name in ("start_velocity", "final_velocity"):
        speed = jnp.linalg.norm(getattr(s, name), axis=-1)
        ok &= jnp.all((speed >= lo * (1 - 1e-12)) & (speed <= hi * (1 + 1e-12)), axis=-1)
    distance = jnp.linalg.norm(fixed_control_points(s) - s.centre[..., None, None, :], axis=-1)
    ok &= jnp.all(distance <= s.radius[..., None, None] * (1 + 1e-12), axis=(-2, -1))
    for name in s.limits:
        value = getattr(s, name)
        low, high = _LIMIT_RANGES[name]
        ok &= jnp.isnan(value) | ((value > low) & (value < high))
    if s.num_zones:
        for holds in _zone_conditions(s, jnp).values():
            ok &= jnp.all(holds, axis=-1)
    return ok


def _zone_conditions(s: Scenario, xp) -> dict[str, Array]:
    """Each zone condition of `validate`, ``(..., Z)`` bool (True: holds), in ``xp``."""
    centre, radius = xp.asarray(s.zone_centre), xp.asarray(s.zone_radius)
    floor, ceiling = xp.asarray(s.zone_floor), xp.asarray(s.zone_ceiling)
    real = ~xp.isnan(radius)
    sphere = xp.isnan(floor) & xp.isnan(ceiling)
    space, big = xp.asarray(s.centre)[..., None, :], xp.asarray(s.radius)[..., None]
    gap = centre - space
    horizontal = xp.sqrt(gap[..., 0] ** 2 + gap[..., 1] ** 2)
    reach_sphere = xp.sqrt(horizontal**2 + gap[..., 2] ** 2) < big + radius
    reach_cylinder = (
        (horizontal < big + radius)
        & (floor < space[..., 2] + big)
        & (ceiling > space[..., 2] - big)
    )
    with np.errstate(invalid="ignore"):
        return {
            "zone_radius must be NaN (no zone) or finite and > 0": ~real
            | (xp.isfinite(radius) & (radius > 0)),
            "zone_centre must be finite": ~real | xp.all(xp.isfinite(centre), axis=-1),
            "zone_floor and zone_ceiling must be both NaN (a sphere) or floor < ceiling "
            "(-inf, +inf: none)": ~real | sphere | (floor < ceiling),
            "the zone must reach into the airspace": ~real
            | xp.where(sphere, reach_sphere, reach_cylinder),
        }


def _check_zones(s: Scenario, batch: tuple[int, ...]) -> None:
    for rule, holds in _zone_conditions(s, np).items():
        if not holds.all():
            where = _where(~holds, batch).replace("vehicle", "zone")
            raise ValueError(f"{rule}; {where} breaks it.")


def _check_precision(values: dict, degree: int, batch: tuple[int, ...]) -> None:
    """The end velocities must survive ``P1 = p0 + (T/n) v0`` in float64.

    Positions far from the origin (1e15 m and more for a 20 m/s, 400 s path) leave
    too few bits for the velocity's offset: ``P1 - P0`` would no longer be ``(T/n) v0``.
    """
    step = (values["duration"] / degree)[..., None]
    for position, velocity in (("start", "start_velocity"), ("final", "final_velocity")):
        offset = step * np.linalg.norm(values[velocity], axis=-1)
        magnitude = np.max(np.abs(values[position]), axis=-1)
        lost = magnitude * 1e-10 > offset  # fewer than ~6 significant digits of the offset
        if lost.any():
            raise ValueError(
                f"{position} is too large for its velocity to be represented in float64 in "
                f"{_where(lost, batch)}: |{position}| = {magnitude[lost][0]:.3g} m against an "
                f"offset (T/n)|{velocity}| = {offset[lost][0]:.3g} m. Move the origin "
                "(centre) near the scenario."
            )
