"""Proofs that a scenario is infeasible, from its data alone (no solve).

* [`clearance_bound`][jaxbez.feasibility.clearance_bound] -- an upper bound on the separation that
  any paths within the acceleration bound can reach, from the end positions and velocities; below
  ``E_min`` the scenario is infeasible by construction. The solver screens every batch with it
  ([`jaxbez.SolverConfig`][]'s ``screen``);
* [`kinematic_bound`][jaxbez.feasibility.kinematic_bound] -- a linear relaxation of each vehicle's
  speed and acceleration budget; above 1 no path of that vehicle meets its bound;
* [`proven_infeasible`][jaxbez.feasibility.proven_infeasible] -- either proof holds;
* [`end_climb_margin`][jaxbez.feasibility.end_climb_margin] -- a scenario with a climb-angle limit
  (``max_climb_angle``) whose start or final velocity is steeper than it is infeasible: the path's
  velocity at its ends is that velocity. The solver's screen uses it too;
* [`zone_end_margin`][jaxbez.feasibility.zone_end_margin] -- a start or final point inside a no-fly
  zone: every path of the scenario passes through it. The solver's screen uses it too;
* [`zone_cut_margin`][jaxbez.feasibility.zone_cut_margin] -- a zone that every path within the
  acceleration bound enters, near an end: the bound at the ends pins the first and last free
  control points to balls, so each point of the path lies in a known ball. The solver's screen
  uses it too.

The clearance grid is jit-compiled and runs in padded chunks of a fixed size (one
compilation for every batch size); the kinematic bound is scipy's ``linprog`` on the
host. [`jaxbez.analysis`][] re-exports all three with the failure statistics.
"""

from __future__ import annotations

import functools
import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier
from jaxbez._chunks import map_padded
from jaxbez.scenarios import Scenario, check_batch, fixed_control_points

__all__ = [
    "KINEMATIC_SLACK",
    "Clearance",
    "clearance_bound",
    "end_climb_margin",
    "kinematic_bound",
    "proven_infeasible",
    "zone_cut_margin",
    "zone_end_margin",
]


class Clearance(NamedTuple):
    """[`clearance_bound`][jaxbez.feasibility.clearance_bound]'s result; every field has the batch
    shape ``(B,)``.

    Attributes:
        bound: an upper bound (m) on the smallest path-to-path distance that any
            paths meeting the scenario's acceleration bound can have.
        first, second: the vehicle pair that attains it.
        first_end, second_end: which end of each path it comes from (0: start,
            1: end).
    """

    bound: np.ndarray
    first: np.ndarray
    second: np.ndarray
    first_end: np.ndarray
    second_end: np.ndarray


_CLEARANCE_CHUNK = 256  # scenarios per call of the clearance grid at 33 x 33 times
_UNROLLED_COMBOS = 64  # pair and end combinations unrolled in the compiled grid (m <= 5)


def clearance_bound(scenarios: Scenario, *, num_times: int = 97) -> Clearance:
    """An upper bound on the separation any feasible paths can reach, from the ends.

    Every path starts at ``p0`` with velocity ``v0`` and ends at ``pf`` with ``vf``,
    and its acceleration is at most ``s_max`` for every ``tau``, so by Taylor's
    theorem it stays within ``s_max t^2 / 2`` of its end tangent for a time ``t``
    from either end: ``|P(t) - (p0 + v0 t)| <= s_max t^2 / 2`` and
    ``|P(T - t) - (pf - vf t)| <= s_max t^2 / 2``. For two vehicles ``i, j`` and
    any times ``t, t'`` from an end of each, the distance of those two path
    points, hence the path-to-path distance, is at most::

        |tangent_i(t) - tangent_j(t')| + s_max (t^2 + t'^2) / 2.

    The minimum over a grid of ``(t, t')`` in ``[0, sqrt(2 E_min / s_max)]^2``
    (longer times cannot give a bound below ``E_min``), over the four end
    combinations and every pair, is a valid upper bound (a grid only makes it
    looser). When it is below ``E_min`` **no** paths, Bézier or not, satisfy both
    the acceleration and the separation constraints: the scenario is infeasible by
    construction. This is what happens in the paper preset when the final heading
    is close to the world x axis, along which the formation's +150 m / +300 m
    offsets lie: the trailing vehicle's final point sits on the line the leader
    flies in on.

    For a scenario with temporal separation only the same instant counts: both
    vehicles a time ``t`` from the same end, ``|tangent_i(t) - tangent_j(t)| + s_max
    t^2`` over ``t`` in ``[0, sqrt(E_min / s_max)]``, for the two ends and every pair:
    an upper bound on the distance of the vehicles at that instant, never below the
    spatial bound (spatial separation asks more; its proofs do not carry over).

    Args:
        scenarios: batch shape ``(B,)``, ``m >= 2``.
        num_times: grid points per end time.

    Returns:
        [`Clearance`][jaxbez.feasibility.Clearance].
    """
    s = _numpy_fields(scenarios)
    if s["start"].shape[1] < 2:
        raise ValueError("clearance_bound needs at least two vehicles.")
    if isinstance(num_times, bool) or not isinstance(num_times, int) or num_times < 2:
        raise ValueError(f"num_times must be an int >= 2; got {num_times!r}.")
    fields = [
        s[k]
        for k in (
            "start",
            "final",
            "start_velocity",
            "final_velocity",
            "max_accel",
            "min_separation",
            "duration",
        )
    ]
    # Padded chunks of a size set by num_times alone (_CLEARANCE_CHUNK scenarios on the
    # screen's 33 x 33 grid, fewer on finer ones): one compilation for every batch size,
    # a scenario's bound does not depend on its batch (XLA rounds a vmap of another
    # width differently), and memory stays bounded (the grid's differences take about
    # 0.3 MB per scenario at the default num_times: 3.4 GB at once for 16384).
    total = fields[0].shape[0]
    if total == 0:  # an empty batch: empty results
        return Clearance(np.zeros(0), *(np.zeros(0, np.int64) for _ in range(4)))
    chunk = max(1, min(_CLEARANCE_CHUNK, _CLEARANCE_CHUNK * 33**2 // num_times**2))
    temporal = scenarios.separation == "temporal"
    grid = functools.partial(_clearance_grid, num_times=num_times, temporal=temporal)
    bound, which = map_padded(grid, total, chunk, *fields)
    return Clearance(bound, *which.T)


@functools.partial(jax.jit, static_argnames=("num_times", "temporal"))
def _clearance_grid(
    start,
    final,
    start_velocity,
    final_velocity,
    max_accel,
    min_separation,
    duration,
    *,
    num_times,
    temporal,
):
    """[`clearance_bound`][jaxbez.feasibility.clearance_bound]'s minimum over the grid, every pair
    and end: ``(B,)``, ``(B, 4)``."""
    anchors = jnp.stack([start, final], axis=2)  # (B, m, 2, d)
    tangents = jnp.stack([start_velocity, -final_velocity], axis=2)
    # Beyond the horizon the growth alone exceeds E_min.
    reach = (1.0 if temporal else 2.0) * min_separation / max_accel
    horizon = jnp.minimum(jnp.sqrt(reach), duration)
    times = jnp.linspace(0.0, 1.0, num_times)[None, :] * horizon[:, None]  # (B, K)
    growth = 0.5 * max_accel[:, None, None] * (times[:, :, None] ** 2 + times[:, None, :] ** 2)
    m = anchors.shape[1]
    combos = np.array(
        [
            (i, j, a, b)
            for i, j, a, b in itertools.product(range(m), range(m), range(2), range(2))
            if j > i and (a == b or not temporal)
        ]
    )

    def bound(combo):  # (B,): the smallest gap of one pair and ends
        i, j, end_i, end_j = combo
        point_i = anchors[:, i, end_i, None] + tangents[:, i, end_i, None] * times[..., None]
        point_j = anchors[:, j, end_j, None] + tangents[:, j, end_j, None] * times[..., None]
        if temporal:  # the same instant: t = t' from the same end
            gap = jnp.linalg.norm(point_i - point_j, axis=-1) + max_accel[:, None] * times**2
        else:
            gap = jnp.linalg.norm(point_i[:, :, None] - point_j[:, None, :], axis=-1) + growth
        return gap.reshape(gap.shape[0], -1).min(axis=-1)

    if len(combos) <= _UNROLLED_COMBOS:  # a dozen or so: unrolled, one fused pass each
        values = jnp.stack([bound(combo) for combo in combos], axis=-1)  # (B, combos)
    else:  # a fleet: a loop over the combinations, a few at a time
        values = jax.lax.map(bound, jnp.asarray(combos), batch_size=16).T
    best = jnp.argmin(values, axis=-1)  # the first minimum, as in a loop over combos
    return jnp.take_along_axis(values, best[:, None], axis=-1)[:, 0], jnp.asarray(combos)[best]


def kinematic_bound(scenarios: Scenario, *, num_samples: int = 33) -> np.ndarray:
    """A lower bound on the peak acceleration (in units of ``s_max``) of any path.

    For each vehicle alone, a linear programme over its free control points
    minimises ``t`` subject to ``u . a(s_k) <= t s_max``, ``u . v(s_k) <= f_max``
    at ``num_samples`` parameters ``s_k`` and for every direction ``u`` of the
    ``3^d - 1`` axis and diagonal directions (normalised), and ``u . (P_i - c) <=
    R`` for the free points. Each row is implied by the true constraint
    (``u . x <= |x|``), so the programme is a relaxation: its optimum ``t*`` is at
    most the least peak ``|a| / s_max`` of any path that keeps the speed and
    airspace bounds. ``t* > 1`` proves the vehicle cannot meet its acceleration
    bound: the scenario is kinematically infeasible. The minimum speed is left
    out (it is not convex).

    Args:
        scenarios: batch shape ``(B,)``.
        num_samples: parameters ``s_k`` (ends included).

    Returns:
        ``(B,)`` the largest ``t*`` over the vehicles (``inf`` where the speed and
        airspace rows alone are infeasible).
    """
    from scipy.optimize import linprog

    s = _numpy_fields(scenarios)
    degree = int(scenarios.degree)
    fixed = np.asarray(fixed_control_points(scenarios))  # (B, m, 4, d)
    num, m, _, d = fixed.shape
    samples = np.linspace(0.0, 1.0, num_samples)
    basis = np.eye(degree + 1)[:, :, None]  # one unit curve per control point
    w1 = np.asarray(bezier.evaluate(bezier.derivative(basis, 1), samples))[..., 0].T  # (K, n+1)
    w2 = np.asarray(bezier.evaluate(bezier.derivative(basis, 2), samples))[..., 0].T
    fixed_cols, free_cols = [0, 1, degree - 1, degree], list(range(2, degree - 1))
    directions = np.array([u for u in itertools.product((-1.0, 0.0, 1.0), repeat=d) if any(u)])
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)  # (U, d)
    n_free = len(free_cols)
    eye_free = np.eye(n_free)
    result = np.zeros(num)
    for b, k in itertools.product(range(num), range(m)):
        duration = s["duration"][b]
        rows, rhs = [], []
        blocks = (
            (w2, duration**2, s["max_accel"][b], True),
            (w1, duration, s["max_speed"][b], False),
        )
        for weights, scale, bound, epigraph in blocks:
            known = weights[:, fixed_cols] @ fixed[b, k] / scale  # (K, d)
            # u . (W_free P_free / scale + known) <= bound (t).
            coeff = np.einsum("kf,ud->kufd", weights[:, free_cols] / scale, directions)
            coeff = coeff.reshape(-1, n_free * d)
            last = -bound * np.ones((len(coeff), 1)) if epigraph else np.zeros((len(coeff), 1))
            rows.append(np.hstack([coeff, last]))
            offset = np.einsum("kd,ud->ku", known, directions).reshape(-1)
            rhs.append((0.0 if epigraph else bound) - offset)
        coeff = np.einsum("fg,ud->fugd", eye_free, directions).reshape(-1, n_free * d)
        rows.append(np.hstack([coeff, np.zeros((len(coeff), 1))]))
        centre_proj = np.tile(directions @ s["centre"][b], n_free)
        rhs.append(s["radius"][b] + centre_proj)
        cost = np.zeros(n_free * d + 1)
        cost[-1] = 1.0
        bounds = [(None, None)] * (n_free * d) + [(0.0, None)]
        lp = linprog(
            cost, A_ub=np.vstack(rows), b_ub=np.concatenate(rhs), bounds=bounds, method="highs"
        )
        result[b] = max(result[b], lp.fun if lp.status == 0 else np.inf)
    return result


# Relative slack on the LP optimum before ``kinematic_bound > 1`` counts as a proof
# (HiGHS's default feasibility tolerance is 1e-7).
KINEMATIC_SLACK = 1e-6


def proven_infeasible(clearance, min_separation, kinematic) -> np.ndarray:
    """``(B,)`` bool: a proof of infeasibility holds (clearance or kinematics).

    Args:
        clearance: ``(B,)`` [`clearance_bound`][jaxbez.feasibility.clearance_bound] (m).
        min_separation: ``(B,)`` or scalar ``E_min`` (m).
        kinematic: ``(B,)`` [`kinematic_bound`][jaxbez.feasibility.kinematic_bound].
    """
    clearance, kinematic = np.asarray(clearance, float), np.asarray(kinematic, float)
    return (clearance < np.asarray(min_separation, float)) | (kinematic > 1.0 + KINEMATIC_SLACK)


def end_climb_margin(scenarios: Scenario) -> np.ndarray:
    """``(B,)`` the climb-angle limit minus the steepest boundary velocity's angle (rad).

    Negative: a start or final velocity climbs or dives more steeply than
    ``max_climb_angle`` allows, and no path of the scenario meets the limit (its
    hodograph at ``s = 0, 1`` is that velocity). ``+inf`` where the scenario has no
    climb limit (absent or NaN).

    Examples:
        >>> import numpy as np
        >>> from jaxbez.scenarios import generate
        >>> level = generate(0, 2, "paper", max_climb_angle=np.deg2rad(5.0))  # level ends
        >>> np.degrees(end_climb_margin(level)).round(6)
        array([5., 5.])
    """
    check_batch(scenarios)
    if "max_climb_angle" not in scenarios.limits:
        return np.full(scenarios.batch_shape, np.inf)
    ends = np.concatenate(
        [np.asarray(scenarios.start_velocity), np.asarray(scenarios.final_velocity)], axis=-2
    )  # (B, 2m, 3)
    angle = np.arctan2(np.abs(ends[..., 2]), np.linalg.norm(ends[..., :2], axis=-1))
    margin = np.asarray(scenarios.max_climb_angle) - np.max(angle, axis=-1)
    return np.where(np.isnan(margin), np.inf, margin)


def zone_end_margin(scenarios: Scenario) -> np.ndarray:
    """``(B,)`` the smallest signed distance (m) of a start or final point from a zone.

    Negative: a path starts or ends inside a no-fly zone, and the scenario is
    infeasible. For a sphere ``|p - c| - r``; for a vertical cylinder ``max(h - r, floor
    - z, z - ceiling)`` with ``h`` the point's horizontal distance from the axis (``<= 0``
    exactly inside). ``+inf`` without zones.
    """
    check_batch(scenarios)
    if not scenarios.num_zones:
        return np.full(scenarios.batch_shape, np.inf)
    ends = np.concatenate([np.asarray(scenarios.start), np.asarray(scenarios.final)], axis=-2)
    return np.min(_zone_distance(ends, scenarios), axis=(-2, -1))


def _zone_distance(points: np.ndarray, scenarios: Scenario) -> np.ndarray:
    """``(B, ..., Z)`` the signed distance (m) of points ``(B, ..., 3)`` from each zone:
    ``|p - c| - r`` for a sphere, ``max(h - r, floor - z, z - ceiling)`` for a cylinder
    (``<= 0`` exactly inside), ``+inf`` for a padding slot."""
    extra = (1,) * (points.ndim - 2)
    centre = np.asarray(scenarios.zone_centre).reshape(len(scenarios), *extra, -1, 3)
    radius, floor, ceiling = (
        np.asarray(x).reshape(len(scenarios), *extra, -1)
        for x in (scenarios.zone_radius, scenarios.zone_floor, scenarios.zone_ceiling)
    )
    gap = points[..., None, :] - centre  # (B, ..., Z, 3)
    sphere = np.linalg.norm(gap, axis=-1) - radius
    with np.errstate(invalid="ignore"):
        height = points[..., None, 2]
        cylinder = np.maximum(
            np.linalg.norm(gap[..., :2], axis=-1) - radius,
            np.maximum(floor - height, height - ceiling),
        )
    distance = np.where(np.isnan(floor) & np.isnan(ceiling), sphere, cylinder)
    return np.where(np.isnan(radius), np.inf, distance)


def zone_cut_margin(scenarios: Scenario, *, num_samples: int = 129) -> np.ndarray:
    """``(B,)`` a proof (m) that a zone cuts every path of bounded acceleration.

    At ``s = 0`` a path's acceleration is ``n (n-1) / T^2 (P2 - 2 P1 + P0)``, so the bound
    ``|P''| <= a_max`` puts ``P2`` in the ball of radius ``rho = a_max T^2 / (n (n-1))``
    about ``2 P1 - P0``, and ``P(n-2)`` in the ball of that radius about ``2 P(n-1) -
    Pn``. Where these are all the free control points (degree 4 or 5), the path's point
    ``P(s) = sum_i b_i(s) P_i`` lies, for every feasible path, in the ball about ``m(s)``
    (the sum with the free points at the balls' centres) of radius ``rho`` times the free
    points' Bernstein weights. If at some ``s`` that ball lies inside a zone (sphere:
    ``r - |m - c| - radius > 0``; cylinder: its horizontal and vertical gaps likewise),
    every path enters the zone: the scenario is infeasible.

    Args:
        scenarios: batch shape ``(B,)``.
        num_samples: parameters ``s`` tried (each one a proof on its own).

    Returns:
        ``(B,)`` minus the deepest containment over vehicles, zones and ``s`` (m):
        negative proves the scenario infeasible; ``+inf`` without zones, and for degrees
        above 5 (free points that the end accelerations do not pin).
    """
    check_batch(scenarios)
    n = scenarios.degree
    if not scenarios.num_zones or n - 3 > 2 or n < 4:
        return np.full(scenarios.batch_shape, np.inf)
    fixed = np.asarray(fixed_control_points(scenarios), np.float64)  # (B, m, 4, 3)
    duration = np.asarray(scenarios.duration, np.float64)
    rho = np.asarray(scenarios.max_accel, np.float64) * duration**2 / (n * (n - 1))
    first = 2.0 * fixed[:, :, 1] - fixed[:, :, 0]  # the ball about which P2 lies
    last = 2.0 * fixed[:, :, 2] - fixed[:, :, 3]  # ... and P(n-2)
    centres = np.stack([first, last], axis=2) if n == 5 else first[:, :, None]
    ctrl = np.concatenate([fixed[:, :, :2], centres, fixed[:, :, 2:]], axis=2)
    s = np.linspace(0.0, 1.0, num_samples)
    weights = np.asarray(bezier.bernstein(n, s))  # (S, n+1)
    middle = np.einsum("si,bmid->bmsd", weights, ctrl)  # (B, m, S, 3)
    spread = rho[:, None, None] * weights[:, 2 : n - 1].sum(-1)  # (B, 1, S)
    # A point within `spread` of `middle` is in a zone wherever the distance is below
    # -spread; the margin is the smallest distance + spread over vehicles, s and zones.
    deepest = _zone_distance(middle, scenarios) + spread[..., None]  # (B, m, S, Z)
    return np.min(deepest, axis=(1, 2, 3))


def _numpy_fields(scenarios: Scenario) -> dict[str, np.ndarray]:
    check_batch(scenarios)
    return {
        k: np.asarray(v, np.float64)
        for k, v in scenarios.as_numpy().items()
        if k not in ("degree", "separation")
    }
