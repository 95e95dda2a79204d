"""How close flown trajectories came: the distance between two polylines (spatial) and
their closest approach at the same instant (temporal).

A flown path is known at its output times; between two of them it is taken as the
straight segment. The spatial distance of two such paths is the smallest distance
between any segment of one and any segment of the other, found exactly: a broad phase
(bounding spheres of runs of segments; the closest run pair's exact distance bounds the
answer) keeps the run pairs that could be closer, and a narrow phase (the
segment-to-segment distance of `jaxbez.distance.segments`) takes their segments, with a
wider second pass and then an exhaustive search for the pairs where that was too many.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._chunks import map_padded
from jaxbez._threads import worker_count
from jaxbez._types import Array
from jaxbez.distance.segments import point_segment_distance, segment_distance


def _runs(points: Array, length: int) -> tuple[Array, Array, Array]:
    """Runs of ``length`` segments: starts and ends ``(g, length, 3)``, bounding
    spheres' centres ``(g, 3)`` and radii ``(g,)``. The last point is repeated to fill the
    last run (zero-length segments)."""
    k = points.shape[0]
    runs = -(-(k - 1) // length)
    padded = jnp.concatenate([points, jnp.repeat(points[-1:], runs * length + 1 - k, 0)])
    index = jnp.arange(runs)[:, None] * length + jnp.arange(length + 1)  # (g, length + 1)
    corners = padded[index]
    centre = 0.5 * (corners.min(1) + corners.max(1))
    radius = jnp.sqrt(jnp.max(jnp.sum((corners - centre[:, None]) ** 2, -1), 1))
    return corners[:, :-1], corners[:, 1:], centre, radius


def _polyline_distance(a: Array, b: Array, run: int, keep: int) -> tuple[Array, Array]:
    """``(distance, exact)`` between polylines ``a (k, 3)`` and ``b (k', 3)``.

    The run pair of smallest lower bound gives an upper bound (its exact distance); the
    narrow phase then takes up to ``keep`` run pairs whose lower bound is below it.
    ``exact`` is whether that was every such pair (else the distance is an upper
    bound)."""
    a0, a1, ca, ra = _runs(a, run)
    b0, b1, cb, rb = _runs(b, run)
    lower = (jnp.sqrt(jnp.sum((ca[:, None] - cb[None]) ** 2, -1)) - ra[:, None] - rb[None]).ravel()

    def between(pair):  # every segment of a's run against every one of b's
        i, j = jnp.unravel_index(pair, (ca.shape[0], cb.shape[0]))
        return segment_distance(a0[i][:, None], a1[i][:, None], b0[j][None], b1[j][None])[0].min()

    best = jnp.argmin(lower)
    upper = between(best)
    candidates = lower < upper
    chosen = jnp.nonzero(candidates, size=min(keep, lower.size), fill_value=best)[0]
    distance = jnp.minimum(upper, jax.vmap(between)(chosen).min())
    return distance, jnp.sum(candidates) <= keep


@functools.partial(jax.jit, static_argnames=("run", "keep"))
def _distances(a, b, *, run=8, keep=32):
    return jax.vmap(lambda a, b: _polyline_distance(a, b, run, keep))(a, b)


@jax.jit
def _exhaustive(a, b):
    """The exact polyline distance by every segment pair (one row of ``a`` at a time)."""

    def row(segment):
        return segment_distance(segment[0], segment[1], b[:-1], b[1:])[0].min()

    return jax.lax.map(row, jnp.stack([a[:-1], a[1:]], 1)).min()


def polyline_distances(a, b) -> np.ndarray:
    """Smallest distances between polylines ``a (N, k, 3)`` and ``b (N, k', 3)`` (m),
    ``(N,)``: exact. The broad phase's leftovers get a second pass with eight times
    the narrow phase, and what is left after it the exhaustive search."""
    a, b = jnp.asarray(a, jnp.float64), jnp.asarray(b, jnp.float64)
    if a.shape[0] == 0:
        return np.zeros(0)
    total = a.shape[0]
    size = -(-total // worker_count())  # as many chunks as threads: XLA uses about a core
    distance, exact = map_padded(_distances, total, size, a, b, kernel="polyline distance")
    distance = np.array(distance)
    left = np.flatnonzero(~exact)
    if left.size:
        padded = np.resize(left, 1 << int(left.size - 1).bit_length())  # few shapes
        again, exact = (
            np.array(x)[: left.size] for x in _distances(a[padded], b[padded], keep=128)
        )
        distance[left] = again
        left = left[~exact]
    for n in left:
        distance[n] = float(_exhaustive(a[n], b[n]))
    return distance


@jax.jit
def _closest(a, b):
    relative = b - a  # (N, k, 3), the motion of b as seen from a, linear between samples
    return jax.vmap(lambda r: point_segment_distance(0.0 * r[0], r[:-1], r[1:]).min())(relative)


def closest_approaches(a, b) -> np.ndarray:
    """Smallest distances at the same instant between trajectories ``a (N, k, 3)`` and
    ``b (N, k, 3)`` sampled at the same times, linear in time between samples (m), ``(N,)``."""
    a, b = jnp.asarray(a, jnp.float64), jnp.asarray(b, jnp.float64)
    if a.shape[0] == 0:
        return np.zeros(0)
    return np.asarray(_closest(a, b))
