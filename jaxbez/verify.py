"""An independent certified check of paths: what counts as a success.

[`verify`][jaxbez.verify.verify] re-derives every constraint of the problem from the scenario and
the control points alone. It does not import [`jaxbez.problem`][] (nor the solver), so that a bug in
the solver's constraint code cannot hide behind the same bug in the check (``shared/DESIGN.md``).
Every bound holds for **every** ``tau``:

==============  =================================================================
constraint      check (``margin >= 0`` passes; dimensionless unless noted)
==============  =================================================================
boundary        the path's end points and end velocities (hodograph at ``s = 0, 1``)
                equal the scenario's ``start, final, start_velocity,
                final_velocity``; ``boundary_error`` in metres and m/s
speed_min       ``lower(|v|^2) / f_min^2 - 1``, ``lower`` a certified Bernstein
                range bound of ``|v|^2`` on ``2**bound_depth`` pieces
speed_max       ``1 - upper(|v|^2) / f_max^2``
accel           ``1 - upper(|a|^2) / s_max^2``
airspace        ``1 - max_i |P_i - c|^2 / R^2`` over **all** control points (the
                convex hull then lies in the sphere)
climb,          the airframe limits a scenario has (`Scenario.limits`):
turn_rate,      [`jaxbez.airframe.airframe_margins`][] of the paths at
load_factor     ``bound_depth`` (its own derivation from ``bezier.product``); ``+inf``
                where the scenario has no such limit
zones           per zone, over the ``2**bound_depth`` pieces of each path: a sphere's
                ``sqrt(lower(|P - c|^2)) / r - 1``; a cylinder's largest of its
                horizontal ``sqrt(lower) / r - 1``, ``(floor - max z) / r`` and ``(min
                z - ceiling) / r`` (the piece's control points bound ``z``): over,
                under or beside it; ``+inf`` without zones
separation      ``lower / E_min - 1``, ``lower`` the branch-and-bound certified
                minimum path-to-path distance of every pair
                ([`jaxbez.distance.min_distance`][]); for a scenario with temporal
                separation, the certified smallest distance of every pair at one
                instant ([`jaxbez.distance.closest_approach`][]: the Bernstein
                coefficients of ``|P_i - P_j|^2`` at ``2**temporal_depth`` pieces)
==============  =================================================================
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier, distance
from jaxbez._checks import as_count
from jaxbez._types import Array
from jaxbez.airframe import airframe_margins
from jaxbez.scenarios import Scenario, check_batch

__all__ = ["MARGINS", "Verification", "verify"]

MARGINS = (
    "speed_min",
    "speed_max",
    "accel",
    "airspace",
    "separation",
    "climb",
    "turn_rate",
    "load_factor",
    "zones",
)
_LIMITS = ("duration", "min_speed", "max_speed", "max_accel", "min_separation", "radius")


class Verification(NamedTuple):
    """Per-scenario margins of [`verify`][jaxbez.verify.verify]; every field has the batch shape
    ``(B,)``.

    Attributes:
        boundary_error: largest deviation of the end points (m) or end velocities
            (m/s) from the scenario's.
        speed_min, speed_max, accel, airspace, separation: the worst margin of each
            constraint over vehicles (pairs) and ``tau`` (dimensionless, ``>= 0``
            holds; ``+inf`` for separation with one vehicle).
        min_separation: certified lower bound of the smallest path-to-path
            distance (m), or for temporal separation of the smallest distance of two
            vehicles at one instant.
        climb, turn_rate, load_factor: the worst margin of each airframe limit over
            vehicles ([`jaxbez.airframe.AirframeMargins`][]); ``+inf`` where the
            scenario has no such limit (the field absent, or NaN in that scenario).
        zones: the worst margin over vehicles and zones (``>= 0``: every path keeps
            out of every zone for every ``tau``); ``+inf`` without zones.
        passed: bool, every margin ``>= -tol`` and ``boundary_error <= boundary_tol``
            (and the scenario's limits positive, ``min_speed < max_speed``: a scenario
            built without validation can break them).
    """

    boundary_error: Array
    speed_min: Array
    speed_max: Array
    accel: Array
    airspace: Array
    separation: Array
    min_separation: Array
    passed: Array
    climb: Array | None = None
    turn_rate: Array | None = None
    load_factor: Array | None = None
    zones: Array | None = None

    def worst(self) -> tuple[Array, Array]:
        """``(name index (B,), margin (B,))`` of each scenario's tightest constraint."""
        present = [getattr(self, name) for name in MARGINS]
        margins = jnp.stack([m for m in present if m is not None], axis=-1)
        return jnp.argmin(margins, axis=-1), jnp.min(margins, axis=-1)


def verify(
    scenarios: Scenario,
    ctrl: Array,
    *,
    tol: float = 0.0,
    boundary_tol: float = 1e-6,
    bound_depth: int = 4,
    distance_tol: float = 1e-3,
    temporal_depth: int = 20,
) -> Verification:
    """Certified check of paths ``ctrl`` against their scenarios.

    Args:
        scenarios: batch shape ``(B,)``.
        ctrl: ``(B, m, n+1, d)`` control points (m), the scenarios' degree.
        tol: allowed violation of each dimensionless margin (default 0: exact).
        boundary_tol: allowed boundary error (m and m/s), for float64 rounding.
        bound_depth: subdivision depth of the Bernstein range bounds.
        distance_tol: tolerance (m) of the branch-and-bound distance (its lower
            bound is certified whatever the tolerance; a looser one only costs
            margin).
        temporal_depth: subdivision depth of the temporal separation's bound, an
            int in ``[0, 20]`` (its excess over the true distance shrinks like
            ``4**-depth``; the bound is certified at every depth).

    Returns:
        [`Verification`][jaxbez.verify.Verification].

    Raises:
        TypeError: ``scenarios`` is not a Scenario.
        ValueError: shapes that do not match the scenarios.
    """
    check_batch(scenarios)
    ctrl = jnp.asarray(ctrl, jnp.float64)
    expected = (*scenarios.batch_shape, scenarios.num_vehicles, scenarios.degree + 1, scenarios.dim)
    if ctrl.shape != expected:
        raise ValueError(f"ctrl must have shape (B, m, n+1, d) = {expected}; got {ctrl.shape}.")
    for name, value in dict(tol=tol, boundary_tol=boundary_tol, distance_tol=distance_tol).items():
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0; got {value}.")
    if distance_tol <= 0:
        raise ValueError(f"distance_tol must be > 0; got {distance_tol}.")
    bound_depth = as_count(bound_depth, "bound_depth", 0, 12)
    margins = _margins(ctrl, scenarios, bound_depth)
    temporal_depth = as_count(temporal_depth, "temporal_depth", 0, 20)
    if scenarios.num_vehicles >= 2 and scenarios.separation == "temporal":
        found = distance.pairwise_closest_approach(ctrl, depth=temporal_depth)
        min_separation = jnp.min(found.lower, axis=-1)
        separation = min_separation / scenarios.min_separation - 1.0
    elif scenarios.num_vehicles >= 2:
        i, j = distance.pair_indices(scenarios.num_vehicles)
        found = distance.min_distance(ctrl[:, i], ctrl[:, j], tol=distance_tol)
        min_separation = jnp.min(found.lower, axis=-1)
        separation = min_separation / scenarios.min_separation - 1.0
    else:
        min_separation = jnp.full(scenarios.batch_shape, jnp.inf)
        separation = min_separation
    finite = jnp.all(jnp.isfinite(ctrl), axis=(-3, -2, -1))
    boundary_error, speed_min, speed_max, accel, airspace = (
        jnp.where(finite, x, jnp.inf if k == 0 else -jnp.inf) for k, x in enumerate(margins)
    )
    separation = jnp.where(finite & ~jnp.isnan(separation), separation, -jnp.inf)
    # Squared margins cannot see a limit's sign: a scenario built without validation
    # (a negative radius, min_speed >= max_speed) never passes.
    limits = [getattr(scenarios, name) for name in _LIMITS]
    sound = jnp.all(jnp.stack(limits) > 0, axis=0) & (scenarios.min_speed < scenarios.max_speed)
    airframe = _airframe(ctrl, scenarios, finite, bound_depth)
    zones = _zones(ctrl, scenarios, bound_depth)
    zones = jnp.where(finite & ~jnp.isnan(zones), zones, -jnp.inf)
    passed = (
        sound
        & (boundary_error <= boundary_tol)
        & (jnp.minimum(jnp.minimum(speed_min, speed_max), jnp.minimum(accel, airspace)) >= -tol)
        & (separation >= -tol)
        & jnp.all(jnp.stack([m >= -tol for m in airframe]), axis=0)
        & (zones >= -tol)
    )
    return Verification(
        boundary_error,
        speed_min,
        speed_max,
        accel,
        airspace,
        separation,
        min_separation,
        passed,
        *airframe,
        zones,
    )


@functools.partial(jax.jit, static_argnums=2)
def _zones(ctrl, s: Scenario, depth: int) -> Array:
    """``(B,)`` the worst zone margin over vehicles and zones (``+inf`` without zones)."""
    if not s.num_zones:
        return jnp.full(s.batch_shape, jnp.inf)
    real = ~jnp.isnan(s.zone_radius)  # (B, Z)
    centre = jnp.where(real[..., None], s.zone_centre, 0.0)[:, None, :, None, None, :]
    radius = jnp.where(real, s.zone_radius, 1.0)[:, None, :, None]  # (B, 1, Z, 1)
    floor, ceiling = s.zone_floor[:, None, :, None], s.zone_ceiling[:, None, :, None]
    pieces = bezier.subdivide(ctrl, depth)[:, :, None]  # (B, m, 1, P, n+1, 3)
    offset = pieces - centre  # (B, m, Z, P, n+1, 3)

    def clearance(part):  # sqrt of a certified lower bound of |part|^2, per piece
        lower, _ = bezier.bounds(bezier.product(part, part), 0)
        return jnp.sqrt(jnp.maximum(lower, 0.0))

    sphere = clearance(offset) / radius - 1.0
    beside = clearance(offset[..., :2]) / radius - 1.0
    height = pieces[..., 2]  # (B, m, 1, P, n+1): the control points bound z on the piece
    over = (jnp.min(height, axis=-1) - ceiling) / radius
    under = (floor - jnp.max(height, axis=-1)) / radius
    is_sphere = jnp.isnan(floor) & jnp.isnan(ceiling)
    cylinder = jnp.maximum(
        beside, jnp.maximum(jnp.nan_to_num(over, nan=-jnp.inf), jnp.nan_to_num(under, nan=-jnp.inf))
    )
    margin = jnp.min(jnp.where(is_sphere, sphere, cylinder), axis=-1)  # (B, m, Z)
    margin = jnp.where(real[:, None], margin, jnp.inf)
    return jnp.min(margin, axis=(-2, -1))


def _airframe(ctrl, s: Scenario, finite, depth: int) -> tuple[Array, Array, Array]:
    """The worst margin of each airframe limit over vehicles, ``(B,)`` each."""
    unlimited = jnp.full(s.batch_shape, jnp.inf)
    if not s.limits:
        return unlimited, unlimited, unlimited
    given = {name: getattr(s, name) for name in s.limits}
    # NaN (no limit in that scenario): measured against a placeholder, reported +inf.
    placeholders = dict(max_climb_angle=0.5, max_turn_rate=1.0, max_load_factor=2.0)
    limits = {
        name: jnp.where(jnp.isnan(value), placeholders[name], value)[:, None]
        for name, value in given.items()
    }
    margins = airframe_margins(ctrl, s.duration[:, None], depth=depth, **limits)
    out = []
    names = ("max_climb_angle", "max_turn_rate", "max_load_factor")
    for name, margin in zip(names, margins, strict=True):
        worst = jnp.min(margin, axis=-1)
        worst = jnp.where(finite, worst, -jnp.inf)
        out.append(jnp.where(jnp.isnan(given[name]), jnp.inf, worst) if name in given else worst)
    return tuple(out)


@functools.partial(jax.jit, static_argnums=2)
def _margins(ctrl, s: Scenario, depth: int):
    """``(boundary_error, speed_min, speed_max, accel, airspace)``, each ``(B,)``."""
    duration = s.duration[:, None]
    velocity = bezier.derivative(ctrl, 1, duration)  # (B, m, n, d)
    accel = bezier.derivative(ctrl, 2, duration)
    ends = jnp.array([0.0, 1.0])
    position, end_velocity = bezier.evaluate(ctrl, ends), bezier.evaluate(velocity, ends)
    boundary_error = jnp.max(
        jnp.stack(
            [
                jnp.linalg.norm(position[..., 0, :] - s.start, axis=-1),
                jnp.linalg.norm(position[..., 1, :] - s.final, axis=-1),
                jnp.linalg.norm(end_velocity[..., 0, :] - s.start_velocity, axis=-1),
                jnp.linalg.norm(end_velocity[..., 1, :] - s.final_velocity, axis=-1),
            ]
        ),
        axis=(0, 2),
    )
    speed_lo, speed_hi = bezier.bounds(bezier.product(velocity, velocity), depth)  # (B, m)
    _, accel_hi = bezier.bounds(bezier.product(accel, accel), depth)
    speed_min = jnp.min(speed_lo, axis=-1) / s.min_speed**2 - 1.0
    speed_max = 1.0 - jnp.max(speed_hi, axis=-1) / s.max_speed**2
    accel_margin = 1.0 - jnp.max(accel_hi, axis=-1) / s.max_accel**2
    reach = jnp.sum((ctrl - s.centre[:, None, None, :]) ** 2, axis=-1)
    airspace = 1.0 - jnp.max(reach, axis=(-2, -1)) / s.radius**2
    return boundary_error, speed_min, speed_max, accel_margin, airspace
