"""Curves: the Bernstein basis, evaluation, de Casteljau, subdivision, derivatives."""

from __future__ import annotations

import functools
from math import comb

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._checks import as_count, as_ctrl, as_duration, as_params, check_unit_interval
from jaxbez._types import Array, ArrayLike, ControlPoints, Params

_MAX_SUBDIVISION_DEPTH = 20


def _batch_scalar(x: Array) -> Array:
    """Reshapes a batch-shaped scalar field ``(...)`` to broadcast against ``(..., k, d)``."""
    return x[..., None, None]


def _bernstein(n: int, s: Array, xp=jnp) -> Array:
    """Bernstein basis ``(..., n+1)`` at parameters ``s (...)``; no checks.

    Powers are built by repeated multiplication (not ``s ** i``) so that the
    gradient is finite at ``s = 0`` and ``s = 1``. ``xp=np`` computes the same
    numbers with numpy on the host (for constants built while a ``jit`` traces).
    """
    one = xp.ones_like(s)
    powers, copowers = [one], [one]
    for _ in range(n):
        powers.append(powers[-1] * s)
        copowers.append(copowers[-1] * (1.0 - s))
    binomials = np.array([comb(n, i) for i in range(n + 1)], dtype=np.float64)
    return binomials * xp.stack(powers, -1) * xp.stack(copowers[::-1], -1)


def bernstein(n: int, s: ArrayLike) -> Array:
    """Bernstein basis polynomials of degree ``n`` at parameters ``s``.

    ``B[..., i] = C(n, i) * s**i * (1 - s)**(n - i)`` (the paper's eq. 2 with
    ``tau_0 = 0``, ``tau_f = 1``). The powers are built by repeated multiplication,
    so the gradient is finite at ``s = 0`` and ``s = 1``.

    Args:
        n: degree, an int ``>= 0``.
        s: parameters in ``[0, 1]``, any shape ``(...)``: ``(k,)`` for a row per
            parameter, or e.g. ``(P, K)`` for ``K`` parameters on each of ``P`` curves.

    Returns:
        ``(..., n+1)`` basis values; each row is non-negative and sums to one.

    Raises:
        ValueError: if ``n`` is not a non-negative int or (when its values are
            known) ``s`` leaves ``[0, 1]``.

    Examples:
        >>> bernstein(2, jnp.array([0.5]))
        Array([[0.25, 0.5 , 0.25]], dtype=float64)
    """
    n = as_count(n, "n", 0)
    return _compiled_bernstein(n, as_params(s, ndim=None))


def _combine(weights, ctrl: Array) -> Array:
    """``weights (k, n+1)``, ``ctrl (..., n+1, d)`` -> ``(..., k, d)``: rows of weights
    applied to the control points.

    Written as an unrolled sum over the ``n+1`` control points rather than an
    ``einsum``: on CPU, XLA lowers the einsum to a dot whose output must then be
    transposed to ``(..., k, d)``, while the sum fuses into a single pass over the
    output (faster: ``docs/benchmarks.md``, "Bézier core").
    """
    return sum(weights[:, j, None] * ctrl[..., None, j, :] for j in range(ctrl.shape[-2]))


def _evaluate(ctrl: Array, s: Array) -> Array:
    """``ctrl (..., n+1, d)``, ``s (k,)`` -> ``(..., k, d)``; no checks."""
    return _combine(_bernstein(ctrl.shape[-2] - 1, s), ctrl)


def evaluate(ctrl: ControlPoints, s: Params) -> Array:
    """Points on the curve at parameters ``s`` (the paper's eq. 1).

    Args:
        ctrl: ``(..., n+1, d)`` control points (any unit, e.g. metres).
        s: ``(k,)`` parameters in ``[0, 1]``.

    Returns:
        ``(..., k, d)`` points, in the unit of ``ctrl``. The error is at most a few
        ``n * eps * max|ctrl|`` (a convex combination in float64).

    Raises:
        ValueError: bad shapes, no control point, or ``s`` outside ``[0, 1]``
            (checked when ``s`` is concrete).
    """
    return _compiled_evaluate(as_ctrl(ctrl), as_params(s))


def _split(ctrl: Array, t: Array) -> tuple[Array, Array]:
    """de Casteljau at ``t`` (batch-shaped); no checks."""
    t = _batch_scalar(t)
    left, right = [ctrl[..., 0, :]], [ctrl[..., -1, :]]
    points = ctrl
    for _ in range(ctrl.shape[-2] - 1):
        points = (1.0 - t) * points[..., :-1, :] + t * points[..., 1:, :]
        left.append(points[..., 0, :])
        right.append(points[..., -1, :])
    return jnp.stack(left, -2), jnp.stack(right[::-1], -2)


def split(ctrl: ControlPoints, s0: ArrayLike) -> tuple[ControlPoints, ControlPoints]:
    """Splits each curve at ``s0`` with de Casteljau's algorithm (paper eqs. 4-6).

    Args:
        ctrl: ``(..., n+1, d)`` control points.
        s0: split parameter in ``[0, 1]``: a scalar, or an array of the batch shape
            ``(...)`` (one split point per curve, broadcast against ``ctrl``).

    Returns:
        ``(left, right)``, each ``(..., n+1, d)``: ``left`` traces the curve on
        ``[0, s0]`` and ``right`` on ``[s0, 1]``, each re-parametrised to ``[0, 1]``.
        ``left[..., -1, :] == right[..., 0, :] == P(s0)`` exactly.

    Raises:
        ValueError: bad shapes, or a concrete ``s0`` outside ``[0, 1]``.
    """
    ctrl = as_ctrl(ctrl)
    check_unit_interval(s0, "s0")
    return _compiled_split(ctrl, jnp.asarray(s0, dtype=jnp.float64))


@functools.lru_cache(maxsize=64)
def _subdivision_matrices(n: int, depth: int) -> np.ndarray:
    """``(2**depth, n+1, n+1)`` matrices ``M`` with ``piece_k = M[k] @ ctrl``.

    Built on the host by repeated halving of the identity (splitting is linear in
    the control points), so the pieces come out in order along the curve.
    """
    matrices = np.eye(n + 1)[None]
    half = np.float64(0.5)
    for _ in range(depth):
        left, right = [matrices[:, 0]], [matrices[:, -1]]
        points = matrices
        for _ in range(n):
            points = half * (points[:, :-1] + points[:, 1:])
            left.append(points[:, 0])
            right.append(points[:, -1])
        left_m, right_m = np.stack(left, 1), np.stack(right[::-1], 1)
        matrices = np.stack([left_m, right_m], 1).reshape(-1, n + 1, n + 1)
    matrices.setflags(write=False)
    return matrices


def _subdivide(ctrl: Array, depth: int) -> Array:
    """``(..., n+1, d)`` -> ``(..., 2**depth, n+1, d)``; no checks."""
    matrices = _subdivision_matrices(ctrl.shape[-2] - 1, depth)
    pieces = _combine(matrices.reshape(-1, ctrl.shape[-2]), ctrl)
    return pieces.reshape(*ctrl.shape[:-2], *matrices.shape[:2], ctrl.shape[-1])


def subdivide(ctrl: ControlPoints, depth: int) -> Array:
    """Cuts each curve into ``2**depth`` pieces of equal parameter length.

    Piece ``k`` is the curve on ``[k / 2**depth, (k+1) / 2**depth]``, in order along
    the curve. The work is one batched matrix product with subdivision matrices
    precomputed on the host (cached per ``(n, depth)``), not a loop over pieces.

    Args:
        ctrl: ``(..., n+1, d)`` control points.
        depth: number of halvings, an int in ``[0, 20]``.

    Returns:
        ``(..., 2**depth, n+1, d)`` control points of the pieces.

    Raises:
        ValueError: bad shapes, or ``depth`` not an int in ``[0, 20]``.
    """
    depth = as_count(depth, "depth", 0, _MAX_SUBDIVISION_DEPTH)
    return _compiled_subdivide(as_ctrl(ctrl), depth)


def _hodograph(ctrl: Array) -> Array:
    """Derivative control points with respect to ``s``: ``n (P[i+1] - P[i])``."""
    n = ctrl.shape[-2] - 1
    return n * (ctrl[..., 1:, :] - ctrl[..., :-1, :])


def derivative(ctrl: ControlPoints, order: int = 1, duration: ArrayLike = 1.0) -> ControlPoints:
    """Control points of the ``order``-th derivative with respect to time.

    The hodograph of the paper's eq. 3, ``D[i] = n / T * (P[i+1] - P[i])``, applied
    ``order`` times; with ``tau = s * T``, ``d^r P / d tau^r = T**-r d^r P / d s^r``.

    Args:
        ctrl: ``(..., n+1, d)`` control points in metres.
        order: derivative order, an int in ``[0, n]``.
        duration: ``T`` in seconds, a scalar or one per curve ``(...)``; ``1.0``
            gives derivatives with respect to ``s``.

    Returns:
        ``(..., n+1-order, d)`` control points of the derivative curve, in
        metres / second**order.

    Raises:
        ValueError: bad shapes, ``order`` outside ``[0, n]``, or a concrete
            ``duration`` that is not finite and positive.
    """
    ctrl = as_ctrl(ctrl)
    order = as_count(order, "order", 0, ctrl.shape[-2] - 1)
    duration = as_duration(duration)
    if order == 0:
        return ctrl
    return _compiled_derivative(ctrl, order, duration)


def _derivative(ctrl: Array, order: int, duration: Array) -> Array:
    """``order >= 1`` hodographs, divided by ``duration**order``; no checks."""
    points = ctrl
    for _ in range(order):
        points = _hodograph(points)
    return points / _batch_scalar(duration) ** order


def _elevate_once(ctrl: Array) -> Array:
    n = ctrl.shape[-2] - 1
    ratio = (np.arange(1, n + 1) / (n + 1))[:, None]
    interior = ratio * ctrl[..., :-1, :] + (1.0 - ratio) * ctrl[..., 1:, :]
    return jnp.concatenate([ctrl[..., :1, :], interior, ctrl[..., -1:, :]], axis=-2)


def elevate(ctrl: ControlPoints, times: int = 1) -> ControlPoints:
    """Degree elevation: the same curve written with ``times`` more control points.

    One step maps degree ``n`` to ``n + 1`` by
    ``Q[i] = i / (n+1) * P[i-1] + (1 - i / (n+1)) * P[i]``.

    Args:
        ctrl: ``(..., n+1, d)`` control points.
        times: number of elevation steps, an int ``>= 0``.

    Returns:
        ``(..., n+1+times, d)`` control points of the same curve.
    """
    ctrl = as_ctrl(ctrl)
    times = as_count(times, "times", 0)
    return _compiled_elevate(ctrl, times) if times else ctrl


def _elevate(ctrl: Array, times: int) -> Array:
    for _ in range(times):
        ctrl = _elevate_once(ctrl)
    return ctrl


# The public entry points run these, compiled once per shape (and static argument):
# eager, every operation of a de Casteljau step or a basis would be dispatched, and for
# a new shape compiled, on its own. Library code that traces uses the private functions.
_compiled_bernstein = jax.jit(_bernstein, static_argnums=0)
_compiled_evaluate = jax.jit(_evaluate)
_compiled_split = jax.jit(_split)
_compiled_subdivide = jax.jit(_subdivide, static_argnums=1)
_compiled_derivative = jax.jit(_derivative, static_argnums=1)
_compiled_elevate = jax.jit(_elevate, static_argnums=1)
