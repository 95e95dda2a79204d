"""The fleet presets' samplers (``crossing``, ``swarm``, ``letters``) and their defaults
that depend on the vehicle count."""

from __future__ import annotations

import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez.scenarios._draws import _angles, _heading, _per, _uniform_disk

SWARM_MAX = 100


def _fleet_defaults(params: dict) -> None:
    """The defaults that depend on the vehicle count, in place: ``crossing``'s jitter is
    0.05 rad, or a sixth of the angle between neighbours where that is less (above 20
    vehicles: neighbours then start apart); ``swarm``'s rows are 4 abreast up to 16
    vehicles, ``ceil(sqrt(m))`` above (a square formation); ``letters`` grow with the
    square root of the vehicles above 32 (their spacing along the strokes stays)."""
    m = params["num_vehicles"]
    if "angle_jitter" in params and params["angle_jitter"] is None:
        params["angle_jitter"] = min(0.05, 2 * math.pi / (6 * m))
    if "letter_size" in params and params["letter_size"] is None:
        params["letter_size"] = 400.0 * math.sqrt(max(m, 32) / 32)
    if "row_size" in params and params["row_size"] is None:
        params["row_size"] = 4 if m <= 16 else math.ceil(math.sqrt(m))


def _crossing(key, num, p):
    """``m`` vehicles on a circle heading through the centre to the opposite side."""
    m = p["num_vehicles"]
    k1, k2, k3 = jax.random.split(key, 3)
    base = 2 * math.pi * jnp.arange(m) / m
    angle = base + jax.random.uniform(k1, (num, 1), maxval=2 * math.pi)
    angle = angle + jax.random.normal(k2, (num, m)) * _per(p["angle_jitter"], 2)
    ring = _per(p["ring_radius"], 3) * jnp.stack([jnp.cos(angle), jnp.sin(angle)], -1)
    altitude = _per(p["altitude"], 3)
    z = jax.random.uniform(k3, (num, m, 1), minval=-altitude, maxval=altitude)
    start = jnp.concatenate([ring, z], -1)
    final = jnp.concatenate([-ring, z], -1)
    inward = _heading(angle + math.pi, _per(p["speed"], 3))
    return dict(start=start, start_velocity=inward, final=final, final_velocity=inward)


def _swarm(key, num, p):
    """Random starts in a disk; a stepped grid formation, ``row_size`` abreast, at the end.

    Each row is ``formation_spacing`` behind and above the one ahead. Rows at one
    altitude would put every follower in trail behind a leader: the leader's path
    passes within reach of the follower's end point, and the acceleration bound then
    proves the scenario infeasible ([`jaxbez.feasibility.clearance_bound`][]).
    """
    m = p["num_vehicles"]
    keys = jax.random.split(key, 5)
    altitude = _per(p["altitude"], 3)
    xy = _uniform_disk(keys[0], (num, m), _per(p["region_radius"], 2))
    z = jax.random.uniform(keys[1], (num, m, 1), minval=-altitude, maxval=altitude)
    start = jnp.concatenate([xy, z], -1)
    lead = jnp.concatenate(
        [_uniform_disk(keys[2], (num,), p["region_radius"] - 1000.0), jnp.zeros((num, 1))], -1
    )
    start_heading = _angles(keys[3], (num, m), p["start_heading"], p["start_heading_spread"])
    heading = _angles(keys[4], (num,), p["final_heading"], p["final_heading_spread"])
    row, col = np.divmod(np.arange(m), p["row_size"])
    forward = jnp.stack([jnp.cos(heading), jnp.sin(heading), jnp.zeros_like(heading)], -1)
    left = jnp.stack([-jnp.sin(heading), jnp.cos(heading), jnp.zeros_like(heading)], -1)
    up = jnp.array([0.0, 0.0, 1.0])
    spacing = _per(p["formation_spacing"], 2)
    final = (
        lead[:, None, :]
        - (spacing * row)[..., None] * forward[:, None, :]
        + (spacing * col)[..., None] * left[:, None, :]
        + (spacing * row)[..., None] * up
    )
    speed = p["speed"]
    return dict(
        start=start,
        start_velocity=_heading(start_heading, _per(speed, 3)),
        final=final,
        final_velocity=jnp.broadcast_to(_heading(heading, _per(speed, 2))[:, None], final.shape),
    )


# The strokes of the letters "UAV" (units: the letters are 2 wide and 3 high, 1 apart).
_LETTER_STROKES = (
    ((0.0, 3.0), (0.0, 0.0), (2.0, 0.0), (2.0, 3.0)),  # U
    ((3.0, 0.0), (4.0, 3.0), (5.0, 0.0)),  # A
    ((3.7, 1.5), (4.3, 1.5)),  # its bar, clear of the legs
    ((6.0, 3.0), (7.0, 0.0), (8.0, 3.0)),  # V
)


def _letter_points(count: int) -> np.ndarray:
    """``count`` points along the strokes of "UAV", ``(count, 2)`` in units, centred on
    the origin: every stroke's corners and ends, and evenly spaced points between them
    (each segment its share by length), so that no two points meet at a sharp corner.
    Below 12 points (too few for the corners) evenly spaced by arc length."""
    segments = [
        (np.array(a), np.array(b))
        for stroke in _LETTER_STROKES
        for a, b in itertools.pairwise(stroke)
    ]
    lengths = np.array([np.linalg.norm(b - a) for a, b in segments])
    corners = len(segments) + len(_LETTER_STROKES)  # each segment's start, each stroke's end
    if count < corners:
        ends = np.cumsum(lengths)
        where = (np.arange(count) + 0.5) * ends[-1] / count
        k = np.searchsorted(ends, where)
        along = (where - (ends[k] - lengths[k])) / lengths[k]
        steps = zip(k, along, strict=True)
        points = np.array(
            [segments[i][0] + u * (segments[i][1] - segments[i][0]) for i, u in steps]
        )
        return points - np.array([4.0, 1.5])
    share = (count - corners) * lengths / lengths.sum()  # points inside each segment
    inside = np.floor(share).astype(int)
    inside[np.argsort(inside - share)[: count - corners - inside.sum()]] += 1  # largest remainders
    points, k = [], 0
    for stroke in _LETTER_STROKES:
        for a, b in itertools.pairwise(np.array(stroke)):
            fractions = np.arange(inside[k] + 1) / (inside[k] + 1)  # the start, then inside
            points.extend(a + u * (b - a) for u in fractions)
            k += 1
        points.append(np.array(stroke[-1]))
    return np.array(points) - np.array([4.0, 1.5])


def _letters(key, num, p):
    """A grid of vehicles flying north into the letters "UAV" (a formation to recognise)."""
    m = p["num_vehicles"]
    k1, k2 = jax.random.split(key)
    columns = math.ceil(math.sqrt(m))
    row, col = np.divmod(np.arange(m), columns)
    grid = np.stack([col - (columns - 1) / 2, row - (row.max()) / 2], -1)  # (m, 2) units
    spacing = _per(p["grid_spacing"], 3)
    xy = (
        spacing * grid
        + jnp.array([0.0, -3000.0])
        + jax.random.normal(k1, (num, m, 2)) * _per(p["start_jitter"], 3)
    )
    altitude = _per(p["altitude"], 3)
    z = jax.random.uniform(k2, (num, m, 1), minval=-altitude, maxval=altitude)
    start = jnp.concatenate([xy, z], -1)
    # The vehicles from west to east take the letters' points from west to east.
    points = _letter_points(m)
    points[np.lexsort((grid[:, 1], grid[:, 0]))] = points[np.argsort(points[:, 0], kind="stable")]
    letters = _per(p["letter_size"], 3) * points + jnp.array([0.0, 2000.0])
    final = jnp.concatenate([jnp.broadcast_to(letters, (num, m, 2)), jnp.zeros((num, m, 1))], -1)
    north = _heading(jnp.full((num, m), math.pi / 2), _per(p["speed"], 3))
    return dict(start=start, start_velocity=north, final=final, final_velocity=north)
