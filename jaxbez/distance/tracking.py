"""Local minima of the distance between two curves, and trackers that follow them.

[`local_min_distance`][jaxbez.distance.tracking.local_min_distance] is a cheap differentiable upper
bound (a sample grid's closest pairs refined by projected Newton steps on ``(s, t)``). The solver's
in-loop separation uses the one-pair functions below: `initial_trackers` finds a few distinct local
minima, `update_trackers` (with a grid search) and `refine_trackers` (Newton only) move them with
the curves between iterations, and `tracked_distances` gives the distance at each. One pair ``a
(n+1, d)``, ``b (m+1, d)``, unchecked: ``vmap`` them.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier
from jaxbez._checks import as_count, check_pair
from jaxbez._numerics import TINY, safe_norm
from jaxbez._types import Array, ControlPoints
from jaxbez.distance.segments import clip01

# Step lengths tried by each Newton step of refine_pairs (nearly parallel paths make
# the full step overshoot).
NEWTON_STEP_LENGTHS = np.array([1.0, 0.5, 0.25, 0.0625])


def closest_grid_pairs(a, b, num_samples, num_starts):
    """Closest grid pair of each block of a ``num_starts x num_starts`` partition.

    Returns ``(starts (num_starts**2, 2), values (num_starts**2,))``: parameter
    pairs and squared distances, one per block of the ``num_samples x num_samples``
    grid, so that every region of the unit square offers a start.
    """
    grid = jnp.linspace(0.0, 1.0, num_samples)
    pa, pb = bezier.evaluate(a, grid), bezier.evaluate(b, grid)
    d2 = jnp.sum((pa[:, None, :] - pb[None, :, :]) ** 2, axis=-1)
    blocks, width = num_starts, num_samples // num_starts
    tiles = d2[: blocks * width, : blocks * width].reshape(blocks, width, blocks, width)
    tiles = tiles.transpose(0, 2, 1, 3).reshape(blocks * blocks, width * width)
    local = jnp.argmin(tiles, axis=-1)
    rows = (jnp.arange(blocks * blocks) // blocks) * width + local // width
    cols = (jnp.arange(blocks * blocks) % blocks) * width + local % width
    starts = jnp.stack([grid[rows], grid[cols]], axis=-1)
    return starts, tiles[jnp.arange(blocks * blocks), local]


def refine_pairs(a, b, starts, refine_steps):
    """Projected Newton on ``|a(s) - b(t)|^2 / 2`` from each start ``(S, 2)``.

    Returns the refined pairs ``(S, 2)`` and their squared distances ``(S,)``. Each
    step shifts the Hessian to positive definite, keeps boundary parameters whose
    gradient points outward, tries four step lengths (nearly parallel paths make
    the full step overshoot) and is taken only if it lowers the value.
    """

    def hodograph(ctrl):  # a point's hodograph is the zero curve
        if ctrl.shape[0] < 2:
            return jnp.zeros((1, ctrl.shape[1]), ctrl.dtype)
        return bezier.derivative(ctrl, 1)

    da, db = hodograph(a), hodograph(b)
    dda, ddb = hodograph(da), hodograph(db)

    def at(ctrl, x):
        return bezier.evaluate(ctrl, x[None])[0]

    def newton(_, carry):
        st, value = carry
        s, t = st[0], st[1]
        diff = at(a, s) - at(b, t)
        va, vb = at(da, s), at(db, t)
        grad = jnp.stack([diff @ va, -(diff @ vb)])
        h11 = va @ va + diff @ at(dda, s)
        h22 = vb @ vb - diff @ at(ddb, t)
        h12 = -(va @ vb)
        fixed = ((st <= 0.0) & (grad > 0.0)) | ((st >= 1.0) & (grad < 0.0))
        grad = jnp.where(fixed, 0.0, grad)
        h12 = jnp.where(fixed[0] | fixed[1], 0.0, h12)
        h11 = jnp.where(fixed[0], 1.0, h11)
        h22 = jnp.where(fixed[1], 1.0, h22)
        # Shift by the smallest eigenvalue of [[h11, h12], [h12, h22]] (closed form).
        half_gap = jnp.sqrt(0.25 * (h11 - h22) ** 2 + h12**2)
        shift = jnp.maximum(0.0, half_gap - 0.5 * (h11 + h22)) + 1e-9 * (
            jnp.abs(h11) + jnp.abs(h22) + TINY
        )
        a11, a22 = h11 + shift, h22 + shift
        det = a11 * a22 - h12**2
        step = jnp.stack([a22 * grad[0] - h12 * grad[1], a11 * grad[1] - h12 * grad[0]]) / det
        step = jnp.where(jnp.isfinite(step), step, 0.0)
        trials = clip01(st - NEWTON_STEP_LENGTHS[:, None] * step)
        trial_values = jnp.sum(
            (bezier.evaluate(a, trials[:, 0]) - bezier.evaluate(b, trials[:, 1])) ** 2, axis=-1
        )
        best = jnp.argmin(trial_values)
        better = trial_values[best] < value
        return (
            jnp.where(better, trials[best], st),
            jnp.where(better, trial_values[best], value),
        )

    def refine(st0):
        value0 = jnp.sum((at(a, st0[0]) - at(b, st0[1])) ** 2)
        return jax.lax.fori_loop(0, refine_steps, newton, (st0, value0))

    return jax.vmap(refine)(starts)


def local_min_pair(a, b, num_samples, num_starts, refine_steps):
    """[`local_min_distance`][jaxbez.distance.tracking.local_min_distance] of one pair ``a (n+1,
    d)``, ``b (m+1, d)``, unchecked.

    Returns:
        ``(distance, s, t)``, each ``()``; differentiable in ``a`` and ``b`` with the
        parameters held fixed.
    """
    stop = jax.lax.stop_gradient
    a0, b0 = stop(a), stop(b)
    starts, _ = closest_grid_pairs(a0, b0, num_samples, num_starts)
    refined, values = refine_pairs(a0, b0, starts, refine_steps)
    st = stop(refined[jnp.argmin(values)])
    return safe_norm(bezier.evaluate(a, st[:1])[0] - bezier.evaluate(b, st[1:])[0]), st[0], st[1]


def tracked_distances(a, b, trackers, refine_steps):
    """Distances ``(K,)`` at the tracked local minima ``trackers (K, 2)`` of one pair.

    Each tracker is refined by ``refine_steps`` Newton steps at the current curves
    and stays in its slot, so that row ``k`` follows one local minimum: a smooth
    function of the control points while that minimum exists (the minimum over
    slots is not, where two minima swap). The gradient holds the refined
    parameters fixed, as in [`local_min_distance`][jaxbez.distance.tracking.local_min_distance].
    """
    stop = jax.lax.stop_gradient
    refined, _ = refine_pairs(stop(a), stop(b), stop(trackers), refine_steps)
    refined = stop(refined)
    return safe_norm(bezier.evaluate(a, refined[:, 0]) - bezier.evaluate(b, refined[:, 1]))


def update_trackers(a, b, trackers, num_samples, refine_steps, same=1e-3):
    """Refines ``trackers (K, 2)`` and lets the grid's closest pair take a slot.

    The closest pair of a ``num_samples`` grid, refined, replaces a slot that
    duplicates another (parameters within ``same``) or, if it lies in a new basin
    closer than every tracked minimum, the slot of the farthest minimum. Not
    differentiated; call it between solver iterations, never inside a line search.
    """
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    count = trackers.shape[0]
    grid_start, _ = closest_grid_pairs(a, b, num_samples, 1)
    refined, values = refine_pairs(a, b, jnp.concatenate([trackers, grid_start]), refine_steps)
    slots, slot_values, new, new_value = (
        refined[:count],
        values[:count],
        refined[count],
        values[count],
    )
    close = jnp.max(jnp.abs(slots[:, None, :] - slots[None, :, :]), axis=-1) < same
    duplicate = jnp.any(jnp.tril(close, -1), axis=1)
    distinct = ~jnp.any(jnp.max(jnp.abs(slots - new), axis=-1) < same)
    target = jnp.argmax(jnp.where(duplicate, jnp.inf, slot_values))
    replace = distinct & (jnp.any(duplicate) | (new_value < jnp.min(slot_values)))
    return jnp.where(replace & (jnp.arange(count) == target)[:, None], new, slots)


def refine_trackers(a, b, trackers, refine_steps):
    """Refines ``trackers (K, 2)`` by Newton steps only: `update_trackers`
    without its grid search (cheaper; no new basin can take a slot). Not
    differentiated."""
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    return refine_pairs(a, b, trackers, refine_steps)[0]


def follow_trackers(a, b, trackers, regular=1e-9):
    """Trackers ``(K, 2)`` that move with the curves to first order (differentiable).

    One Newton step on the stationarity conditions of ``|a(s) - b(t)|^2 / 2`` from
    ``trackers`` held fixed: at a stationary point the value is ``trackers`` itself,
    and its derivative with respect to the control points is the implicit
    function's, ``-H^-1 d(grad)/d(ctrl)``, so that a distance evaluated at the result
    has the second derivative of the local minimum (the solver's adjoint needs it).
    A parameter at an end of ``[0, 1]`` stays there. Returns the trackers and
    ``(K,)`` bool: the Newton matrix was regular (its determinant above ``regular``
    times its scale; otherwise the trackers are held fixed: nearly parallel paths,
    whose closest points are not isolated).
    """

    # The gradient and Hessian of |a(s) - b(t)|^2 / 2 in (s, t), in closed form from the
    # hodographs (automatic differentiation here would nest two more levels inside the
    # derivatives that the adjoint takes of the result, and compile much longer).
    st0 = jax.lax.stop_gradient(trackers)
    pa, da, dda = _point_and_derivatives(a, st0[:, 0])  # (K, d) each
    pb, db, ddb = _point_and_derivatives(b, st0[:, 1])
    diff = pa - pb

    def dot(u, v):
        return jnp.sum(u * v, -1)

    grad = jnp.stack([dot(diff, da), -dot(diff, db)], -1)  # (K, 2)
    cross = -dot(da, db)
    hess = jnp.stack(
        [
            jnp.stack([dot(da, da) + dot(diff, dda), cross], -1),
            jnp.stack([cross, dot(db, db) - dot(diff, ddb)], -1),
        ],
        -2,
    )  # (K, 2, 2)

    def one(st0, grad, hess):
        interior = (st0 > 0.0) & (st0 < 1.0)
        grad = jnp.where(interior, grad, 0.0)
        hess = jnp.where(interior[:, None] & interior[None, :], hess, jnp.eye(2))
        det = hess[0, 0] * hess[1, 1] - hess[0, 1] * hess[1, 0]
        scale = jnp.abs(hess[0, 0] * hess[1, 1]) + hess[0, 1] ** 2 + TINY
        ok = det > regular * scale
        det = jnp.where(ok, det, 1.0)
        step = (
            jnp.stack(
                [
                    hess[1, 1] * grad[0] - hess[0, 1] * grad[1],
                    hess[0, 0] * grad[1] - hess[1, 0] * grad[0],
                ]
            )
            / det
        )
        return st0 - jnp.where(ok, step, 0.0), ok

    return jax.vmap(one)(st0, grad, hess)


def _point_and_derivatives(ctrl, s):
    """``P(s), P'(s), P''(s)``, each ``(K, d)``, for ``ctrl (n+1, d)`` at ``s (K,)``
    (a derivative of an order above ``n`` is zero)."""
    out, points = [], ctrl
    for _ in range(3):
        if points.shape[-2] == 0:
            out.append(jnp.zeros((s.shape[0], ctrl.shape[-1]), ctrl.dtype))
            continue
        out.append(bezier.evaluate(points, s))
        n = points.shape[-2] - 1
        points = n * (points[1:] - points[:-1])
    return tuple(out)


def initial_trackers(a, b, num_samples, num_starts, num_trackers, same=1e-3):
    """``(num_trackers, 2)`` refined local minima from the block grid, best first.

    Blocks that refine to an already chosen minimum (parameters within ``same``)
    come after the distinct ones.
    """
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    starts, _ = closest_grid_pairs(a, b, num_samples, num_starts)
    refined, values = refine_pairs(a, b, starts, 4)
    order = jnp.argsort(values)
    refined, values = refined[order], values[order]
    close = jnp.max(jnp.abs(refined[:, None, :] - refined[None, :, :]), axis=-1) < same
    duplicate = jnp.any(jnp.tril(close, -1), axis=1)
    return refined[jnp.argsort(duplicate, stable=True)[:num_trackers]]


def local_min_distance(
    a: ControlPoints,
    b: ControlPoints,
    *,
    num_samples: int = 32,
    num_starts: int = 4,
    refine_steps: int = 4,
) -> tuple[Array, Array, Array]:
    """Cheap differentiable distance between two curves: an upper bound, often exact.

    A ``num_samples x num_samples`` grid of parameter pairs is cut into
    ``num_starts x num_starts`` blocks; the closest pair of each block is refined by
    ``refine_steps`` projected Newton steps on ``(s, t)`` in the unit square (each
    kept only if it lowers the distance), and the best refined pair wins. The
    result is the distance of two actual curve points, so it is never below the
    true minimum; it equals it when
    the grid's closest pair lies in the basin of the global minimum (for paths a
    few curve-widths apart at the paper's scale, nearly always; a certified check
    with [`min_distance`][jaxbez.distance.min_distance] afterwards catches the rest). The gradient
    holds the closest parameters fixed (envelope theorem), exact where the minimiser is unique and
    interior or at a corner.

    Args:
        a: ``(..., n+1, d)`` control points.
        b: ``(..., m+1, d)`` control points; batch axes broadcast.
        num_samples: grid size per curve (static, >= 2).
        num_starts: blocks per parameter axis (static, ``1 <= num_starts <=
            num_samples``): ``num_starts**2`` refined starts.
        refine_steps: Newton steps per start (static, >= 0).

    Returns:
        ``(distance, s, t)``, each ``(...)``: ``|a(s) - b(t)|`` in the unit of the
        curves and the parameters of the two points.
    """
    a, b, _ = check_pair(a, b)
    num_samples = as_count(num_samples, "num_samples", 2)
    num_starts = as_count(num_starts, "num_starts", 1, num_samples)
    refine_steps = as_count(refine_steps, "refine_steps", 0)
    return _local_jit(a, b, num_samples, num_starts, refine_steps)


@functools.partial(jax.jit, static_argnums=(2, 3, 4))
def _local_jit(a, b, num_samples, num_starts, refine_steps):
    batch = a.shape[:-2]
    a, b = a.reshape(-1, *a.shape[-2:]), b.reshape(-1, *b.shape[-2:])
    out = jax.vmap(lambda x, y: local_min_pair(x, y, num_samples, num_starts, refine_steps))(a, b)
    return tuple(x.reshape(batch) for x in out)
