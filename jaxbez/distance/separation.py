"""Differentiable separations: the estimate, its error bound, certified lower bounds.

* `separation` -- the closest pair of segments of the two refined control
  polygons, with the error bound
  [`separation_margin`][jaxbez.distance.separation.separation_margin];
* [`certified_separation`][jaxbez.distance.separation.certified_separation] and
  [`pruned_certified_separation`][jaxbez.distance.separation.pruned_certified_separation] -- lower
  bounds that charge each segment pair the deviation of its own pieces;
* [`polygon_deviation`][jaxbez.distance.separation.polygon_deviation] -- the Nairn-Peters-Lutterkort
  bound between a curve and its refined control polygon.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from jaxbez import bezier
from jaxbez._checks import as_count, as_ctrl, check_pair
from jaxbez._numerics import safe_norm
from jaxbez._types import Array, ControlPoints
from jaxbez.distance.pairs import pair_indices, require_group
from jaxbez.distance.segments import segment_distance


@functools.cache
def _jit_static(fn):
    """``jax.jit(fn)`` with its last argument (a depth) static; one wrapper per function."""
    return jax.jit(fn, static_argnums=2)


def polygon_segments(ctrl, depth):
    """Control-polygon segments of the ``2**depth`` pieces: two ``(..., S, d)``."""
    pieces = bezier.subdivide(ctrl, depth)  # (..., P, n+1, d)
    starts = pieces[..., :, :-1, :].reshape(*ctrl.shape[:-2], -1, ctrl.shape[-1])
    ends = pieces[..., :, 1:, :].reshape(*ctrl.shape[:-2], -1, ctrl.shape[-1])
    return starts, ends


def _separation(a, b, depth):
    a0, a1 = polygon_segments(a, depth)
    b0, b1 = polygon_segments(b, depth)
    # All segment pairs, without gradient, to find the closest pair ...
    dist, _, _ = segment_distance(
        *(
            jax.lax.stop_gradient(x)
            for x in (
                a0[..., :, None, :],
                a1[..., :, None, :],
                b0[..., None, :, :],
                b1[..., None, :, :],
            )
        )
    )
    flat = jnp.argmin(dist.reshape(*dist.shape[:-2], -1), axis=-1)
    i, j = jnp.divmod(flat, dist.shape[-1])

    # ... then its distance again, with gradient.
    def take(x, k):
        return jnp.take_along_axis(x, k[..., None, None], axis=-2)[..., 0, :]

    value, _, _ = segment_distance(take(a0, i), take(a1, i), take(b0, j), take(b1, j))
    return value


def separation(a: ControlPoints, b: ControlPoints, *, depth: int = 3) -> Array:
    """Differentiable estimate of the minimum distance between two curves.

    Both curves are subdivided into ``2**depth`` pieces; the estimate is the
    smallest distance between a segment of ``a``'s refined control polygon and one
    of ``b``'s. The gradient flows through the closest segment pair only (with its
    closest points held fixed, which is exact where that pair is unique); where the
    segments touch (distance 0) the gradient is 0.

    Error: ``|separation - true minimum| <= separation_margin(a, b, depth=depth)``,
    which falls like ``4**-depth``.

    Args:
        a: ``(..., n+1, d)`` control points.
        b: ``(..., m+1, d)`` control points; batch axes broadcast.
        depth: subdivision depth, an int in ``[0, 12]`` (static).

    Returns:
        ``(...)`` distances in the unit of the curves.
    """
    a, b, _ = check_pair(a, b)
    depth = as_count(depth, "depth", 0, 12)
    return _jit_static(_separation)(a, b, depth)


def npl_constant(n: int) -> float:
    """Nairn-Peters-Lutterkort constant ``floor(n/2) ceil(n/2) / (2n)``."""
    return (n // 2) * ((n + 1) // 2) / (2.0 * n)


def worst_polygon_deviation(ctrl, depth):
    """Worst piece's NPL deviation: ``(...)``."""
    return jnp.max(piece_deviation(ctrl, depth), axis=-1)


def polygon_deviation(ctrl: ControlPoints, *, depth: int = 0) -> Array:
    """Bound on the distance between a curve and its refined control polygon.

    For a Bézier piece of degree ``n`` and its control polygon parametrised at the
    Greville abscissae ``i / n``, ``|P(s) - L(s)| <= N(n) max_i |P[i+2] - 2 P[i+1] +
    P[i]|`` with ``N(n) = floor(n/2) ceil(n/2) / (2n)`` (Nairn, Peters and
    Lutterkort, CAGD 16, 1999; sharp). The bound is returned for the worst of the
    ``2**depth`` pieces, so every point of the curve is within it of the refined
    polygon and every point of the polygon within it of the curve.

    Args:
        ctrl: ``(..., n+1, d)`` control points.
        depth: subdivision depth, an int in ``[0, 12]``.

    Returns:
        ``(...)`` bounds in the unit of the curve; 0 for lines.
    """
    ctrl = as_ctrl(ctrl)
    depth = as_count(depth, "depth", 0, 12)
    return _compiled_polygon_deviation(ctrl, depth)


def separation_margin(a: ControlPoints, b: ControlPoints, *, depth: int = 3) -> Array:
    """Error bound of `separation`: ``polygon_deviation(a) + polygon_deviation(b)``.

    Every point of each curve is within its deviation of its refined polygon and
    back, so the two minimum distances differ by at most the sum. Enforcing
    ``separation(a, b) - separation_margin(a, b) >= E_min`` therefore guarantees
    that the curves stay ``E_min`` apart everywhere. Differentiable (through the
    worst second difference).

    Returns:
        ``(...)`` margins in the unit of the curves.
    """
    a, b, _ = check_pair(a, b)
    depth = as_count(depth, "depth", 0, 12)
    return _jit_static(_separation_margin)(a, b, depth)


def _separation_margin(a, b, depth):
    return worst_polygon_deviation(a, depth) + worst_polygon_deviation(b, depth)


_compiled_polygon_deviation = jax.jit(worst_polygon_deviation, static_argnums=1)


def piece_deviation(ctrl, depth):
    """NPL deviation of each of the ``2**depth`` pieces: ``(..., P)``."""
    n = ctrl.shape[-2] - 1
    pieces = bezier.subdivide(ctrl, depth)
    if n < 2:
        return jnp.zeros(pieces.shape[:-2])
    second = pieces[..., 2:, :] - 2.0 * pieces[..., 1:-1, :] + pieces[..., :-2, :]
    return npl_constant(n) * jnp.max(safe_norm(second), axis=-1)


def _certified_separation(a, b, depth):
    n, m = a.shape[-2] - 1, b.shape[-2] - 1
    a0, a1 = polygon_segments(a, depth)  # (..., P*n, d)
    b0, b1 = polygon_segments(b, depth)
    dev_a = jnp.repeat(piece_deviation(a, depth), n, axis=-1)  # per segment (..., P*n)
    dev_b = jnp.repeat(piece_deviation(b, depth), m, axis=-1)
    dist, _, _ = segment_distance(
        *(
            jax.lax.stop_gradient(x)
            for x in (
                a0[..., :, None, :],
                a1[..., :, None, :],
                b0[..., None, :, :],
                b1[..., None, :, :],
            )
        )
    )
    bound = dist - jax.lax.stop_gradient(dev_a[..., :, None] + dev_b[..., None, :])
    flat = jnp.argmin(bound.reshape(*bound.shape[:-2], -1), axis=-1)
    i, j = jnp.divmod(flat, bound.shape[-1])

    def take(x, k):
        return jnp.take_along_axis(x, k[..., None, None], axis=-2)[..., 0, :]

    value, _, _ = segment_distance(take(a0, i), take(a1, i), take(b0, j), take(b1, j))
    dev = jnp.take_along_axis(dev_a, i[..., None], -1)[..., 0]
    dev = dev + jnp.take_along_axis(dev_b, j[..., None], -1)[..., 0]
    return value - dev


def _pruned_one(a, b, depth, keep):
    """Pruned certified separation of one pair ``a (n+1, d)``, ``b (m+1, d)``."""
    pa, pb = bezier.subdivide(a, depth), bezier.subdivide(b, depth)  # (P, n+1, d)
    num = pa.shape[0]
    # Box bounds of every piece pair: each piece of curve lies in its control box.
    gap = jnp.maximum(
        jnp.min(pb, 1)[None] - jnp.max(pa, 1)[:, None],
        jnp.min(pa, 1)[:, None] - jnp.max(pb, 1)[None],
    )  # (P, P, d)
    box = safe_norm(jnp.maximum(gap, 0.0)).ravel()
    keep = min(keep, num * num - 1)
    _, order = jax.lax.top_k(-jax.lax.stop_gradient(box), keep + 1)
    ia, ib = jnp.divmod(order[:keep], num)
    qa, qb = pa[ia], pb[ib]  # (keep, n+1, d)
    deviation = piece_deviation(a, depth)[ia] + piece_deviation(b, depth)[ib]  # (keep,)
    # Exact segment distances inside the chosen piece pairs only.
    stop = jax.lax.stop_gradient
    dist, _, _ = segment_distance(
        stop(qa[:, :-1, None]), stop(qa[:, 1:, None]), stop(qb[:, None, :-1]), stop(qb[:, None, 1:])
    )  # (keep, n, m)
    bound = dist - stop(deviation)[:, None, None]
    k, i, j = jnp.unravel_index(jnp.argmin(bound), bound.shape)
    value, _, _ = segment_distance(qa[k, i], qa[k, i + 1], qb[k, j], qb[k, j + 1])
    # Unexamined piece pairs are at least the (keep+1)-th smallest box bound apart.
    return jnp.minimum(value - deviation[k], box[order[keep]])


def _vmap_pairs(fn, a, b):
    """Applies a one-pair function over the broadcast batch axes of ``a`` and ``b``."""
    batch = jnp.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    a = jnp.broadcast_to(a, batch + a.shape[-2:]).reshape(-1, *a.shape[-2:])
    b = jnp.broadcast_to(b, batch + b.shape[-2:]).reshape(-1, *b.shape[-2:])
    return jax.vmap(fn)(a, b).reshape(batch)


def pruned_certified_separation(
    a: ControlPoints, b: ControlPoints, *, depth: int = 5, keep: int = 16
) -> Array:
    """Coarse-to-fine [`certified_separation`][jaxbez.distance.separation.certified_separation] at a
    fine depth, for the optimiser.

    All ``4**depth`` piece pairs get a cheap box lower bound; only the ``keep``
    closest pairs get exact segment distances (minus their NPL deviations). The
    result is ``min(best examined bound, (keep+1)-th smallest box bound)``: still a
    proven lower bound of the true minimum distance, at a fraction of the all-pairs
    cost, so a fine depth (small deviations) becomes affordable.

    Args:
        a: ``(..., n+1, d)`` control points.
        b: ``(..., m+1, d)`` control points; batch axes broadcast.
        depth: subdivision depth (static), an int in ``[0, 8]``.
        keep: piece pairs examined exactly (static), an int ``>= 1``.

    Returns:
        ``(...)`` certified lower bounds (may be negative), differentiable.
    """
    a, b, _ = check_pair(a, b)
    depth = as_count(depth, "depth", 0, 8)
    keep = as_count(keep, "keep", 1)
    return _pruned_jit(a, b, depth, keep)


@functools.partial(jax.jit, static_argnums=(2, 3))
def _pruned_jit(a, b, depth, keep):
    return _vmap_pairs(functools.partial(_pruned_one, depth=depth, keep=keep), a, b)


def certified_separation(a: ControlPoints, b: ControlPoints, *, depth: int = 3) -> Array:
    """A differentiable, certified lower bound of the minimum distance.

    ``min over segment pairs (p, q) of [dist(p, q) - dev(piece of p) - dev(piece of q)]``
    where ``dev`` is each piece's own
    [`polygon_deviation`][jaxbez.distance.separation.polygon_deviation]. The piece pair that holds
    the true closest points bounds the distance from below, so the minimum over all pairs does too:
    ``certified_separation <= true minimum``. It is never lower than ``separation -
    separation_margin`` (which uses the worst piece everywhere) and much tighter when the paths come
    closest where they bend little. The gradient flows through the minimising pair (segment distance
    and the two deviations).

    Args:
        a: ``(..., n+1, d)`` control points.
        b: ``(..., m+1, d)`` control points; batch axes broadcast.
        depth: subdivision depth, an int in ``[0, 12]`` (static).

    Returns:
        ``(...)`` lower bounds in the unit of the curves (may be negative).
    """
    a, b, _ = check_pair(a, b)
    depth = as_count(depth, "depth", 0, 12)
    return _jit_static(_certified_separation)(a, b, depth)


def pairwise_separation(ctrl: ControlPoints, *, depth: int = 3) -> tuple[Array, Array]:
    """`separation` and [`separation_margin`][jaxbez.distance.separation.separation_margin] for
    every pair of a group.

    Args:
        ctrl: ``(..., m, n+1, d)`` control points of ``m`` curves.
        depth: subdivision depth.

    Returns:
        ``(separation, margin)``, each ``(..., m (m-1) / 2)``, pairs ordered as
        [`pair_indices`][jaxbez.distance.pair_indices].
    """
    ctrl = require_group(ctrl)
    depth = as_count(depth, "depth", 0, 12)
    return _pairwise_separation(ctrl, depth)


@functools.partial(jax.jit, static_argnums=1)
def _pairwise_separation(ctrl, depth):
    i, j = pair_indices(ctrl.shape[-3])
    deviation = worst_polygon_deviation(ctrl, depth)
    value = _separation(ctrl[..., i, :, :], ctrl[..., j, :, :], depth)
    return value, deviation[..., i] + deviation[..., j]


def pairwise_certified_separation(ctrl: ControlPoints, *, depth: int = 3) -> Array:
    """[`certified_separation`][jaxbez.distance.separation.certified_separation] for every pair of
    ``ctrl (..., m, n+1, d)``.

    Returns:
        ``(..., m (m-1) / 2)`` certified lower bounds, pairs ordered as
        [`pair_indices`][jaxbez.distance.pair_indices].
    """
    ctrl = require_group(ctrl)
    depth = as_count(depth, "depth", 0, 12)
    return _pairwise_certified_separation(ctrl, depth)


@functools.partial(jax.jit, static_argnums=1)
def _pairwise_certified_separation(ctrl, depth):
    i, j = pair_indices(ctrl.shape[-3])
    return _certified_separation(ctrl[..., i, :, :], ctrl[..., j, :, :], depth)
