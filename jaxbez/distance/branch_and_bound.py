"""Certified minimum distance between two curves: branch and bound on sub-curves.

[`min_distance`][jaxbez.distance.branch_and_bound.min_distance] (checked, batched, with a retry of
the pairs that did not converge) and `search`, the branch and bound of one curve pair, unchecked, to
be ``vmap``-ped inside other compiled code (the solver's final check). ``docs/distance.md`` has the
algorithm and its bounds.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier
from jaxbez._checks import as_count, check_pair, check_positive, is_concrete
from jaxbez._numerics import EPS, safe_norm
from jaxbez._types import Array, ControlPoints
from jaxbez.distance.pairs import pair_indices, require_group
from jaxbez.distance.segments import clip01, pair_bounds


class DistanceResult(NamedTuple):
    """Certified enclosure of the minimum distance between two curves.

    Every field has the broadcast batch shape ``(...)`` of the two inputs.

    Attributes:
        lower: a lower bound of the true minimum distance; certified whatever the
            budget (it covers every part of the parameter square, explored or not).
        upper: ``|a(s) - b(t)|``, the best distance found on the curves.
        s: parameter on ``a`` of the best pair found, in ``[0, 1]``.
        t: parameter on ``b`` of the best pair found, in ``[0, 1]``.
        converged: ``upper - lower <= tol``.
        iterations: branch-and-bound iterations used.
    """

    lower: Array
    upper: Array
    s: Array
    t: Array
    converged: Array
    iterations: Array


class Frontier(NamedTuple):
    """Fixed-capacity set of piece pairs still to explore (one curve pair)."""

    a: Array  # (C, n+1, d) pieces of curve a
    b: Array  # (C, m+1, d) pieces of curve b
    s0: Array  # (C,) start of the parameter interval on a
    t0: Array  # (C,) start on b
    depth: Array  # (C,) subdivision depth (both curves); interval width 2**-depth
    lower: Array  # (C,) lower bound; +inf marks an empty slot


class SearchState(NamedTuple):
    frontier: Frontier
    upper: Array  # () best distance found
    s: Array  # ()
    t: Array  # ()
    retired_lower: Array  # () min lower bound of pieces pruned or dropped
    iteration: Array  # () int


def _rounding_allowance(scale, depth, n, m):
    """Bound on the float64 error of piece control points and bounds (metres).

    Each halving adds at most ``n`` roundings of relative size ``eps`` of the largest
    coordinate; the bound itself costs a few more.
    """
    return 2.0 * EPS * scale * (16.0 + (n + m + 2) * depth)


def _children(frontier: Frontier, idx):
    """The four children (a-half x b-half) of each selected slot: ``(K, 4, ...)``."""
    a, b = frontier.a[idx], frontier.b[idx]
    half = jnp.full(idx.shape, 0.5)
    a_halves = jnp.stack(bezier.split(a, half), 1)  # (K, 2, n+1, d)
    b_halves = jnp.stack(bezier.split(b, half), 1)
    width = 0.5 ** (frontier.depth[idx] + 1)
    offsets = jnp.array([0.0, 1.0])
    s0 = frontier.s0[idx][:, None] + offsets * width[:, None]  # (K, 2)
    t0 = frontier.t0[idx][:, None] + offsets * width[:, None]
    ia, ib = jnp.meshgrid(jnp.arange(2), jnp.arange(2), indexing="ij")
    ia, ib = ia.ravel(), ib.ravel()  # (4,)
    return (
        a_halves[:, ia].reshape(-1, *a.shape[1:]),
        b_halves[:, ib].reshape(-1, *b.shape[1:]),
        s0[:, ia].ravel(),
        t0[:, ib].ravel(),
        jnp.repeat(frontier.depth[idx] + 1, 4),
    )


def _piece_bounds(a, b, scale, pa, pb, s0, t0, depth):
    """Bounds of ``K`` piece pairs ``pa (K, n+1, d)``, ``pb (K, m+1, d)`` of ``a`` and ``b``.

    Returns:
        ``(lower, upper, s, t)``, each ``(K,)``: a certified lower bound of each piece
        pair's distance (with the rounding allowance), and the distance ``upper`` of
        the candidate curve points at ``(s, t)``.
    """
    n, m = a.shape[0] - 1, b.shape[0] - 1

    def bound(pa, pb, s0, t0, depth):
        lower, u, v = pair_bounds(pa, pb)
        lower = lower - _rounding_allowance(scale, depth, n, m)
        width = 0.5**depth
        s = clip01(s0 + u * width)
        t = clip01(t0 + v * width)
        upper = safe_norm(bezier.evaluate(a, s[None])[0] - bezier.evaluate(b, t[None])[0])
        return lower, upper, s, t

    return jax.vmap(bound)(pa, pb, s0, t0, depth)


def _initial_state(a, b, scale, *, capacity, initial_depth) -> SearchState:
    """All pairs of the ``2**initial_depth`` pieces of each curve, sorted by lower bound."""
    pieces = 2**initial_depth
    ia, ib = np.meshgrid(np.arange(pieces), np.arange(pieces), indexing="ij")
    ia, ib = ia.ravel(), ib.ravel()
    pa, pb = bezier.subdivide(a, initial_depth)[ia], bezier.subdivide(b, initial_depth)[ib]
    s0 = jnp.asarray(ia / pieces, dtype=jnp.float64)
    t0 = jnp.asarray(ib / pieces, dtype=jnp.float64)
    depth = jnp.full(ia.shape, initial_depth)
    lower, upper, s, t = _piece_bounds(a, b, scale, pa, pb, s0, t0, depth)
    best = jnp.argmin(upper)

    def pad(x, fill):
        return jnp.concatenate([x, jnp.full((capacity - x.shape[0], *x.shape[1:]), fill, x.dtype)])

    # The frontier is kept sorted by lower bound (empty slots last): its first
    # `batch` slots are the most promising ones.
    order = jnp.argsort(lower)
    frontier = Frontier(
        pad(pa[order], 0.0),
        pad(pb[order], 0.0),
        pad(s0[order], 0.0),
        pad(t0[order], 0.0),
        pad(depth[order], 0),
        pad(lower[order], jnp.inf),
    )
    return SearchState(
        frontier, upper[best], s[best], t[best], jnp.array(jnp.inf), jnp.array(0, jnp.int32)
    )


def _sorted_merge(pool_lower, *, capacity, batch):
    """Pool indices by rank of ``pool_lower (capacity + 3 batch,)``.

    The pool is the frontier without its first ``batch`` slots (sorted already:
    masking keeps it so, the hopeless are a suffix), then the ``4 batch`` children.
    Only the children are sorted, then merged (ties: frontier first, then by index;
    the order a stable sort of the whole pool gives).
    """
    rest = capacity - batch
    rest_lower, child_lower = pool_lower[:rest], pool_lower[rest:]
    child_order = jnp.argsort(child_lower)
    child_sorted = child_lower[child_order]
    count = functools.partial(jnp.searchsorted, method="compare_all")
    position = jnp.concatenate(
        [
            jnp.arange(rest) + count(child_sorted, rest_lower, "left"),  # children below
            jnp.arange(4 * batch) + count(rest_lower, child_sorted, "right"),  # rest at or below
        ]
    )
    source = jnp.concatenate([jnp.arange(rest), rest + child_order])
    return jnp.zeros_like(source).at[position].set(source)


def _branch(st: SearchState, a, b, scale, tol, *, capacity, batch) -> SearchState:
    """One iteration: split the ``batch`` most promising piece pairs into four each."""
    fr = st.frontier
    idx = jnp.arange(batch)  # the `batch` most promising slots (sorted frontier)
    parent_active = jnp.isfinite(fr.lower[idx])
    ca, cb, cs0, ct0, cdepth = _children(fr, idx)
    c_lower, c_upper, c_s, c_t = _piece_bounds(a, b, scale, ca, cb, cs0, ct0, cdepth)
    live = jnp.repeat(parent_active, 4)
    c_lower = jnp.where(live, c_lower, jnp.inf)
    c_upper = jnp.where(live, c_upper, jnp.inf)
    best = jnp.argmin(c_upper)
    improved = c_upper[best] < st.upper
    upper = jnp.where(improved, c_upper[best], st.upper)
    s = jnp.where(improved, c_s[best], st.s)
    t = jnp.where(improved, c_t[best], st.t)

    # Pool = frontier without the parents (its first `batch` slots), plus the children.
    pool = Frontier(
        jnp.concatenate([fr.a[batch:], ca]),
        jnp.concatenate([fr.b[batch:], cb]),
        jnp.concatenate([fr.s0[batch:], cs0]),
        jnp.concatenate([fr.t0[batch:], ct0]),
        jnp.concatenate([fr.depth[batch:], cdepth]),
        jnp.concatenate([fr.lower[batch:], c_lower]),
    )
    # Retire what cannot bring the gap below tol; keep their bounds.
    hopeless = pool.lower >= upper - tol
    retired = jnp.minimum(st.retired_lower, jnp.min(jnp.where(hopeless, pool.lower, jnp.inf)))
    pool_lower = jnp.where(hopeless, jnp.inf, pool.lower)
    # Keep the `capacity` best, sorted; what falls off keeps its bound in `retired`.
    order = _sorted_merge(pool_lower, capacity=capacity, batch=batch)
    retired = jnp.minimum(retired, pool_lower[order[capacity]])  # pool: capacity + 3 batch
    keep = order[:capacity]
    frontier = Frontier(
        pool.a[keep],
        pool.b[keep],
        pool.s0[keep],
        pool.t0[keep],
        pool.depth[keep],
        pool_lower[keep],
    )
    return SearchState(frontier, upper, s, t, retired, st.iteration + 1)


def search(a, b, tol, *, capacity, batch, max_iterations, initial_depth) -> DistanceResult:
    """Branch and bound for one curve pair ``a (n+1, d)``, ``b (m+1, d)``; no checks.

    What [`min_distance`][jaxbez.distance.branch_and_bound.min_distance] runs for each pair (without
    its retry), to be ``vmap``-ped inside other compiled code. ``tol`` (metres, ``()``) and
    ``max_iterations`` may be traced; ``capacity``, ``batch`` and ``initial_depth`` are static (see
    [`min_distance`][jaxbez.distance.branch_and_bound.min_distance]).

    Returns:
        A [`DistanceResult`][jaxbez.distance.branch_and_bound.DistanceResult] of shape ``()``.
    """
    scale = jnp.maximum(jnp.max(jnp.abs(a)), jnp.max(jnp.abs(b)))
    state = _initial_state(a, b, scale, capacity=capacity, initial_depth=initial_depth)

    def global_lower(st: SearchState):
        return jnp.minimum(jnp.min(st.frontier.lower), st.retired_lower)

    def not_done(st: SearchState):
        active = jnp.any(jnp.isfinite(st.frontier.lower))
        return (st.upper - global_lower(st) > tol) & active & (st.iteration < max_iterations)

    def step(st: SearchState):
        return _branch(st, a, b, scale, tol, capacity=capacity, batch=batch)

    state = jax.lax.while_loop(not_done, step, state)
    lower = jnp.clip(global_lower(state), 0.0, state.upper)
    return DistanceResult(
        lower, state.upper, state.s, state.t, state.upper - lower <= tol, state.iteration
    )


@functools.partial(jax.jit, static_argnames=("capacity", "batch", "initial_depth"))
def _min_distance_flat(a, b, tol, *, capacity, batch, max_iterations, initial_depth):
    one_pair = functools.partial(
        search,
        capacity=capacity,
        batch=batch,
        max_iterations=max_iterations,
        initial_depth=initial_depth,
    )
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    return jax.vmap(one_pair, in_axes=(0, 0, None))(a, b, tol)


def min_distance(
    a: ControlPoints,
    b: ControlPoints,
    *,
    tol: float = 1e-6,
    capacity: int = 64,
    batch: int = 8,
    max_iterations: int = 200,
    initial_depth: int = 2,
    retry: bool = True,
) -> DistanceResult:
    """Certified minimum distance ``min over (s, t) of |a(s) - b(t)|``.

    Branch and bound over pairs of sub-curves. Each pair gets a lower bound from
    the convex hulls of its control points (the larger of an axis-aligned box
    bound and a chord-capsule bound, made exact for segments by a convex-duality
    certificate), and an upper bound from the curves evaluated at a candidate
    closest pair. Each iteration splits the ``batch`` pairs with the smallest
    lower bounds into four; pairs that cannot improve the answer by more than
    ``tol`` are retired with their bound. The frontier has a fixed ``capacity``;
    pairs that overflow it are also retired with their bound, so ``lower`` stays
    certified whatever the budget. Bounds include a float64 rounding allowance.
    ``docs/distance.md`` has the details.

    Args:
        a: ``(..., n+1, d)`` control points.
        b: ``(..., m+1, d)`` control points; the batch axes broadcast against
            ``a``'s and the degrees may differ.
        tol: absolute target for ``upper - lower``, in the unit of the curves.
        capacity: frontier size (static).
        batch: piece pairs split per iteration (static, ``<= capacity``).
        max_iterations: budget (a new value does not compile again, unlike the
            other budgets, which size the frontier).
        initial_depth: both curves are first cut into ``2**initial_depth``
            pieces (static; ``4**initial_depth <= capacity``).
        retry: when the inputs are concrete (not under ``jit``), re-run the pairs
            that did not converge once, with 4x ``capacity`` and ``batch`` and 2x
            ``max_iterations``. Under ``vmap`` the whole batch runs as long as its
            slowest pair, so a small default budget plus a retry of the few hard
            pairs (long near-ties, e.g. paths flown side by side) is faster than a
            large budget for all; see ``docs/distance.md``.

    Returns:
        A [`DistanceResult`][jaxbez.distance.branch_and_bound.DistanceResult] of the broadcast batch
        shape, with ``lower <= true minimum <= upper = |a(s) - b(t)|`` and, when ``converged``,
        ``upper - lower <= tol``. Under ``jax.grad`` (and ``jvp``), ``lower`` and ``upper`` have the
        envelope gradient: that of ``|a(s) - b(t)|`` at the closest points found, with ``(s, t)``
        held fixed (exact where the closest pair is unique; the search is not differentiated).

    Raises:
        ValueError: bad shapes, mismatched dimensions, non-positive ``tol``, or
            inconsistent budget settings.

    Examples:
        >>> a = jnp.array([[0.0, 0.0], [1.0, 0.0]])
        >>> b = jnp.array([[0.0, 1.0], [1.0, 2.0]])
        >>> float(min_distance(a, b).upper)
        1.0
    """
    a, b, shape = check_pair(a, b)
    check_positive(tol, "tol")
    capacity = as_count(capacity, "capacity", 1)
    initial_depth = as_count(initial_depth, "initial_depth", 0, 8)
    batch = as_count(batch, "batch", 1, capacity)
    max_iterations = as_count(max_iterations, "max_iterations", 0)
    if 4**initial_depth > capacity:
        raise ValueError(
            f"4**initial_depth = {4**initial_depth} piece pairs do not fit capacity {capacity}."
        )
    size = int(np.prod(shape, dtype=np.int64))
    a, b = a.reshape(size, *a.shape[-2:]), b.reshape(size, *b.shape[-2:])
    tol = jnp.asarray(tol, dtype=jnp.float64)
    budget = dict(capacity=capacity, batch=batch, max_iterations=max_iterations)
    flat = _min_distance_flat(a, b, tol, initial_depth=initial_depth, **budget)
    concrete = is_concrete(flat.converged) and is_concrete(tol)
    if retry and concrete and not bool(jnp.all(flat.converged)):
        again = np.flatnonzero(~np.asarray(flat.converged))
        bigger = dict(capacity=4 * capacity, batch=4 * batch, max_iterations=2 * max_iterations)
        second = _min_distance_flat(a[again], b[again], tol, initial_depth=initial_depth, **bigger)
        # Both runs are certified: keep the better bound of each side.
        first = jax.tree.map(lambda x: x[again], flat)
        keep_first = first.upper < second.upper
        upper = jnp.where(keep_first, first.upper, second.upper)
        lower = jnp.minimum(jnp.maximum(first.lower, second.lower), upper)
        merged = DistanceResult(
            lower=lower,
            upper=upper,
            s=jnp.where(keep_first, first.s, second.s),
            t=jnp.where(keep_first, first.t, second.t),
            converged=upper - lower <= tol,
            iterations=first.iterations + second.iterations,
        )
        flat = jax.tree.map(lambda full, part: full.at[again].set(part), flat, merged)
    flat = _with_envelope_gradient(flat, a, b)
    return jax.tree.map(lambda x: x.reshape(shape), flat)


def _with_envelope_gradient(result: DistanceResult, a: Array, b: Array) -> DistanceResult:
    """``lower`` and ``upper`` with the gradient of ``|a(s) - b(t)|`` at the pair found.

    The search itself is not differentiated (``stop_gradient``); by the envelope
    theorem the derivative of the minimum distance with respect to the control points
    is that of the distance between the closest points with ``(s, t)`` held fixed,
    exact where the closest pair is unique. The values are unchanged (``x + (d - d)``).
    """
    # Non-finite control points give non-finite parameters: evaluate anywhere
    # valid and leave those values alone (they are already marked by the search).
    s, t = (
        jnp.clip(jnp.nan_to_num(jax.lax.stop_gradient(u)), 0.0, 1.0) for u in (result.s, result.t)
    )
    point_a = jnp.einsum("ki,kid->kd", bezier.bernstein(a.shape[-2] - 1, s), a)
    point_b = jnp.einsum("ki,kid->kd", bezier.bernstein(b.shape[-2] - 1, t), b)
    distance = safe_norm(point_a - point_b)
    moving = jnp.where(jnp.isfinite(distance), distance - jax.lax.stop_gradient(distance), 0.0)
    return result._replace(lower=result.lower + moving, upper=result.upper + moving)


def pairwise_min_distance(ctrl: ControlPoints, **kwargs) -> DistanceResult:
    """Certified minimum distance for every pair of curves in a group.

    Args:
        ctrl: ``(..., m, n+1, d)`` control points of ``m`` curves.
        **kwargs: passed to [`min_distance`][jaxbez.distance.branch_and_bound.min_distance]
            (``tol``, budgets).

    Returns:
        A [`DistanceResult`][jaxbez.distance.branch_and_bound.DistanceResult] with batch shape
        ``(..., m (m-1) / 2)``; pair ``k`` is ``(pair_indices(m)[0][k], pair_indices(m)[1][k])``.
    """
    ctrl = require_group(ctrl)
    i, j = pair_indices(ctrl.shape[-3])
    return min_distance(ctrl[..., i, :, :], ctrl[..., j, :, :], **kwargs)
