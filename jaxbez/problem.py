"""The constrained path problem of the paper's Section III: variables, cost, constraints.

Decision variables are the free interior control points ``P2 .. P(n-2)`` of every
vehicle, ``free (..., m, n-3, d)`` in metres; the four fixed points come from the
scenario ([`jaxbez.scenarios.fixed_control_points`][]). Every function is pure and
works for one scenario or a batch (scenario batch shape ``(...)`` matching ``free``'s
leading axes), under ``jit``, ``vmap`` and ``grad``.

Constraints are ``g(x) <= 0``, each row dimensionless (``docs/problem.md``):

=============  ===================================  ===================================
block          sampled (the paper, fmincon)          certified (holds for every tau)
=============  ===================================  ===================================
speed_min      ``1 - |v(tau_k)|^2 / f_min^2``        ``1 - c / f_min^2``, ``c`` the
                                                     Bernstein coefficients of
                                                     ``|v|^2`` on ``2**bound_depth``
                                                     pieces
speed_max      ``|v(tau_k)|^2 / f_max^2 - 1``        ``c / f_max^2 - 1``
accel          ``|a(tau_k)|^2 / s_max^2 - 1``        same with ``|a|^2``'s coefficients
airspace       ``|P_i - c|^2 / R^2 - 1`` for the free points (both modes)
climb          ``(cos^2 g z'^2 - sin^2 g h'^2) /     the same polynomial's Bernstein
               f_max^2``                             coefficients on ``2**bound_depth``
                                                     pieces (every airframe block)
turn_rate      ``(+-(x'y'' - y'x'') - w h'^2) /
               (w f_max^2)``, both signs
load_factor    ``(|a|^2 + 2 g a_z) / (n_max g)^2
               + 1 / n_max^2 - 1``
zones          ``1 - |P(tau_k) - c|^2 / r^2`` per       the Bernstein coefficients of
               zone (a cylinder: horizontal part)    ``|P - c|^2`` on the pieces
separation     ``1 - sep / E_min``                   ``1 - lower / E_min``
=============  ===================================  ===================================

The three airframe blocks (``docs/problem.md``, "Airframe limits") have rows only for
the limits a scenario has (`Scenario.limits`): ``g`` the climb limit
``max_climb_angle``, ``w`` the turn-rate limit ``max_turn_rate``, ``n_max`` the
load-factor limit ``max_load_factor``, ``h'^2 = x'^2 + y'^2``; their rows are ``-1``
in a scenario whose limit is NaN (no limit there). The zones block has ``Z`` groups of
rows per vehicle, one per zone (``-1`` for padding): a sphere's rows keep the path
``r`` from its centre, a vertical cylinder's its horizontal distance from the axis ``r``
over the cylinder's **whole vertical column** (its floor and ceiling are not used here:
a path that passes over or under a cylinder breaks these rows, though
[`jaxbez.verify`][] accepts it).

``sep`` is `jaxbez.distance.separation` (no error margin, like the paper's
polygon search) and ``lower`` is [`jaxbez.distance.certified_separation`][], a
proven lower bound of the path-to-path distance; one row per vehicle pair. For a
scenario with temporal separation (``scenario.separation == "temporal"``) the
distance is the vehicles' at one instant, ``|P_i(tau) - P_j(tau)|``: ``sep`` its
smallest value at the ``num_samples`` parameters, ``lower`` the square root of the
smallest Bernstein coefficient of ``|P_i - P_j|^2`` on ``2**separation_depth`` pieces
(`jaxbez.bezier.bounds`, a proven lower bound for every ``tau``).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier, distance
from jaxbez._checks import as_count, check_free
from jaxbez._numerics import safe_norm
from jaxbez._types import Array
from jaxbez.airframe import GRAVITY
from jaxbez.scenarios import Scenario, fixed_control_points

__all__ = [
    "BLOCKS",
    "Constraints",
    "constraints",
    "control_points",
    "free_points",
    "initial_guess",
    "objective",
]

BLOCKS = (
    "speed_min",
    "speed_max",
    "accel",
    "airspace",
    "climb",
    "turn_rate",
    "load_factor",
    "zones",
    "separation",
)


class Constraints(NamedTuple):
    """Constraint residuals ``g <= 0`` by block, each ``(..., rows)``, dimensionless."""

    speed_min: Array
    speed_max: Array
    accel: Array
    airspace: Array
    climb: Array
    turn_rate: Array
    load_factor: Array
    zones: Array
    separation: Array

    def flat(self) -> Array:
        """All rows in one ``(..., G)`` vector, blocks in the order of ``BLOCKS``."""
        return jnp.concatenate(list(self), axis=-1)

    def slices(self) -> dict[str, slice]:
        """Where each block sits in [`flat`][jaxbez.problem.Constraints.flat]."""
        out, start = {}, 0
        for name, block in zip(BLOCKS, self, strict=True):
            out[name] = slice(start, start + block.shape[-1])
            start += block.shape[-1]
        return out

    def worst(self) -> dict[str, Array]:
        """Largest residual of each block, ``(...)`` (``-inf`` for an empty block)."""
        return {
            name: jnp.max(block, axis=-1, initial=-jnp.inf)
            for name, block in zip(BLOCKS, self, strict=True)
        }


# ---------------------------------------------------------------- variables


def control_points(free: Array, scenario: Scenario) -> Array:
    """All control points from the free ones.

    Args:
        free: ``(..., m, n-3, d)`` interior control points ``P2 .. P(n-2)`` (m).
        scenario: the scenarios (batch shape ``(...)``).

    Returns:
        ``(..., m, n+1, d)`` control points ``P0 .. Pn`` in metres.
    """
    free = check_free(free, scenario)
    fixed = fixed_control_points(scenario)
    fixed = jnp.broadcast_to(fixed, (*free.shape[:-2], *fixed.shape[-2:]))
    return jnp.concatenate([fixed[..., :2, :], free, fixed[..., 2:, :]], axis=-2)


def free_points(ctrl: Array) -> Array:
    """Inverse of [`control_points`][jaxbez.problem.control_points]: ``(..., m, n+1, d)`` -> ``(...,
    m, n-3, d)``."""
    ctrl = jnp.asarray(ctrl, dtype=jnp.float64)
    if ctrl.ndim < 3 or ctrl.shape[-2] < 5:
        raise ValueError(f"ctrl must have shape (..., m, n+1, d) with n >= 4; got {ctrl.shape}.")
    return ctrl[..., 2:-2, :]


def _lateral(direction: Array) -> Array:
    """Unit horizontal left normal of unit vectors ``(..., d)`` (x for vertical ones)."""
    if direction.shape[-1] == 2:
        return jnp.stack([-direction[..., 1], direction[..., 0]], -1)
    horizontal = jnp.stack(
        [-direction[..., 1], direction[..., 0], jnp.zeros_like(direction[..., 0])], -1
    )
    norm = jnp.linalg.norm(horizontal, axis=-1, keepdims=True)
    fallback = jnp.broadcast_to(jnp.array([1.0, 0.0, 0.0]), horizontal.shape)
    return jnp.where(norm > 1e-9, horizontal / jnp.where(norm > 0, norm, 1.0), fallback)


def initial_guess(
    scenario: Scenario, kind: str = "45deg", *, key=None, spread: float = 1000.0
) -> Array:
    """Initial free control points.

    With ``c = P(n-1) - P1`` (length ``L``, unit ``u``) and the fractions
    ``f_k = k / (n-2)``, ``k = 1 .. n-3``, of the way from ``P1`` to ``P(n-1)``:

    * ``"line"`` -- the paper's first approach: ``P(k+1) = P1 + f_k c``, evenly along
      the line ``P1 -> P(n-1)``.
    * ``"45deg"`` -- the paper's second approach (used for its results): the line
      points pushed sideways by ``L min(f_k, 1 - f_k)`` along ``w``, the horizontal
      left normal of ``u``. The interior points then lie on the two equal sides of
      the right isosceles triangle on the base ``P1 P(n-1)``: the control polygon
      leaves ``P1`` and meets ``P(n-1)`` at 45 degrees to the line (for ``n = 5``,
      ``P2 = P1 + L/3 (u + w)`` and ``P3 = P1 + L/3 (2u + w)``).
    * ``"random"`` -- the line points plus independent Gaussian offsets of standard
      deviation ``spread`` metres per coordinate (needs ``key``).

    Args:
        scenario: the scenarios, batch shape ``(...)``.
        kind: ``"45deg"``, ``"line"`` or ``"random"``.
        key: a ``jax.random`` key (``"random"`` only).
        spread: standard deviation of the random offsets, metres.

    Returns:
        ``(..., m, n-3, d)`` free control points in metres.
    """
    if kind not in ("45deg", "line", "random"):
        raise ValueError(f"kind must be '45deg', 'line' or 'random'; got {kind!r}.")
    fixed = fixed_control_points(scenario)
    p1, pn1 = fixed[..., 1, :], fixed[..., 2, :]
    chord = pn1 - p1
    n = scenario.degree
    fractions = jnp.arange(1, n - 2) / (n - 2)  # (n-3,)
    line = p1[..., None, :] + fractions[:, None] * chord[..., None, :]
    if kind == "line":
        return line
    if kind == "random":
        if key is None:
            raise ValueError("initial_guess(kind='random') needs a jax.random key.")
        if not np.isfinite(spread) or spread < 0:
            raise ValueError(f"spread must be finite and >= 0 metres; got {spread}.")
        return line + spread * jax.random.normal(key, line.shape)
    length = jnp.linalg.norm(chord, axis=-1, keepdims=True)
    unit = chord / jnp.where(length > 0, length, 1.0)
    offset = length[..., None, :] * jnp.minimum(fractions, 1 - fractions)[:, None]
    return line + offset * _lateral(unit)[..., None, :]


# --------------------------------------------------------------------- cost


def objective(free: Array, scenario: Scenario, kind: str = "energy") -> Array:
    """Total path cost of each scenario (the paper's eq. 9, summed over vehicles).

    Args:
        free: ``(..., m, n-3, d)`` free control points (m).
        scenario: the scenarios.
        kind: ``"energy"`` -- ``sum_k integral_0^T |P_k'(tau)|^2 dtau`` in m^2/s, exact
            and quadratic in the control points (the default); or ``"length"`` --
            ``sum_k integral |P_k'| dtau``, the total arc length in metres.

    Returns:
        ``(...)`` costs.
    """
    ctrl = control_points(free, scenario)
    if kind == "energy":
        return jnp.sum(bezier.energy(ctrl, scenario.duration[..., None]), axis=-1)
    if kind == "length":
        return jnp.sum(bezier.arc_length(ctrl), axis=-1)
    raise ValueError(f"kind must be 'energy' or 'length'; got {kind!r}.")


# -------------------------------------------------------------- constraints


def _temporal_separation(ctrl: Array, mode: str, num_samples: int, depth: int) -> Array:
    """``(..., P)`` the distance of every vehicle pair at one instant: the smallest at
    ``num_samples`` parameters (sampled) or a certified lower bound (m)."""
    i, j = distance.pair_indices(ctrl.shape[-3])
    gap = ctrl[..., i, :, :] - ctrl[..., j, :, :]  # (..., P, n+1, d)
    if mode == "sampled":
        s = jnp.linspace(0.0, 1.0, num_samples)
        return jnp.min(safe_norm(bezier.evaluate(gap, s)), axis=-1)
    lower, _ = bezier.bounds(bezier.product(gap, gap), depth)
    positive = lower > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, lower, 1.0)), 0.0)


def _pieces(coeffs: Array, depth: int) -> Array:
    """``(..., N)`` Bernstein coefficients -> ``(..., 2**depth * N)``, every piece's."""
    sub = bezier.subdivide(coeffs[..., None], depth)[..., 0]
    return sub.reshape(*coeffs.shape[:-1], -1)


def _airframe_rows(velocity, accel, scenario: Scenario, num_samples: int, pieces) -> dict:
    """The climb, turn_rate and load_factor blocks, ``(..., m, rows)`` each (time units).

    ``velocity (..., m, n, 3)`` and ``accel (..., m, n-1, 3)`` are the hodographs in
    m/s and m/s^2; ``pieces`` bounds on subdivided pieces (certified) or ``None``
    (samples at ``num_samples`` parameters). A limit the scenario lacks has 0 rows.
    """
    empty = jnp.zeros((*velocity.shape[:-2], 0))
    rows = dict(climb=empty, turn_rate=empty, load_factor=empty)
    if not scenario.limits:
        return rows

    def limit(name):  # (..., 1, 1) and where it is NaN
        value = getattr(scenario, name)[..., None, None]
        return jnp.where(jnp.isnan(value), 1.0, value), jnp.isnan(value)

    if pieces is None:  # samples: products of values
        s = jnp.linspace(0.0, 1.0, num_samples)
        v, a = bezier.evaluate(velocity, s), bezier.evaluate(accel, s)  # (..., m, K, 3)
        horizontal2 = v[..., 0] ** 2 + v[..., 1] ** 2
        vertical2, cross = v[..., 2] ** 2, v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0]
        accel2, lift = jnp.sum(a**2, -1), a[..., 2]
    else:  # Bernstein coefficients, raised to one degree, then on each piece
        horizontal2 = bezier.product(velocity[..., :2], velocity[..., :2])  # degree 2n-2
        vertical2 = bezier.product(velocity[..., 2:], velocity[..., 2:])
        rotated = jnp.stack([accel[..., 1], -accel[..., 0]], axis=-1)
        cross = bezier.elevate(bezier.product(velocity[..., :2], rotated)[..., None], 1)[..., 0]
        accel2 = bezier.product(accel, accel)  # degree 2n-4
        lift = bezier.elevate(accel[..., 2:], accel.shape[-2] - 1)[..., 0]
        horizontal2, vertical2, cross, accel2, lift = map(
            pieces, (horizontal2, vertical2, cross, accel2, lift)
        )
    f_max2 = (scenario.max_speed**2)[..., None, None]
    if "max_climb_angle" in scenario.limits:
        gamma, none = limit("max_climb_angle")
        row = (jnp.cos(gamma) ** 2 * vertical2 - jnp.sin(gamma) ** 2 * horizontal2) / f_max2
        rows["climb"] = jnp.where(none, -1.0, row)
    if "max_turn_rate" in scenario.limits:
        omega, none = limit("max_turn_rate")
        row = (
            jnp.concatenate([cross, -cross], -1) / (omega * f_max2)
            - jnp.concatenate([horizontal2, horizontal2], -1) / f_max2
        )
        rows["turn_rate"] = jnp.where(none, -1.0, row)
    if "max_load_factor" in scenario.limits:
        n_max, none = limit("max_load_factor")
        scale = (n_max * GRAVITY) ** 2
        row = (accel2 + 2.0 * GRAVITY * lift) / scale + 1.0 / n_max**2 - 1.0
        rows["load_factor"] = jnp.where(none, -1.0, row)
    return rows


def zone_geometry(scenario: Scenario) -> tuple[Array, Array, Array, Array]:
    """``(centre (..., Z, 3), radius (..., Z), axes (..., Z, 3), real (..., Z))`` of the zones.

    ``axes`` weighs the coordinates of the squared distance (``1, 1, 1`` for a sphere,
    ``1, 1, 0`` for a cylinder); padding (``real`` False) gets a finite placeholder.
    """
    real = ~jnp.isnan(scenario.zone_radius)
    centre = jnp.where(real[..., None], scenario.zone_centre, 0.0)
    radius = jnp.where(real, scenario.zone_radius, 1.0)
    sphere = jnp.isnan(scenario.zone_floor) & jnp.isnan(scenario.zone_ceiling)
    axes = jnp.stack([jnp.ones_like(radius), jnp.ones_like(radius), sphere * 1.0], axis=-1)
    return centre, radius, axes, real


def _zone_rows(ctrl: Array, scenario: Scenario, num_samples: int, pieces) -> Array:
    """``(..., m, Z rows)``: ``1 - |P - c|^2 / r^2`` per zone (``-1`` for padding)."""
    if not scenario.num_zones:
        return jnp.zeros((*ctrl.shape[:-2], 0))
    centre, radius, axes, real = zone_geometry(scenario)
    centre, axes = centre[..., None, :, None, :], jnp.sqrt(axes)[..., None, :, None, :]
    if pieces is None:
        s = jnp.linspace(0.0, 1.0, num_samples)
        points = bezier.evaluate(ctrl, s)[..., None, :, :]  # (..., m, 1, K, 3)
        distance2 = jnp.sum(((points - centre) * axes) ** 2, -1)  # (..., m, Z, K)
    else:
        offset = (ctrl[..., None, :, :] - centre) * axes  # (..., m, Z, n+1, 3)
        distance2 = pieces(bezier.product(offset, offset))
    rows = 1.0 - distance2 / (radius**2)[..., None, :, None]
    rows = jnp.where(real[..., None, :, None], rows, -1.0)
    return rows.reshape(*rows.shape[:-2], -1)


def _flatten_rows(x: Array, batch_ndim: int) -> Array:
    return x.reshape(*x.shape[:batch_ndim], -1)


def constraints(
    free: Array,
    scenario: Scenario,
    mode: str = "certified",
    *,
    num_samples: int = 32,
    bound_depth: int = 2,
    separation_depth: int = 3,
    separation_keep: int | None = None,
    include_separation: bool = True,
) -> Constraints:
    """Every constraint of the problem as dimensionless residuals ``g <= 0``.

    Args:
        free: ``(..., m, n-3, d)`` free control points (m).
        scenario: the scenarios (batch shape ``(...)``).
        mode: ``"sampled"`` -- speed and acceleration at ``num_samples`` equally
            spaced parameters (ends included), separation as estimated without an
            error margin: what the paper enforced; or ``"certified"`` -- ``g <= 0``
            implies the constraint for every ``tau``: speed^2 and accel^2 through the
            Bernstein coefficients of ``2**bound_depth`` pieces, separation through
            its certified lower bound.
        num_samples: samples per path (sampled mode).
        bound_depth: subdivision depth of the Bernstein bounds (certified mode).
        separation_depth: subdivision depth of the separation estimate or bound.
        separation_keep: certified mode and spatial separation only: ``None``
            evaluates every segment pair
            ([`jaxbez.distance.certified_separation`][]); an int evaluates exactly
            only the ``separation_keep`` closest piece pairs
            ([`jaxbez.distance.pruned_certified_separation`][]), still a proven
            bound, which makes fine depths affordable.
        include_separation: ``False`` leaves the separation block empty (0 rows),
            for callers that bring their own (the solver's in-loop distance).

    Returns:
        [`Constraints`][jaxbez.problem.Constraints] with blocks of ``(..., rows)``: speed_min,
        speed_max and accel have ``m K`` rows (sampled, ``K = num_samples``) or ``m 2**bound_depth
        (2n-1)``, ``m 2**bound_depth (2n-3)`` rows (certified); airspace ``m (n-3)``; climb,
        turn_rate and load_factor ``m K``, ``2 m K``, ``m K`` (sampled) or ``m 2**bound_depth
        (2n-1)``, twice that, ``m 2**bound_depth (2n-3)`` (certified) where the scenario has the
        limit, else 0; zones ``m Z K`` or ``m Z 2**bound_depth (2n+1)``; separation ``m (m-1) /
        2``.
    """
    if mode not in ("sampled", "certified"):
        raise ValueError(f"mode must be 'sampled' or 'certified'; got {mode!r}.")
    if mode == "sampled":
        num_samples = as_count(num_samples, "num_samples", 2)
    else:
        bound_depth = as_count(bound_depth, "bound_depth", 0, 8)
    separation_depth = as_count(separation_depth, "separation_depth", 0)
    if separation_keep is not None:
        separation_keep = as_count(separation_keep, "separation_keep", 1)
        if scenario.separation == "temporal":
            raise ValueError("separation_keep is for spatial separation; this is temporal.")
    return _constraints(
        check_free(free, scenario),
        scenario,
        mode,
        num_samples=num_samples,
        bound_depth=bound_depth,
        separation_depth=separation_depth,
        separation_keep=separation_keep,
        include_separation=bool(include_separation),
    )


# One compiled function per mode and options: evaluated eagerly, these few hundred
# small operations would each be dispatched (and compiled) on their own.
@functools.partial(
    jax.jit,
    static_argnames=(
        "mode",
        "num_samples",
        "bound_depth",
        "separation_depth",
        "separation_keep",
        "include_separation",
    ),
)
def _constraints(
    free: Array,
    scenario: Scenario,
    mode: str,
    *,
    num_samples: int,
    bound_depth: int,
    separation_depth: int,
    separation_keep: int | None,
    include_separation: bool,
) -> Constraints:
    ctrl = control_points(free, scenario)
    batch_ndim = ctrl.ndim - 3
    duration = scenario.duration[..., None]  # one per vehicle
    velocity = bezier.derivative(ctrl, 1, duration)  # (..., m, n, d)
    accel = bezier.derivative(ctrl, 2, duration)  # (..., m, n-1, d)
    f_min2 = (scenario.min_speed**2)[..., None, None]
    f_max2 = (scenario.max_speed**2)[..., None, None]
    s_max2 = (scenario.max_accel**2)[..., None, None]

    if mode == "sampled":
        s = jnp.linspace(0.0, 1.0, num_samples)
        speed2 = jnp.sum(bezier.evaluate(velocity, s) ** 2, -1)  # (..., m, K)
        accel2 = jnp.sum(bezier.evaluate(accel, s) ** 2, -1)
    else:
        depth = bound_depth

        speed2 = _pieces(bezier.product(velocity, velocity), depth)
        accel2 = _pieces(bezier.product(accel, accel), depth)

    rows = dict(
        speed_min=1.0 - speed2 / f_min2,
        speed_max=speed2 / f_max2 - 1.0,
        accel=accel2 / s_max2 - 1.0,
    )
    centre = scenario.centre[..., None, None, :]
    radius2 = (scenario.radius**2)[..., None, None]
    free_ctrl = ctrl[..., 2:-2, :]
    rows["airspace"] = jnp.sum((free_ctrl - centre) ** 2, -1) / radius2 - 1.0
    pieces = None if mode == "sampled" else functools.partial(_pieces, depth=bound_depth)
    rows.update(_airframe_rows(velocity, accel, scenario, num_samples, pieces))
    rows["zones"] = _zone_rows(ctrl, scenario, num_samples, pieces)
    rows = {name: _flatten_rows(value, batch_ndim) for name, value in rows.items()}

    if scenario.num_vehicles >= 2 and include_separation:
        if scenario.separation == "temporal":
            sep = _temporal_separation(ctrl, mode, num_samples, separation_depth)
        elif mode == "sampled":
            sep, _ = distance.pairwise_separation(ctrl, depth=separation_depth)
        elif separation_keep is None:
            sep = distance.pairwise_certified_separation(ctrl, depth=separation_depth)
        else:
            i, j = distance.pair_indices(scenario.num_vehicles)
            sep = distance.pruned_certified_separation(
                ctrl[..., i, :, :],
                ctrl[..., j, :, :],
                depth=separation_depth,
                keep=separation_keep,
            )
        rows["separation"] = 1.0 - sep / scenario.min_separation[..., None]
    else:
        rows["separation"] = jnp.zeros((*ctrl.shape[:batch_ndim], 0))
    return Constraints(**rows)
