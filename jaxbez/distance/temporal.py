"""Closest approach at the same instant: ``min over s |a(s) - b(s)|`` for curves on one clock.

Two vehicles whose paths share a duration are at ``a(s)`` and ``b(s)`` at the same time
``s T``, so their distance at each instant is the norm of the difference curve
``D = a - b``, and its square ``|D(s)|^2`` is one Bernstein polynomial of twice the
degree (`jaxbez.bezier.product`). Its certified lower bound is the smallest
coefficient of its pieces after subdivision (`certified_lower`: only the lowest pieces
of each level are halved again, so that a fine depth costs little); the upper bound is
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
from jaxbez._numerics import EPS, TINY, safe_norm
from jaxbez._types import Array, ControlPoints
from jaxbez.distance.pairs import pair_indices, require_group

_NEWTON_STEPS = 4
# From this depth on, `certified_lower` halves only the 2**_BEAM_DEPTH lowest pieces.
_BEAM_DEPTH = 4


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


def certified_lower(coeffs: Array, depth: int) -> Array:
    """A certified lower bound ``()`` of one polynomial ``coeffs (k+1,)`` over ``[0, 1]``.

    The smallest Bernstein coefficient of its pieces at ``depth``, examined by
    levels: from depth 4 on, the 16 pieces with the smallest coefficients are halved
    again and the others keep the bound they have (it is already a proven bound of
    their interval). Near a minimum only a few pieces can lie below it, so the bound
    is that of the full subdivision at ``2**depth`` pieces wherever it matters, for
    ``32 (depth - 4)`` pieces of work instead of ``2**depth``. Widened by the float64
    rounding allowance of `jaxbez.bezier.bounds` (``2 (k+1) (depth+1) eps max|c|``:
    each halving is a convex combination of the coefficients it halves).
    """
    start = min(depth, _BEAM_DEPTH)
    pieces = bezier.subdivide(coeffs[:, None], start)[..., 0]  # (2**start, k+1)
    slack = 2.0 * coeffs.shape[0] * (depth + 1) * EPS * jnp.max(jnp.abs(coeffs))

    def level(carry, _):
        pieces, floor = carry
        children = bezier.subdivide(pieces[..., None], 1)[..., 0].reshape(-1, pieces.shape[-1])
        lowest = jnp.min(children, axis=-1)
        _, kept = jax.lax.top_k(-lowest, pieces.shape[0])
        dropped = jnp.ones(lowest.shape, bool).at[kept].set(False)
        floor = jnp.minimum(floor, jnp.min(jnp.where(dropped, lowest, jnp.inf)))
        return (children[kept], floor), None

    if depth > start:
        (pieces, floor), _ = jax.lax.scan(
            level, (pieces, jnp.array(jnp.inf, coeffs.dtype)), None, length=depth - start
        )
    else:
        floor = jnp.inf
    return jnp.minimum(floor, jnp.min(pieces)) - slack


def _approach(a: Array, b: Array, depth: int, samples: int) -> ApproachResult:
    """`closest_approach` of one pair of curves of one degree, unchecked."""
    gap = a - b  # (n+1, d)
    squared = bezier.product(gap, gap)  # (2n+1,)
    lower = certified_lower(squared, depth)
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


# ------------------------------------------------ the solver's trackers, at one instant
#
# The temporal counterparts of `jaxbez.distance.tracking`'s one-pair functions, with the
# same signatures and layout, so that the solver's rows serve both kinds of separation:
# a tracker is a parameter pair ``(s, s)`` (both columns equal), a local minimum of
# ``|a(s) - b(s)|^2`` over ``[0, 1]``. ``num_samples`` is the length of a 1-D grid here
# (the spatial ones use a ``num_samples x num_samples`` grid). One pair ``a, b (n+1,
# d)`` of one degree ``n >= 2``, unchecked: ``vmap`` them.

_STEP_LENGTHS = jnp.array([1.0, 0.5, 0.25, 0.0625])
# Newton steps of the initial trackers: enough for starts in one basin to meet, so that
# the distinct minima, not near-repeats of the best one, take the slots.
_INITIAL_STEPS = 8


def _grid_starts(a, b, num_samples, num_blocks):
    """The closest grid parameter of each of ``num_blocks`` blocks: ``(num_blocks,)``."""
    grid = jnp.linspace(0.0, 1.0, num_samples)
    values = jnp.sum(bezier.evaluate(a - b, grid) ** 2, -1)
    width = num_samples // num_blocks
    tiles = values[: num_blocks * width].reshape(num_blocks, width)
    return grid[jnp.arange(num_blocks) * width + jnp.argmin(tiles, axis=-1)]


def refine_approaches(a, b, starts, refine_steps):
    """Projected Newton on ``|a(s) - b(s)|^2 / 2`` from each start ``(S,)``.

    Returns the refined parameters ``(S,)`` and their squared distances ``(S,)``. A
    curvature that is not positive falls back to its Gauss-Newton part ``|D'|^2``; an
    end parameter whose slope points outward stays; each step tries four lengths and
    is taken only if it lowers the value.
    """
    gap = a - b
    velocity = bezier.derivative(gap)
    accel = bezier.derivative(velocity)

    def newton(_, carry):
        s, value = carry
        d, d1, d2 = (bezier.evaluate(c, s) for c in (gap, velocity, accel))  # (S, dim)
        slope = jnp.sum(d * d1, -1)
        gauss_newton = jnp.sum(d1 * d1, -1)
        curvature = gauss_newton + jnp.sum(d * d2, -1)
        curvature = jnp.where(curvature > 0.0, curvature, gauss_newton) + TINY
        fixed = ((s <= 0.0) & (slope > 0.0)) | ((s >= 1.0) & (slope < 0.0))
        step = jnp.where(fixed, 0.0, slope / curvature)
        step = jnp.where(jnp.isfinite(step), step, 0.0)
        trials = jnp.clip(s[:, None] - _STEP_LENGTHS[None, :] * step[:, None], 0.0, 1.0)
        trial_values = jnp.sum(bezier.evaluate(gap, trials.reshape(-1)) ** 2, -1)
        trial_values = trial_values.reshape(trials.shape)
        best = jnp.argmin(trial_values, axis=-1)
        best_value = jnp.take_along_axis(trial_values, best[:, None], -1)[:, 0]
        better = best_value < value
        best_s = jnp.take_along_axis(trials, best[:, None], -1)[:, 0]
        return jnp.where(better, best_s, s), jnp.where(better, best_value, value)

    value0 = jnp.sum(bezier.evaluate(gap, starts) ** 2, -1)
    return jax.lax.fori_loop(0, refine_steps, newton, (starts, value0))


def _pairs(s):
    """``(K,)`` parameters -> ``(K, 2)`` trackers ``(s, s)``."""
    return jnp.stack([s, s], axis=-1)


def local_min_pair(a, b, num_samples, num_starts, refine_steps):
    """The closest approach found from ``num_starts**2`` grid blocks: ``(distance, s, s)``.

    An upper bound of ``min over s |a(s) - b(s)|``; differentiable in ``a`` and ``b``
    with ``s`` held fixed (`jaxbez.distance.tracking.local_min_pair`'s counterpart).
    """
    stop = jax.lax.stop_gradient
    a0, b0 = stop(a), stop(b)
    starts = _grid_starts(a0, b0, num_samples, num_starts**2)
    refined, values = refine_approaches(a0, b0, starts, refine_steps)
    s = stop(refined[jnp.argmin(values)])
    gap = bezier.evaluate(a - b, s[None])[0]
    return safe_norm(gap), s, s


def initial_trackers(a, b, num_samples, num_starts, num_trackers, same=1e-3):
    """``(num_trackers, 2)`` refined local minima from ``num_starts**2`` grid blocks,
    best first (repeats of a chosen minimum, within ``same``, after the distinct ones)."""
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    starts = _grid_starts(a, b, num_samples, num_starts**2)
    refined, values = refine_approaches(a, b, starts, _INITIAL_STEPS)
    order = jnp.argsort(values)
    refined = refined[order]
    close = jnp.abs(refined[:, None] - refined[None, :]) < same
    duplicate = jnp.any(jnp.tril(close, -1), axis=1)
    return _pairs(refined[jnp.argsort(duplicate, stable=True)[:num_trackers]])


def update_trackers(a, b, trackers, num_samples, refine_steps, same=1e-3):
    """Refines ``trackers (K, 2)`` and lets the grid's closest parameter take a slot
    (one that repeats another, or the farthest minimum's if it is closer than every
    tracked one). Not differentiated."""
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    count = trackers.shape[0]
    start = _grid_starts(a, b, num_samples, 1)
    refined, values = refine_approaches(
        a, b, jnp.concatenate([trackers[:, 0], start]), refine_steps
    )
    slots, slot_values, new, new_value = (
        refined[:count],
        values[:count],
        refined[count],
        values[count],
    )
    close = jnp.abs(slots[:, None] - slots[None, :]) < same
    duplicate = jnp.any(jnp.tril(close, -1), axis=1)
    distinct = ~jnp.any(jnp.abs(slots - new) < same)
    target = jnp.argmax(jnp.where(duplicate, jnp.inf, slot_values))
    replace = distinct & (jnp.any(duplicate) | (new_value < jnp.min(slot_values)))
    return _pairs(jnp.where(replace & (jnp.arange(count) == target), new, slots))


def refine_trackers(a, b, trackers, refine_steps):
    """Refines ``trackers (K, 2)`` by Newton steps only. Not differentiated."""
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    return _pairs(refine_approaches(a, b, trackers[:, 0], refine_steps)[0])


def follow_trackers(a, b, trackers, regular=1e-9):
    """Trackers ``(K, 2)`` that move with the curves to first order (differentiable).

    One Newton step on the stationarity of ``|a(s) - b(s)|^2 / 2`` from ``trackers``
    held fixed (`jaxbez.distance.tracking.follow_trackers`' counterpart): its value is
    the trackers, its derivative the implicit function's. An end parameter stays.
    Returns the trackers and ``(K,)`` bool: the curvature was above ``regular`` times
    its scale (otherwise the tracker is held fixed).
    """
    s0 = jax.lax.stop_gradient(trackers[:, 0])
    gap = a - b
    velocity = bezier.derivative(gap)
    accel = bezier.derivative(velocity)
    d, d1, d2 = (bezier.evaluate(c, s0) for c in (gap, velocity, accel))
    slope = jnp.sum(d * d1, -1)
    curvature = jnp.sum(d1 * d1, -1) + jnp.sum(d * d2, -1)
    scale = jnp.sum(d1 * d1, -1) + jnp.abs(jnp.sum(d * d2, -1)) + TINY
    interior = (s0 > 0.0) & (s0 < 1.0)
    ok = interior & (curvature > regular * scale)
    step = slope / jnp.where(ok, curvature, 1.0)
    return _pairs(s0 - jnp.where(ok, step, 0.0)), ok | ~interior
