"""Distance between Bézier curves: certified, differentiable, and the paper's.

Three tools for the path-to-path separation ``min over (s, t) |a(s) - b(t)|``:

* :func:`min_distance` -- a **certified** enclosure ``lower <= true minimum <= upper``
  by branch and bound on subdivided control polygons. Use it to check paths.
* :func:`separation` -- a **differentiable** estimate from a fixed-depth subdivision
  (the closest pair of control-polygon segments), with the error bound
  :func:`separation_margin`: ``separation - margin <= true minimum <= separation +
  margin``. Use it inside an optimiser: ``separation - margin >= E_min`` implies the
  continuous constraint.
* :func:`certified_separation` and :func:`pruned_certified_separation` -- a
  **differentiable certified lower bound** (each segment pair charged only the
  deviation of its own pieces); the pruned version examines only the closest piece
  pairs exactly, which makes fine depths affordable.
* :func:`local_min_distance` -- a cheap **differentiable upper bound**: the closest
  pair of a sample grid refined by projected Newton steps on ``(s, t)``; exact when
  the grid lands in the global minimum's basin. The solver's in-loop separation.
* :func:`paper_min_distance` -- the paper's procedure (Section III-B), kept for
  comparison: neither exact nor a bound.

Shapes: curves ``a (..., n+1, d)`` and ``b (..., m+1, d)`` (degrees may differ, batch
axes broadcast); distances in the unit of the control points (metres for paths).
The algorithms and their bounds are written up in ``docs/distance.md``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier
from jaxbez._types import Array, ControlPoints
from jaxbez.bezier import _EPS, _as_ctrl, _evaluate, _safe_norm, _split, _subdivide

__all__ = [
    "DistanceResult",
    "certified_separation",
    "local_min_distance",
    "min_distance",
    "pair_indices",
    "pairwise_certified_separation",
    "pairwise_min_distance",
    "pairwise_separation",
    "paper_min_distance",
    "polygon_deviation",
    "pruned_certified_separation",
    "separation",
    "separation_margin",
]

_TINY = 1e-300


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


# ------------------------------------------------------- segments and points


def _clip01(x):
    return jnp.clip(x, 0.0, 1.0)


def _segment_params(p0, p1, q0, q1):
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
    u_inner = _clip01((b * f - c * e) / jnp.where(general, denom, 1.0))
    v_inner = _clip01((b * u_inner + f) / safe_e)
    u = jnp.stack(
        [u_inner, jnp.zeros_like(a), jnp.ones_like(a), _clip01(-c / safe_a),
         _clip01((b - c) / safe_a)], -1,
    )  # fmt: skip
    v = jnp.stack(
        [v_inner, _clip01(f / safe_e), _clip01((b + f) / safe_e), jnp.zeros_like(a),
         jnp.ones_like(a)], -1,
    )  # fmt: skip
    diff = r[..., None, :] + u[..., None] * d1[..., None, :] - v[..., None] * d2[..., None, :]
    best = jnp.argmin(jnp.sum(diff * diff, -1), axis=-1)[..., None]
    return (jnp.take_along_axis(u, best, -1)[..., 0], jnp.take_along_axis(v, best, -1)[..., 0])


def _segment_lower_bound(p0, p1, q0, q1):
    """Certified lower bound of the squared segment distance, and its candidate.

    ``f(u, v) = |p(u) - q(v)|**2`` is convex on the box ``[0, 1]**2``, so for any
    candidate ``x``, ``min f >= f(x) + min_y grad f(x) . (y - x)`` (the Frank-Wolfe
    gap). At the exact minimiser the gap is zero, so the bound is tight for a good
    candidate and valid for any.

    Returns:
        ``(lower_squared, squared, u, v)``, each of the batch shape.
    """
    u, v = _segment_params(p0, p1, q0, q1)
    u, v = jax.lax.stop_gradient(u), jax.lax.stop_gradient(v)
    d1, d2 = p1 - p0, q1 - q0
    diff = p0 + u[..., None] * d1 - q0 - v[..., None] * d2
    squared = jnp.sum(diff * diff, -1)
    grad_u = 2.0 * jnp.sum(diff * d1, -1)
    grad_v = -2.0 * jnp.sum(diff * d2, -1)
    gap = grad_u * u - jnp.minimum(grad_u, 0.0) + grad_v * v - jnp.minimum(grad_v, 0.0)
    return squared - gap, squared, u, v


def _segment_distance(p0, p1, q0, q1):
    """Segment-to-segment distance, differentiable through the closest pair.

    The closest parameters are held fixed (``stop_gradient``), which gives the
    exact gradient wherever the closest pair is unique (envelope theorem).
    """
    u, v = _segment_params(p0, p1, q0, q1)
    u, v = jax.lax.stop_gradient(u), jax.lax.stop_gradient(v)
    diff = p0 + u[..., None] * (p1 - p0) - q0 - v[..., None] * (q1 - q0)
    return _safe_norm(diff), u, v


def _point_segment_distance(x, p0, p1):
    """Distance from points ``x (..., d)`` to segment ``p0 p1`` (an over-estimate by
    at most rounding: any point of the segment gives an upper value)."""
    d = p1 - p0
    length2 = jnp.sum(d * d, -1)
    t = _clip01(jnp.sum((x - p0) * d, -1) / jnp.where(length2 > 0, length2, 1.0))
    return _safe_norm(x - p0 - t[..., None] * d)


# -------------------------------------------------------- piece-pair bounds


def _capsule(piece):
    """Chord ``(p0, p1)`` of a piece ``(..., n+1, d)`` and the radius of a capsule
    around it holding all control points (hence the curve)."""
    p0, p1 = piece[..., 0, :], piece[..., -1, :]
    radius = jnp.max(_point_segment_distance(piece, p0[..., None, :], p1[..., None, :]), -1)
    return p0, p1, radius


def _box_distance(a, b):
    """Distance between the axis-aligned boxes of two control polygons."""
    gap = jnp.maximum(
        jnp.min(b, -2) - jnp.max(a, -2),
        jnp.min(a, -2) - jnp.max(b, -2),
    )
    return _safe_norm(jnp.maximum(gap, 0.0))


def _pair_bounds(a, b):
    """Lower bound of the distance between pieces ``a`` and ``b`` (no rounding
    allowance) and chord parameters ``(u, v)`` of a candidate closest pair."""
    origin = a[..., :1, :]  # local coordinates: small numbers, small rounding
    a, b = a - origin, b - origin
    pa0, pa1, ra = _capsule(a)
    pb0, pb1, rb = _capsule(b)
    lower_squared, _, u, v = _segment_lower_bound(pa0, pa1, pb0, pb1)
    capsule = jnp.sqrt(jnp.maximum(lower_squared, 0.0)) - ra - rb
    return jnp.maximum(capsule, _box_distance(a, b)), u, v


# ------------------------------------------------------------ branch and bound


class _Frontier(NamedTuple):
    """Fixed-capacity set of piece pairs still to explore (one curve pair)."""

    a: Array  # (C, n+1, d) pieces of curve a
    b: Array  # (C, m+1, d) pieces of curve b
    s0: Array  # (C,) start of the parameter interval on a
    t0: Array  # (C,) start on b
    depth: Array  # (C,) subdivision depth (both curves); interval width 2**-depth
    lower: Array  # (C,) lower bound; +inf marks an empty slot


class _SearchState(NamedTuple):
    frontier: _Frontier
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
    return 2.0 * _EPS * scale * (16.0 + (n + m + 2) * depth)


def _children(frontier: _Frontier, idx):
    """The four children (a-half x b-half) of each selected slot: ``(K, 4, ...)``."""
    a, b = frontier.a[idx], frontier.b[idx]
    half = jnp.full(idx.shape, 0.5)
    a_halves = jnp.stack(_split(a, half), 1)  # (K, 2, n+1, d)
    b_halves = jnp.stack(_split(b, half), 1)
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


def _search(a, b, tol, *, capacity, batch, max_iterations, initial_depth):
    """Branch and bound for one curve pair ``a (n+1, d)``, ``b (m+1, d)``."""
    n, m = a.shape[0] - 1, b.shape[0] - 1
    scale = jnp.maximum(jnp.max(jnp.abs(a)), jnp.max(jnp.abs(b)))

    def bound(pa, pb, s0, t0, depth):
        lower, u, v = _pair_bounds(pa, pb)
        lower = lower - _rounding_allowance(scale, depth, n, m)
        width = 0.5**depth
        s = _clip01(s0 + u * width)
        t = _clip01(t0 + v * width)
        upper = _safe_norm(_evaluate(a, s[None])[0] - _evaluate(b, t[None])[0])
        return lower, upper, s, t

    def bound_many(pa, pb, s0, t0, depth):
        return jax.vmap(bound)(pa, pb, s0, t0, depth)

    # Initial frontier: all pairs of the 2**initial_depth pieces of each curve.
    pieces = 2**initial_depth
    ia, ib = np.meshgrid(np.arange(pieces), np.arange(pieces), indexing="ij")
    ia, ib = ia.ravel(), ib.ravel()
    pa, pb = _subdivide(a, initial_depth)[ia], _subdivide(b, initial_depth)[ib]
    s0 = jnp.asarray(ia / pieces, dtype=jnp.float64)
    t0 = jnp.asarray(ib / pieces, dtype=jnp.float64)
    depth = jnp.full(ia.shape, initial_depth)
    lower, upper, s, t = bound_many(pa, pb, s0, t0, depth)
    best = jnp.argmin(upper)

    def pad(x, fill):
        return jnp.concatenate([x, jnp.full((capacity - x.shape[0], *x.shape[1:]), fill, x.dtype)])

    # The frontier is kept sorted by lower bound (empty slots last): its first
    # `batch` slots are the most promising ones.
    order = jnp.argsort(lower)
    frontier = _Frontier(
        pad(pa[order], 0.0), pad(pb[order], 0.0), pad(s0[order], 0.0), pad(t0[order], 0.0),
        pad(depth[order], 0), pad(lower[order], jnp.inf),
    )  # fmt: skip
    state = _SearchState(
        frontier, upper[best], s[best], t[best], jnp.array(jnp.inf), jnp.array(0, jnp.int32)
    )

    def global_lower(st: _SearchState):
        return jnp.minimum(jnp.min(st.frontier.lower), st.retired_lower)

    def not_done(st: _SearchState):
        active = jnp.any(jnp.isfinite(st.frontier.lower))
        return (st.upper - global_lower(st) > tol) & active & (st.iteration < max_iterations)

    def step(st: _SearchState):
        fr = st.frontier
        idx = jnp.arange(batch)  # the `batch` most promising slots (sorted frontier)
        parent_active = jnp.isfinite(fr.lower[idx])
        ca, cb, cs0, ct0, cdepth = _children(fr, idx)
        c_lower, c_upper, c_s, c_t = bound_many(ca, cb, cs0, ct0, cdepth)
        live = jnp.repeat(parent_active, 4)
        c_lower = jnp.where(live, c_lower, jnp.inf)
        c_upper = jnp.where(live, c_upper, jnp.inf)
        best = jnp.argmin(c_upper)
        improved = c_upper[best] < st.upper
        upper = jnp.where(improved, c_upper[best], st.upper)
        s = jnp.where(improved, c_s[best], st.s)
        t = jnp.where(improved, c_t[best], st.t)

        # Pool = frontier without the parents (its first `batch` slots), plus the children.
        pool = _Frontier(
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
        # The rest of the frontier is sorted already (masking keeps it so: the hopeless
        # are a suffix), so only the children are sorted, then merged (ties: frontier
        # first, then by index; the order a stable sort of the whole pool gives).
        rest = capacity - batch
        rest_lower, child_lower = pool_lower[:rest], pool_lower[rest:]
        child_order = jnp.argsort(child_lower)
        child_sorted = child_lower[child_order]
        count = functools.partial(jnp.searchsorted, method="compare_all")
        position = jnp.concatenate([
            jnp.arange(rest) + count(child_sorted, rest_lower, "left"),  # children below
            jnp.arange(4 * batch) + count(rest_lower, child_sorted, "right"),  # rest at or below
        ])  # fmt: skip
        source = jnp.concatenate([jnp.arange(rest), rest + child_order])
        order = jnp.zeros_like(source).at[position].set(source)  # pool index by rank
        retired = jnp.minimum(retired, pool_lower[order[capacity]])  # pool: capacity + 3 batch
        keep = order[:capacity]
        frontier = _Frontier(
            pool.a[keep], pool.b[keep], pool.s0[keep], pool.t0[keep], pool.depth[keep],
            pool_lower[keep],
        )  # fmt: skip
        return _SearchState(frontier, upper, s, t, retired, st.iteration + 1)

    state = jax.lax.while_loop(not_done, step, state)
    lower = jnp.clip(global_lower(state), 0.0, state.upper)
    return DistanceResult(
        lower, state.upper, state.s, state.t, state.upper - lower <= tol, state.iteration
    )


@functools.partial(
    jax.jit, static_argnames=("capacity", "batch", "max_iterations", "initial_depth")
)
def _min_distance_flat(a, b, tol, *, capacity, batch, max_iterations, initial_depth):
    search = functools.partial(
        _search,
        capacity=capacity,
        batch=batch,
        max_iterations=max_iterations,
        initial_depth=initial_depth,
    )
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    return jax.vmap(search, in_axes=(0, 0, None))(a, b, tol)


def _check_pair(a, b):
    a, b = _as_ctrl(a, "a"), _as_ctrl(b, "b")
    if a.shape[-1] != b.shape[-1]:
        raise ValueError(
            f"a and b must have the same dimension d (axis -1); got {a.shape[-1]} and "
            f"{b.shape[-1]}."
        )
    try:
        batch = jnp.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    except ValueError as err:
        raise ValueError(
            f"batch shapes of a {a.shape[:-2]} and b {b.shape[:-2]} do not broadcast."
        ) from err
    a = jnp.broadcast_to(a, batch + a.shape[-2:])
    b = jnp.broadcast_to(b, batch + b.shape[-2:])
    return a, b, batch


def _check_positive(value, name):
    if bezier._is_concrete(value):
        v = np.asarray(value, dtype=np.float64)
        if v.shape != () or not np.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a finite scalar > 0; got {value!r}.")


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
        max_iterations: budget (static).
        initial_depth: both curves are first cut into ``2**initial_depth``
            pieces (static; ``4**initial_depth <= capacity``).
        retry: when the inputs are concrete (not under ``jit``), re-run the pairs
            that did not converge once, with 4x ``capacity`` and ``batch`` and 2x
            ``max_iterations``. Under ``vmap`` the whole batch runs as long as its
            slowest pair, so a small default budget plus a retry of the few hard
            pairs (long near-ties, e.g. paths flown side by side) is faster than a
            large budget for all; see ``docs/distance.md``.

    Returns:
        A :class:`DistanceResult` of the broadcast batch shape, with
        ``lower <= true minimum <= upper = |a(s) - b(t)|`` and, when
        ``converged``, ``upper - lower <= tol``. Not differentiable (use
        :func:`separation` for that).

    Raises:
        ValueError: bad shapes, mismatched dimensions, non-positive ``tol``, or
            inconsistent budget settings.

    Examples:
        >>> a = jnp.array([[0.0, 0.0], [1.0, 0.0]])
        >>> b = jnp.array([[0.0, 1.0], [1.0, 2.0]])
        >>> float(min_distance(a, b).upper)
        1.0
    """
    a, b, shape = _check_pair(a, b)
    _check_positive(tol, "tol")
    capacity = bezier._as_count(capacity, "capacity", 1)
    initial_depth = bezier._as_count(initial_depth, "initial_depth", 0, 8)
    batch = bezier._as_count(batch, "batch", 1, capacity)
    max_iterations = bezier._as_count(max_iterations, "max_iterations", 0)
    if 4**initial_depth > capacity:
        raise ValueError(
            f"4**initial_depth = {4**initial_depth} piece pairs do not fit capacity {capacity}."
        )
    size = int(np.prod(shape, dtype=np.int64))
    a, b = a.reshape(size, *a.shape[-2:]), b.reshape(size, *b.shape[-2:])
    tol = jnp.asarray(tol, dtype=jnp.float64)
    budget = dict(capacity=capacity, batch=batch, max_iterations=max_iterations)
    flat = _min_distance_flat(a, b, tol, initial_depth=initial_depth, **budget)
    concrete = bezier._is_concrete(flat.converged) and bezier._is_concrete(tol)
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
    return jax.tree.map(lambda x: x.reshape(shape), flat)


@functools.lru_cache(maxsize=32)
def pair_indices(num_vehicles: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(i, j)``, ``i < j``, of the ``m (m-1) / 2`` vehicle pairs, in row order."""
    i, j = np.triu_indices(num_vehicles, k=1)
    i.setflags(write=False)
    j.setflags(write=False)
    return i, j


def pairwise_min_distance(ctrl: ControlPoints, **kwargs) -> DistanceResult:
    """Certified minimum distance for every pair of curves in a group.

    Args:
        ctrl: ``(..., m, n+1, d)`` control points of ``m`` curves.
        **kwargs: passed to :func:`min_distance` (``tol``, budgets).

    Returns:
        A :class:`DistanceResult` with batch shape ``(..., m (m-1) / 2)``; pair ``k``
        is ``(pair_indices(m)[0][k], pair_indices(m)[1][k])``.
    """
    ctrl = _as_ctrl(ctrl)
    if ctrl.ndim < 3 or ctrl.shape[-3] < 2:
        raise ValueError(f"ctrl must have shape (..., m, n+1, d) with m >= 2; got {ctrl.shape}.")
    i, j = pair_indices(ctrl.shape[-3])
    return min_distance(ctrl[..., i, :, :], ctrl[..., j, :, :], **kwargs)


# ------------------------------------------------------ differentiable estimate


@functools.cache
def _jit_static(fn):
    """``jax.jit(fn)`` with its last argument (a depth) static; one wrapper per function."""
    return jax.jit(fn, static_argnums=2)


def _segments(ctrl, depth):
    """Control-polygon segments of the ``2**depth`` pieces: two ``(..., S, d)``."""
    pieces = _subdivide(ctrl, depth)  # (..., P, n+1, d)
    starts = pieces[..., :, :-1, :].reshape(*ctrl.shape[:-2], -1, ctrl.shape[-1])
    ends = pieces[..., :, 1:, :].reshape(*ctrl.shape[:-2], -1, ctrl.shape[-1])
    return starts, ends


def _separation(a, b, depth):
    a0, a1 = _segments(a, depth)
    b0, b1 = _segments(b, depth)
    # All segment pairs, without gradient, to find the closest pair ...
    dist, _, _ = _segment_distance(
        *(jax.lax.stop_gradient(x) for x in (a0[..., :, None, :], a1[..., :, None, :],
                                             b0[..., None, :, :], b1[..., None, :, :]))
    )  # fmt: skip
    flat = jnp.argmin(dist.reshape(*dist.shape[:-2], -1), axis=-1)
    i, j = jnp.divmod(flat, dist.shape[-1])

    # ... then its distance again, with gradient.
    def take(x, k):
        return jnp.take_along_axis(x, k[..., None, None], axis=-2)[..., 0, :]

    value, _, _ = _segment_distance(take(a0, i), take(a1, i), take(b0, j), take(b1, j))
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
    a, b, _ = _check_pair(a, b)
    depth = bezier._as_count(depth, "depth", 0, 12)
    return _jit_static(_separation)(a, b, depth)


_NEWTON_STEP_LENGTHS = np.array([1.0, 0.5, 0.25, 0.0625])


def _closest_grid_pairs(a, b, num_samples, num_starts):
    """Closest grid pair of each block of a ``num_starts x num_starts`` partition.

    Returns ``(starts (num_starts**2, 2), values (num_starts**2,))``: parameter
    pairs and squared distances, one per block of the ``num_samples x num_samples``
    grid, so that every region of the unit square offers a start.
    """
    grid = jnp.linspace(0.0, 1.0, num_samples)
    pa, pb = _evaluate(a, grid), _evaluate(b, grid)
    d2 = jnp.sum((pa[:, None, :] - pb[None, :, :]) ** 2, axis=-1)
    blocks, width = num_starts, num_samples // num_starts
    tiles = d2[: blocks * width, : blocks * width].reshape(blocks, width, blocks, width)
    tiles = tiles.transpose(0, 2, 1, 3).reshape(blocks * blocks, width * width)
    local = jnp.argmin(tiles, axis=-1)
    rows = (jnp.arange(blocks * blocks) // blocks) * width + local // width
    cols = (jnp.arange(blocks * blocks) % blocks) * width + local % width
    starts = jnp.stack([grid[rows], grid[cols]], axis=-1)
    return starts, tiles[jnp.arange(blocks * blocks), local]


def _refine_pairs(a, b, starts, refine_steps):
    """Projected Newton on ``|a(s) - b(t)|^2 / 2`` from each start ``(S, 2)``.

    Returns the refined pairs ``(S, 2)`` and their squared distances ``(S,)``. Each
    step shifts the Hessian to positive definite, keeps boundary parameters whose
    gradient points outward, tries four step lengths (nearly parallel paths make
    the full step overshoot) and is taken only if it lowers the value.
    """

    def hodograph(ctrl):  # a point's hodograph is the zero curve
        if ctrl.shape[0] < 2:
            return jnp.zeros((1, ctrl.shape[1]), ctrl.dtype)
        return bezier._hodograph(ctrl)

    da, db = hodograph(a), hodograph(b)
    dda, ddb = hodograph(da), hodograph(db)

    def at(ctrl, x):
        return _evaluate(ctrl, x[None])[0]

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
            jnp.abs(h11) + jnp.abs(h22) + _TINY
        )
        a11, a22 = h11 + shift, h22 + shift
        det = a11 * a22 - h12**2
        step = jnp.stack([a22 * grad[0] - h12 * grad[1], a11 * grad[1] - h12 * grad[0]]) / det
        step = jnp.where(jnp.isfinite(step), step, 0.0)
        trials = _clip01(st - _NEWTON_STEP_LENGTHS[:, None] * step)
        trial_values = jnp.sum(
            (_evaluate(a, trials[:, 0]) - _evaluate(b, trials[:, 1])) ** 2, axis=-1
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


def _local_min_distance(a, b, num_samples, num_starts, refine_steps):
    """``(distance, s, t)`` for one pair ``a (n+1, d)``, ``b (m+1, d)``."""
    stop = jax.lax.stop_gradient
    a0, b0 = stop(a), stop(b)
    starts, _ = _closest_grid_pairs(a0, b0, num_samples, num_starts)
    refined, values = _refine_pairs(a0, b0, starts, refine_steps)
    st = stop(refined[jnp.argmin(values)])
    return _safe_norm(_evaluate(a, st[:1])[0] - _evaluate(b, st[1:])[0]), st[0], st[1]


def _tracked_distances(a, b, trackers, refine_steps):
    """Distances ``(K,)`` at the tracked local minima ``trackers (K, 2)`` of one pair.

    Each tracker is refined by ``refine_steps`` Newton steps at the current curves
    and stays in its slot, so that row ``k`` follows one local minimum: a smooth
    function of the control points while that minimum exists (the minimum over
    slots is not, where two minima swap). The gradient holds the refined
    parameters fixed, as in :func:`local_min_distance`.
    """
    stop = jax.lax.stop_gradient
    refined, _ = _refine_pairs(stop(a), stop(b), stop(trackers), refine_steps)
    refined = stop(refined)
    return _safe_norm(_evaluate(a, refined[:, 0]) - _evaluate(b, refined[:, 1]))


def _update_trackers(a, b, trackers, num_samples, refine_steps, same=1e-3):
    """Refines ``trackers (K, 2)`` and lets the grid's closest pair take a slot.

    The closest pair of a ``num_samples`` grid, refined, replaces a slot that
    duplicates another (parameters within ``same``) or, if it lies in a new basin
    closer than every tracked minimum, the slot of the farthest minimum. Not
    differentiated; call it between solver iterations, never inside a line search.
    """
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    count = trackers.shape[0]
    grid_start, _ = _closest_grid_pairs(a, b, num_samples, 1)
    refined, values = _refine_pairs(a, b, jnp.concatenate([trackers, grid_start]), refine_steps)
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


def _refine_trackers(a, b, trackers, refine_steps):
    """Refines ``trackers (K, 2)`` by Newton steps only: :func:`_update_trackers`
    without its grid search (cheaper; no new basin can take a slot). Not
    differentiated."""
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    return _refine_pairs(a, b, trackers, refine_steps)[0]


def _initial_trackers(a, b, num_samples, num_starts, num_trackers, same=1e-3):
    """``(num_trackers, 2)`` refined local minima from the block grid, best first.

    Blocks that refine to an already chosen minimum (parameters within ``same``)
    come after the distinct ones.
    """
    a, b = jax.lax.stop_gradient(a), jax.lax.stop_gradient(b)
    starts, _ = _closest_grid_pairs(a, b, num_samples, num_starts)
    refined, values = _refine_pairs(a, b, starts, 4)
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
    with :func:`min_distance` afterwards catches the rest). The gradient holds the
    closest parameters fixed (envelope theorem), exact where the minimiser is
    unique and interior or at a corner.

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
    a, b, _ = _check_pair(a, b)
    num_samples = bezier._as_count(num_samples, "num_samples", 2)
    num_starts = bezier._as_count(num_starts, "num_starts", 1, num_samples)
    refine_steps = bezier._as_count(refine_steps, "refine_steps", 0)
    return _local_jit(a, b, num_samples, num_starts, refine_steps)


@functools.partial(jax.jit, static_argnums=(2, 3, 4))
def _local_jit(a, b, num_samples, num_starts, refine_steps):
    batch = a.shape[:-2]
    a, b = a.reshape(-1, *a.shape[-2:]), b.reshape(-1, *b.shape[-2:])
    out = jax.vmap(lambda x, y: _local_min_distance(x, y, num_samples, num_starts, refine_steps))(
        a, b
    )
    return tuple(x.reshape(batch) for x in out)


def _npl_constant(n: int) -> float:
    """Nairn-Peters-Lutterkort constant ``floor(n/2) ceil(n/2) / (2n)``."""
    return (n // 2) * ((n + 1) // 2) / (2.0 * n)


def _polygon_deviation(ctrl, depth):
    """Worst piece's NPL deviation: ``(...)``."""
    return jnp.max(_piece_deviation(ctrl, depth), axis=-1)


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
    ctrl = _as_ctrl(ctrl)
    depth = bezier._as_count(depth, "depth", 0, 12)
    return _polygon_deviation(ctrl, depth)


def separation_margin(a: ControlPoints, b: ControlPoints, *, depth: int = 3) -> Array:
    """Error bound of :func:`separation`: ``polygon_deviation(a) + polygon_deviation(b)``.

    Every point of each curve is within its deviation of its refined polygon and
    back, so the two minimum distances differ by at most the sum. Enforcing
    ``separation(a, b) - separation_margin(a, b) >= E_min`` therefore guarantees
    that the curves stay ``E_min`` apart everywhere. Differentiable (through the
    worst second difference).

    Returns:
        ``(...)`` margins in the unit of the curves.
    """
    a, b, _ = _check_pair(a, b)
    depth = bezier._as_count(depth, "depth", 0, 12)
    return _polygon_deviation(a, depth) + _polygon_deviation(b, depth)


def _piece_deviation(ctrl, depth):
    """NPL deviation of each of the ``2**depth`` pieces: ``(..., P)``."""
    n = ctrl.shape[-2] - 1
    pieces = _subdivide(ctrl, depth)
    if n < 2:
        return jnp.zeros(pieces.shape[:-2])
    second = pieces[..., 2:, :] - 2.0 * pieces[..., 1:-1, :] + pieces[..., :-2, :]
    return _npl_constant(n) * jnp.max(_safe_norm(second), axis=-1)


def _certified_separation(a, b, depth):
    n, m = a.shape[-2] - 1, b.shape[-2] - 1
    a0, a1 = _segments(a, depth)  # (..., P*n, d)
    b0, b1 = _segments(b, depth)
    dev_a = jnp.repeat(_piece_deviation(a, depth), n, axis=-1)  # per segment (..., P*n)
    dev_b = jnp.repeat(_piece_deviation(b, depth), m, axis=-1)
    dist, _, _ = _segment_distance(
        *(jax.lax.stop_gradient(x) for x in (a0[..., :, None, :], a1[..., :, None, :],
                                             b0[..., None, :, :], b1[..., None, :, :]))
    )  # fmt: skip
    bound = dist - jax.lax.stop_gradient(dev_a[..., :, None] + dev_b[..., None, :])
    flat = jnp.argmin(bound.reshape(*bound.shape[:-2], -1), axis=-1)
    i, j = jnp.divmod(flat, bound.shape[-1])

    def take(x, k):
        return jnp.take_along_axis(x, k[..., None, None], axis=-2)[..., 0, :]

    value, _, _ = _segment_distance(take(a0, i), take(a1, i), take(b0, j), take(b1, j))
    dev = jnp.take_along_axis(dev_a, i[..., None], -1)[..., 0]
    dev = dev + jnp.take_along_axis(dev_b, j[..., None], -1)[..., 0]
    return value - dev


def _pruned_one(a, b, depth, keep):
    """Pruned certified separation of one pair ``a (n+1, d)``, ``b (m+1, d)``."""
    pa, pb = _subdivide(a, depth), _subdivide(b, depth)  # (P, n+1, d)
    num = pa.shape[0]
    # Box bounds of every piece pair: each piece of curve lies in its control box.
    gap = jnp.maximum(
        jnp.min(pb, 1)[None] - jnp.max(pa, 1)[:, None],
        jnp.min(pa, 1)[:, None] - jnp.max(pb, 1)[None],
    )  # (P, P, d)
    box = _safe_norm(jnp.maximum(gap, 0.0)).ravel()
    keep = min(keep, num * num - 1)
    _, order = jax.lax.top_k(-jax.lax.stop_gradient(box), keep + 1)
    ia, ib = jnp.divmod(order[:keep], num)
    qa, qb = pa[ia], pb[ib]  # (keep, n+1, d)
    deviation = _piece_deviation(a, depth)[ia] + _piece_deviation(b, depth)[ib]  # (keep,)
    # Exact segment distances inside the chosen piece pairs only.
    stop = jax.lax.stop_gradient
    dist, _, _ = _segment_distance(
        stop(qa[:, :-1, None]), stop(qa[:, 1:, None]), stop(qb[:, None, :-1]), stop(qb[:, None, 1:])
    )  # (keep, n, m)
    bound = dist - stop(deviation)[:, None, None]
    k, i, j = jnp.unravel_index(jnp.argmin(bound), bound.shape)
    value, _, _ = _segment_distance(qa[k, i], qa[k, i + 1], qb[k, j], qb[k, j + 1])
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
    """Coarse-to-fine :func:`certified_separation` at a fine depth, for the optimiser.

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
    a, b, _ = _check_pair(a, b)
    depth = bezier._as_count(depth, "depth", 0, 8)
    keep = bezier._as_count(keep, "keep", 1)
    return _pruned_jit(a, b, depth, keep)


@functools.partial(jax.jit, static_argnums=(2, 3))
def _pruned_jit(a, b, depth, keep):
    return _vmap_pairs(functools.partial(_pruned_one, depth=depth, keep=keep), a, b)


def certified_separation(a: ControlPoints, b: ControlPoints, *, depth: int = 3) -> Array:
    """A differentiable, certified lower bound of the minimum distance.

    ``min over segment pairs (p, q) of [dist(p, q) - dev(piece of p) - dev(piece of q)]``
    where ``dev`` is each piece's own :func:`polygon_deviation`. The piece pair that
    holds the true closest points bounds the distance from below, so the minimum over
    all pairs does too: ``certified_separation <= true minimum``. It is never lower
    than ``separation - separation_margin`` (which uses the worst piece everywhere)
    and much tighter when the paths come closest where they bend little. The gradient
    flows through the minimising pair (segment distance and the two deviations).

    Args:
        a: ``(..., n+1, d)`` control points.
        b: ``(..., m+1, d)`` control points; batch axes broadcast.
        depth: subdivision depth, an int in ``[0, 12]`` (static).

    Returns:
        ``(...)`` lower bounds in the unit of the curves (may be negative).
    """
    a, b, _ = _check_pair(a, b)
    depth = bezier._as_count(depth, "depth", 0, 12)
    return _jit_static(_certified_separation)(a, b, depth)


def pairwise_separation(ctrl: ControlPoints, *, depth: int = 3) -> tuple[Array, Array]:
    """:func:`separation` and :func:`separation_margin` for every pair of a group.

    Args:
        ctrl: ``(..., m, n+1, d)`` control points of ``m`` curves.
        depth: subdivision depth.

    Returns:
        ``(separation, margin)``, each ``(..., m (m-1) / 2)``, pairs ordered as
        :func:`pair_indices`.
    """
    ctrl = _as_ctrl(ctrl)
    if ctrl.ndim < 3 or ctrl.shape[-3] < 2:
        raise ValueError(f"ctrl must have shape (..., m, n+1, d) with m >= 2; got {ctrl.shape}.")
    depth = bezier._as_count(depth, "depth", 0, 12)
    i, j = pair_indices(ctrl.shape[-3])
    deviation = _polygon_deviation(ctrl, depth)
    value = _separation(ctrl[..., i, :, :], ctrl[..., j, :, :], depth)
    return value, deviation[..., i] + deviation[..., j]


def pairwise_certified_separation(ctrl: ControlPoints, *, depth: int = 3) -> Array:
    """:func:`certified_separation` for every pair of ``ctrl (..., m, n+1, d)``.

    Returns:
        ``(..., m (m-1) / 2)`` certified lower bounds, pairs ordered as :func:`pair_indices`.
    """
    ctrl = _as_ctrl(ctrl)
    if ctrl.ndim < 3 or ctrl.shape[-3] < 2:
        raise ValueError(f"ctrl must have shape (..., m, n+1, d) with m >= 2; got {ctrl.shape}.")
    depth = bezier._as_count(depth, "depth", 0, 12)
    i, j = pair_indices(ctrl.shape[-3])
    return _certified_separation(ctrl[..., i, :, :], ctrl[..., j, :, :], depth)


# ------------------------------------------------------------- the paper's way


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
    a, b, _ = _check_pair(a, b)
    _check_positive(e_min, "e_min")
    if not (bezier._is_concrete(a) and bezier._is_concrete(b)):
        raise ValueError("paper_min_distance picks its depth on the host: call it outside jit.")
    depth = 0
    while depth < max_depth:
        chords = [
            jnp.max(_safe_norm(p[..., -1, :] - p[..., 0, :]))
            for p in (_subdivide(a, depth), _subdivide(b, depth))
        ]
        if max(float(c) for c in chords) < e_min:
            break
        depth += 1
    return _paper_search(a, b, depth)


@functools.partial(jax.jit, static_argnums=2)
def _paper_search(a, b, depth):
    params = jnp.linspace(0.0, 1.0, 2**depth + 1)

    def one(pair):
        pa, pb = _evaluate(pair[0], params), _evaluate(pair[1], params)  # (k, d)
        dist = _safe_norm(pa[:, None, :] - pb[None, :, :])
        i, j = jnp.divmod(jnp.argmin(dist), params.shape[0])
        return dist[i, j], params[i], params[j]

    batch = a.shape[:-2]
    flat = (a.reshape(-1, *a.shape[-2:]), b.reshape(-1, *b.shape[-2:]))
    # Chunks of 16 pairs bound the memory of the all-points search.
    value, s, t = jax.lax.map(one, flat, batch_size=16)
    return value.reshape(batch), s.reshape(batch), t.reshape(batch)
