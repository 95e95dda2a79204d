"""A certified broad phase: which vehicle pairs can come within a distance.

Before any fine distance test, every pair of a group of curves gets a cheap,
certified **lower bound** of its distance from axis-aligned bounding boxes of
subdivided pieces: a Bézier piece lies in the convex hull of its control points, so
in their box, and two curves are at least as far apart as the closest two boxes of
their pieces. A pair whose bound is at least ``E_min`` is separated, proven; only the
others need a fine test (or, in the solver, rows).

* spatial separation (the paths): the smallest distance between any box of ``a``'s
  ``2**depth`` pieces and any box of ``b``'s;
* temporal separation (the vehicles at one instant): the difference ``a(s) - b(s)``
  is one Bézier curve, whose piece ``k`` has the difference of the two pieces'
  control points; the bound is the smallest distance from the origin to a box of
  those.

Both bounds are below the true distance by at most about the pieces' size (they
tighten as ``depth`` grows) and never above it, up to a rounding allowance that
is subtracted. Shapes: curves ``(..., m, n+1, d)``; bounds ``(..., P)`` over the
``P = m (m-1) / 2`` pairs in [`jaxbez.distance.pair_indices`][] order, in the unit of
the control points.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from jaxbez import bezier
from jaxbez._types import Array, ArrayLike
from jaxbez.distance.pairs import pair_indices, require_group

__all__ = ["DEFAULT_DEPTH", "pair_lower_bounds"]

# Pieces per curve: 2**DEFAULT_DEPTH (16 box pairs per pair for the spatial bound).
DEFAULT_DEPTH = 2

# Relative rounding allowance of the subdivided control points (de Casteljau in
# float64 at depth <= 10 errs by far less than 1e-12 of the coordinates' magnitude).
_ROUNDING = 1e-12


def _box_gap(lo_a: Array, hi_a: Array, lo_b: Array, hi_b: Array) -> Array:
    """Euclidean distance between axis-aligned boxes ``(..., d)`` (0 if they overlap)."""
    gap = jnp.maximum(0.0, jnp.maximum(lo_b - hi_a, lo_a - hi_b))
    return jnp.sqrt(jnp.sum(gap**2, axis=-1))


def pair_lower_bounds(ctrl: ArrayLike, *, separation: str = "spatial", depth: int = DEFAULT_DEPTH):
    """Certified lower bounds of every pair's distance: ``(..., P)``.

    Args:
        ctrl: ``(..., m, n+1, d)`` control points of ``m >= 2`` curves of one degree.
        separation: ``"spatial"`` (the distance of the paths, ``min_{s,t} |a(s) -
            b(t)|``) or ``"temporal"`` (the closest approach at one instant,
            ``min_s |a(s) - b(s)|``).
        depth: each curve is cut into ``2**depth`` pieces (``0 <= depth <= 10``).

    Returns:
        ``(..., P)`` lower bounds, ``>= 0``, in the unit of ``ctrl``; pairs in
        [`jaxbez.distance.pair_indices`][] order.

    Examples:
        >>> import numpy as np
        >>> from jaxbez.distance import culling
        >>> line = np.linspace([0.0, 0.0], [1.0, 0.0], 4)
        >>> ctrl = np.stack([line, line + [0.0, 2.0]])  # two parallel segments 2 apart
        >>> round(float(culling.pair_lower_bounds(ctrl)[0]), 6)  # less a rounding allowance
        2.0
    """
    ctrl = require_group(ctrl)
    if separation not in ("spatial", "temporal"):
        raise ValueError(f"separation must be 'spatial' or 'temporal'; got {separation!r}.")
    if not 0 <= int(depth) <= 10:
        raise ValueError(f"depth must be in [0, 10]; got {depth}.")
    return _pair_lower_bounds(ctrl, separation, int(depth))


@functools.partial(jax.jit, static_argnums=(1, 2))  # once per shape, kind and depth
def _pair_lower_bounds(ctrl: Array, separation: str, depth: int) -> Array:
    pair_i, pair_j = pair_indices(ctrl.shape[-3])
    pieces = bezier.subdivide(ctrl, depth)  # (..., m, 2**depth, n+1, d)
    allowance = _ROUNDING * (1.0 + jnp.max(jnp.abs(ctrl), axis=(-3, -2, -1)))[..., None]
    if separation == "temporal":
        diff = pieces[..., pair_i, :, :, :] - pieces[..., pair_j, :, :, :]  # (..., P, k, n+1, d)
        zero = jnp.zeros(diff.shape[:-2] + diff.shape[-1:], diff.dtype)
        gaps = _box_gap(diff.min(-2), diff.max(-2), zero, zero)  # (..., P, k)
    else:
        lo, hi = pieces.min(-2), pieces.max(-2)  # (..., m, k, d)
        gaps = _box_gap(
            lo[..., pair_i, :, None, :],
            hi[..., pair_i, :, None, :],
            lo[..., pair_j, None, :, :],
            hi[..., pair_j, None, :, :],
        ).reshape(*lo.shape[:-3], len(pair_i), -1)  # (..., P, k k)
    return jnp.maximum(jnp.min(gaps, axis=-1) - allowance, 0.0)
