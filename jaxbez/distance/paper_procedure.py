"""The paper's separation estimate (Section III-B), kept for comparison."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from jaxbez import bezier
from jaxbez._checks import check_pair, check_positive, is_concrete
from jaxbez._numerics import safe_norm
from jaxbez._types import Array, ControlPoints


def paper_min_distance(
    a: ControlPoints, b: ControlPoints, e_min: float, *, max_depth: int = 12
) -> tuple[Array, Array, Array]:
    """The paper's separation estimate (Section III-B), for comparison.

    Both curves are subdivided uniformly until every piece's chord ``|P0 - Pn|`` is
    shorter than ``e_min`` (the depth is the smallest that achieves this for the
    whole batch, found on the host, at most ``max_depth``); the piece endpoints
    are points on the curves, and the estimate is the smallest distance between a
    point of ``a`` and a point of ``b`` (exhaustive search). It over-estimates the
    true minimum by up to about ``e_min / 2`` and is not a bound in either
    direction of the continuous separation once the curves are close.

    Args:
        a: ``(..., n+1, d)`` control points (concrete: not under ``jit``).
        b: ``(..., m+1, d)`` control points.
        e_min: chord length target, e.g. the minimum separation (metres).
        max_depth: cap on the subdivision depth.

    Returns:
        ``(distance, s, t)``, each ``(...)``: the closest sample pair's distance
        and parameters.
    """
    a, b, _ = check_pair(a, b)
    check_positive(e_min, "e_min")
    if not (is_concrete(a) and is_concrete(b)):
        raise ValueError("paper_min_distance picks its depth on the host: call it outside jit.")
    depth = 0
    while depth < max_depth:
        chords = [
            jnp.max(safe_norm(p[..., -1, :] - p[..., 0, :]))
            for p in (bezier.subdivide(a, depth), bezier.subdivide(b, depth))
        ]
        if max(float(c) for c in chords) < e_min:
            break
        depth += 1
    return paper_search(a, b, depth)


@functools.partial(jax.jit, static_argnums=2)
def paper_search(a: Array, b: Array, depth: int) -> tuple[Array, Array, Array]:
    """The paper's estimate at a fixed subdivision ``depth`` (static; no checks).

    The closest pair among the ``2**depth + 1`` piece end points of each curve, for
    curves ``a (..., n+1, d)``, ``b (..., m+1, d)`` of one batch shape; usable inside
    ``jit`` ([`paper_min_distance`][jaxbez.distance.paper_procedure.paper_min_distance] picks the
    depth on the host).

    Returns:
        ``(distance, s, t)``, each ``(...)``.
    """
    params = jnp.linspace(0.0, 1.0, 2**depth + 1)

    def one(pair):
        pa, pb = bezier.evaluate(pair[0], params), bezier.evaluate(pair[1], params)  # (k, d)
        dist = safe_norm(pa[:, None, :] - pb[None, :, :])
        i, j = jnp.divmod(jnp.argmin(dist), params.shape[0])
        return dist[i, j], params[i], params[j]

    batch = a.shape[:-2]
    flat = (a.reshape(-1, *a.shape[-2:]), b.reshape(-1, *b.shape[-2:]))
    # Chunks of 16 pairs bound the memory of the all-points search.
    value, s, t = jax.lax.map(one, flat, batch_size=16)
    return value.reshape(batch), s.reshape(batch), t.reshape(batch)
