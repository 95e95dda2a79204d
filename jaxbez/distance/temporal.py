"""Closest approach at the same instant: ``min over s |a(s) - b(s)|`` for curves on one clock.

Two vehicles whose paths share a duration are at ``a(s)`` and ``b(s)`` at the same time
``s T``, so their distance at each instant is the norm of the difference curve
``D = a - b``, and its square ``|D(s)|^2`` is one Bernstein polynomial of twice the
degree (`jaxbez.bezier.product`). Its certified lower bound is the smallest
coefficient of its pieces after subdivision (`jaxbez.bezier.bounds`); the upper bound is
the distance at the best of a grid of parameters, refined by Newton steps on
``|D(s)|^2``. This is the *temporal* separation of two planned paths (the paper's
separation is the *spatial* one, `min_distance`, where each vehicle may pass a point
at any time); it is never smaller than the spatial one.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxbez import bezier
from jaxbez._checks import as_count, check_pair
from jaxbez._types import Array, ControlPoints
from jaxbez.distance.pairs import pair_indices, require_group

_NEWTON_STEPS = 4


class ApproachResult(NamedTuple):
    """Certified enclosure of the closest approach of two curves on one clock.

    Every field has the broadcast batch shape ``(...)`` of the two inputs.

    Attributes:
        lower: a certified lower bound of ``min over s |a(s) - b(s)|``.
        upper: ``|a(s) - b(s)|`` at ``s``, the closest approach found.
        s: its parameter in ``[0, 1]`` (the time ``s T`` for a duration ``T``).
    """

    lower: Array
    upper: Array
    s: Array


def _approach(a: Array, b: Array, depth: int, samples: int) -> ApproachResult:
    """`closest_approach` of one pair of curves of one degree, unchecked."""
    gap = a - b  # (n+1, d)
    squared = bezier.product(gap, gap)  # (2n+1,)
    lower, _ = bezier.bounds(squared, depth)
    grid = jnp.linspace(0.0, 1.0, samples)
    values = jnp.sum(bezier.evaluate(gap, grid) ** 2, -1)
    s = grid[jnp.argmin(values)]
    velocity = bezier.derivative(gap)
    accel = bezier.derivative(velocity)

    def newton(s, _):
        d = bezier.evaluate(gap, s[None])[0]
        d1 = bezier.evaluate(velocity, s[None])[0]
        d2 = bezier.evaluate(accel, s[None])[0]
        slope, curvature = 2.0 * d @ d1, 2.0 * (d1 @ d1 + d @ d2)
        step = jnp.where(curvature > 0.0, slope / jnp.where(curvature > 0.0, curvature, 1.0), 0.0)
        return jnp.clip(s - step, 0.0, 1.0), None

    refined, _ = jax.lax.scan(newton, s, None, length=_NEWTON_STEPS)
    value = jnp.sum(bezier.evaluate(gap, refined[None])[0] ** 2)
    s = jnp.where(value < values.min(), refined, s)
    best = jnp.minimum(value, values.min())
    return ApproachResult(jnp.sqrt(jnp.maximum(lower, 0.0)), jnp.sqrt(best), s)


@functools.partial(jax.jit, static_argnums=(2, 3))
def _approaches(a, b, depth, samples):
    """`_approach` over broadcast batches ``a (..., n+1, d)``, ``b (..., n+1, d)``."""
    batch = a.shape[:-2]
    a, b = a.reshape(-1, *a.shape[-2:]), b.reshape(-1, *b.shape[-2:])
    found = jax.vmap(lambda a, b: _approach(a, b, depth, samples))(a, b)
    return ApproachResult(*(x.reshape(batch) for x in found))


def closest_approach(
    a: ControlPoints, b: ControlPoints, *, depth: int = 12, samples: int = 257
) -> ApproachResult:
    """Certified closest approach at the same parameter of two curves.

    For two paths of one duration this is the smallest distance between the vehicles
    at the same instant (the temporal separation). The lower bound is certified
    (float64 rounding included); its gap to the upper bound shrinks like ``4**-depth``
    (``docs/distance.md``).

    Args:
        a: ``(..., n+1, d)`` control points.
        b: ``(..., m+1, d)`` control points; the lower degree is elevated to the
            higher (and both to at least 2); batch axes broadcast against ``a``'s.
        depth: subdivision levels of the certified bound, an int in ``[0, 20]``.
        samples: grid parameters searched for the upper bound before the Newton
            steps, an int ``>= 2``.

    Returns:
        An `ApproachResult` with the broadcast batch shape, in the unit of the control
        points.

    Examples:
        >>> import jax.numpy as jnp
        >>> from jaxbez import distance
        >>> a = jnp.array([[-1.0, 0.0], [1.0, 0.0]])  # along the x axis
        >>> b = jnp.array([[0.0, -2.0], [0.0, 0.0]])  # up the y axis to the origin
        >>> found = distance.closest_approach(a, b)  # sqrt(1/2) apart at s = 3/4
        >>> round(float(found.lower), 6), round(float(found.upper), 6), float(found.s)
        (0.707107, 0.707107, 0.75)
        >>> float(distance.min_distance(a, b).upper)  # the paths themselves meet
        0.0
    """
    a, b, _ = check_pair(a, b)
    depth = as_count(depth, "depth", 0, 20)
    samples = as_count(samples, "samples", 2)
    degree = max(a.shape[-2] - 1, b.shape[-2] - 1, 2)  # 2: the Newton steps' D''
    a = bezier.elevate(a, degree + 1 - a.shape[-2])
    b = bezier.elevate(b, degree + 1 - b.shape[-2])
    return _approaches(a, b, depth, samples)


def pairwise_closest_approach(ctrl: ControlPoints, **kwargs) -> ApproachResult:
    """`closest_approach` of every pair of curves in a group (vehicles on one clock).

    Args:
        ctrl: ``(..., m, n+1, d)`` control points of ``m`` curves of one duration.
        **kwargs: passed to `closest_approach` (``depth``, ``samples``).

    Returns:
        An `ApproachResult` with batch shape ``(..., m (m-1) / 2)``, pairs in the order
        of `pair_indices`.
    """
    ctrl = require_group(ctrl)
    i, j = pair_indices(ctrl.shape[-3])
    return closest_approach(ctrl[..., i, :, :], ctrl[..., j, :, :], **kwargs)
