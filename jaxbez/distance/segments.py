"""Segment geometry: closest points of two segments and bounds on piece pairs.

The building blocks of the branch and bound and of the separation family: exact
closest parameters of two segments (all five candidates of the box ``[0, 1]**2``), a
certified lower bound of their squared distance, and lower bounds between two curve
pieces from their control polygons' boxes and chord capsules. Points ``(..., d)``;
no input checks (the public functions of the package check their inputs).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxbez._numerics import safe_norm


def clip01(x):
    return jnp.clip(x, 0.0, 1.0)


def segment_params(p0, p1, q0, q1):
    """Closest parameters ``(u, v)`` of segments ``p0 p1`` and ``q0 q1``.

    The minimum of ``|p(u) - q(v)|**2`` over the square ``[0, 1]**2`` is either the
    interior stationary point or lies on one of the four edges, where it is the
    clamped projection of an endpoint onto the other segment. All five candidates
    are formed and the best is kept, which is exact (to rounding) for parallel,
    nearly parallel and degenerate (point) segments alike.
    Shapes: points ``(..., d)`` -> ``(...)``, ``(...)``.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = jnp.sum(d1 * d1, -1)
    e = jnp.sum(d2 * d2, -1)
    b = jnp.sum(d1 * d2, -1)
    c = jnp.sum(d1 * r, -1)
    f = jnp.sum(d2 * r, -1)
    a, b, c, e, f = jnp.broadcast_arrays(a, b, c, e, f)
    safe_a = jnp.where(a > 0.0, a, 1.0)
    safe_e = jnp.where(e > 0.0, e, 1.0)
    denom = a * e - b * b
    general = denom > 1e-14 * a * e
    u_inner = clip01((b * f - c * e) / jnp.where(general, denom, 1.0))
    v_inner = clip01((b * u_inner + f) / safe_e)
    u = jnp.stack(
        [
            u_inner,
            jnp.zeros_like(a),
            jnp.ones_like(a),
            clip01(-c / safe_a),
            clip01((b - c) / safe_a),
        ],
        -1,
    )
    v = jnp.stack(
        [
            v_inner,
            clip01(f / safe_e),
            clip01((b + f) / safe_e),
            jnp.zeros_like(a),
            jnp.ones_like(a),
        ],
        -1,
    )
    diff = r[..., None, :] + u[..., None] * d1[..., None, :] - v[..., None] * d2[..., None, :]
    best = jnp.argmin(jnp.sum(diff * diff, -1), axis=-1)[..., None]
    return (jnp.take_along_axis(u, best, -1)[..., 0], jnp.take_along_axis(v, best, -1)[..., 0])


def segment_lower_bound(p0, p1, q0, q1):
    """Certified lower bound of the squared segment distance, and its candidate.

    ``f(u, v) = |p(u) - q(v)|**2`` is convex on the box ``[0, 1]**2``, so for any
    candidate ``x``, ``min f >= f(x) + min_y grad f(x) . (y - x)`` (the Frank-Wolfe
    gap). At the exact minimiser the gap is zero, so the bound is tight for a good
    candidate and valid for any.

    Returns:
        ``(lower_squared, squared, u, v)``, each of the batch shape.
    """
    u, v = segment_params(p0, p1, q0, q1)
    u, v = jax.lax.stop_gradient(u), jax.lax.stop_gradient(v)
    d1, d2 = p1 - p0, q1 - q0
    diff = p0 + u[..., None] * d1 - q0 - v[..., None] * d2
    squared = jnp.sum(diff * diff, -1)
    grad_u = 2.0 * jnp.sum(diff * d1, -1)
    grad_v = -2.0 * jnp.sum(diff * d2, -1)
    gap = grad_u * u - jnp.minimum(grad_u, 0.0) + grad_v * v - jnp.minimum(grad_v, 0.0)
    return squared - gap, squared, u, v


def segment_distance(p0, p1, q0, q1):
    """Segment-to-segment distance, differentiable through the closest pair.

    The closest parameters are held fixed (``stop_gradient``), which gives the
    exact gradient wherever the closest pair is unique (envelope theorem).
    """
    u, v = segment_params(p0, p1, q0, q1)
    u, v = jax.lax.stop_gradient(u), jax.lax.stop_gradient(v)
    diff = p0 + u[..., None] * (p1 - p0) - q0 - v[..., None] * (q1 - q0)
    return safe_norm(diff), u, v


def point_segment_distance(x, p0, p1):
    """Distance from points ``x (..., d)`` to segment ``p0 p1`` (an over-estimate by
    at most rounding: any point of the segment gives an upper value)."""
    d = p1 - p0
    length2 = jnp.sum(d * d, -1)
    t = clip01(jnp.sum((x - p0) * d, -1) / jnp.where(length2 > 0, length2, 1.0))
    return safe_norm(x - p0 - t[..., None] * d)


def capsule(piece):
    """Chord ``(p0, p1)`` of a piece ``(..., n+1, d)`` and the radius of a capsule
    around it holding all control points (hence the curve)."""
    p0, p1 = piece[..., 0, :], piece[..., -1, :]
    radius = jnp.max(point_segment_distance(piece, p0[..., None, :], p1[..., None, :]), -1)
    return p0, p1, radius


def box_distance(a, b):
    """Distance between the axis-aligned boxes of two control polygons."""
    gap = jnp.maximum(
        jnp.min(b, -2) - jnp.max(a, -2),
        jnp.min(a, -2) - jnp.max(b, -2),
    )
    return safe_norm(jnp.maximum(gap, 0.0))


def pair_bounds(a, b):
    """Lower bound of the distance between pieces ``a`` and ``b`` (no rounding
    allowance) and chord parameters ``(u, v)`` of a candidate closest pair."""
    origin = a[..., :1, :]  # local coordinates: small numbers, small rounding
    a, b = a - origin, b - origin
    pa0, pa1, ra = capsule(a)
    pb0, pb1, rb = capsule(b)
    lower_squared, _, u, v = segment_lower_bound(pa0, pa1, pb0, pb1)
    chords = jnp.sqrt(jnp.maximum(lower_squared, 0.0)) - ra - rb
    return jnp.maximum(chords, box_distance(a, b)), u, v
