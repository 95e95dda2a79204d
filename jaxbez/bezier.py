"""Bézier curve math in jit/vmap/grad-compatible form.

Conventions (``shared/DESIGN.md``):

* control points ``ctrl`` have shape ``(..., n+1, d)``: ``n`` is the degree, ``d``
  the spatial dimension, and every leading axis is a batch axis;
* the curve parameter is ``s`` in ``[0, 1]``; physical time is ``tau = s * T`` for a
  duration ``T`` (seconds), so each derivative with respect to ``tau`` carries a
  factor ``1 / T``;
* scalar polynomials (e.g. ``|P'(s)|**2``) are Bernstein coefficient vectors of
  shape ``(..., n+1)``;
* the curve operations accept degree 0 (one control point: a constant, such as
  the hodograph of a straight line); the path quantities :func:`arc_length` and
  :func:`energy` need at least two control points.

Every function here is pure and works on any number of leading batch axes, under
:func:`jax.jit`, :func:`jax.vmap` and :func:`jax.grad`. The degree ``n`` and the
dimension ``d`` are read from array shapes, so they are static under ``jit``.
Input is checked on the host where the values are known (``ValueError`` with the
reason); under ``jit`` only shape checks can run, since values are abstract.

Examples:
    >>> import jax.numpy as jnp
    >>> from jaxbez import bezier
    >>> ctrl = jnp.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.0]])  # degree 2, 2D
    >>> bezier.evaluate(ctrl, jnp.array([0.0, 0.5, 1.0]))
    Array([[0., 0.],
           [1., 1.],
           [2., 0.]], dtype=float64)
"""

from __future__ import annotations

import functools
from math import comb

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._types import Array, ArrayLike, BernsteinCoeffs, ControlPoints, Params

__all__ = [
    "arc_length",
    "bernstein",
    "bounds",
    "derivative",
    "elevate",
    "energy",
    "evaluate",
    "product",
    "split",
    "squared_derivative_forms",
    "subdivide",
]

_EPS = float(np.finfo(np.float64).eps)
_MAX_SUBDIVISION_DEPTH = 20


# --------------------------------------------------------------------------- checks


def _is_concrete(x) -> bool:
    """True when ``x`` holds values (not an abstract tracer inside jit/vmap/grad)."""
    return not isinstance(x, jax.core.Tracer)


def _as_ctrl(ctrl: ArrayLike, name: str = "ctrl", min_points: int = 1) -> Array:
    """Converts control points to float64 and checks the ``(..., n+1, d)`` shape."""
    if jnp.iscomplexobj(ctrl):
        raise ValueError(f"{name} must be real, got a complex array.")
    ctrl = jnp.asarray(ctrl, dtype=jnp.float64)
    if ctrl.ndim < 2:
        raise ValueError(
            f"{name} must have shape (..., n+1, d) with one row per control point; "
            f"got shape {ctrl.shape}."
        )
    if ctrl.shape[-2] < min_points:
        raise ValueError(
            f"{name} needs at least {min_points} control point(s) (axis -2); "
            f"got shape {ctrl.shape}."
        )
    if ctrl.shape[-1] < 1:
        raise ValueError(f"{name} needs at least one coordinate (axis -1); got {ctrl.shape}.")
    return ctrl


def _as_coeffs(coeffs: ArrayLike, name: str = "coeffs") -> Array:
    """Converts scalar Bernstein coefficients ``(..., n+1)`` to float64."""
    if jnp.iscomplexobj(coeffs):
        raise ValueError(f"{name} must be real, got a complex array.")
    coeffs = jnp.asarray(coeffs, dtype=jnp.float64)
    if coeffs.ndim < 1 or coeffs.shape[-1] < 1:
        raise ValueError(
            f"{name} must have shape (..., n+1) with at least one coefficient; "
            f"got shape {coeffs.shape}."
        )
    return coeffs


def _check_unit_interval(x, name: str) -> None:
    """Raises if concrete values of ``x`` are not finite numbers in ``[0, 1]``."""
    if not _is_concrete(x):
        return
    values = np.asarray(x, dtype=np.float64)
    if values.size == 0:
        return
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be finite; got {values[~np.isfinite(values)][:3]}.")
    if values.min() < 0.0 or values.max() > 1.0:
        raise ValueError(
            f"{name} must lie in [0, 1]; got values in [{values.min()}, {values.max()}]."
        )


def _as_params(s: ArrayLike, name: str = "s") -> Array:
    """Checks and converts curve parameters to a float64 ``(k,)`` array."""
    _check_unit_interval(s, name)
    s = jnp.asarray(s, dtype=jnp.float64)
    if s.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of parameters (k,); got shape {s.shape}.")
    return s


def _as_count(value, name: str, minimum: int, maximum: int | None = None) -> int:
    """Checks a static integer argument (degree, order, depth, ...)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an int; got {value!r}.")
    value = int(value)
    if value < minimum or (maximum is not None and value > maximum):
        upper = "" if maximum is None else f" and <= {maximum}"
        raise ValueError(f"{name} must be >= {minimum}{upper}; got {value}.")
    return value


def _as_duration(duration: ArrayLike) -> Array:
    """Checks that a duration (seconds) is finite and positive where it is concrete."""
    if _is_concrete(duration):
        values = np.asarray(duration, dtype=np.float64)
        if not np.all(np.isfinite(values)) or np.any(values <= 0):
            raise ValueError(f"duration must be finite and > 0 seconds; got {values}.")
    return jnp.asarray(duration, dtype=jnp.float64)


def _batch_scalar(x: Array) -> Array:
    """Reshapes a batch-shaped scalar field ``(...)`` to broadcast against ``(..., k, d)``."""
    return x[..., None, None]


# ----------------------------------------------------------------------- bernstein


def _bernstein(n: int, s: Array) -> Array:
    """Bernstein basis ``(..., n+1)`` at parameters ``s (...)``; no checks.

    Powers are built by repeated multiplication (not ``s ** i``) so that the
    gradient is finite at ``s = 0`` and ``s = 1``.
    """
    one = jnp.ones_like(s)
    powers, copowers = [one], [one]
    for _ in range(n):
        powers.append(powers[-1] * s)
        copowers.append(copowers[-1] * (1.0 - s))
    binomials = np.array([comb(n, i) for i in range(n + 1)], dtype=np.float64)
    return binomials * jnp.stack(powers, -1) * jnp.stack(copowers[::-1], -1)


def bernstein(n: int, s: Params) -> Array:
    """Bernstein basis polynomials of degree ``n`` at parameters ``s``.

    ``B[k, i] = C(n, i) * s_k**i * (1 - s_k)**(n - i)`` (the paper's eq. 2 with
    ``tau_0 = 0``, ``tau_f = 1``).

    Args:
        n: degree, an int ``>= 0``.
        s: ``(k,)`` parameters in ``[0, 1]``.

    Returns:
        ``(k, n+1)`` basis matrix; each row is non-negative and sums to one.

    Raises:
        ValueError: if ``n`` is not a non-negative int, ``s`` is not 1-D, or (when
            its values are known) ``s`` leaves ``[0, 1]``.

    Examples:
        >>> bernstein(2, jnp.array([0.5]))
        Array([[0.25, 0.5 , 0.25]], dtype=float64)
    """
    n = _as_count(n, "n", 0)
    return _bernstein(n, _as_params(s))


# ---------------------------------------------------------------------- evaluation


def _combine(weights, ctrl: Array) -> Array:
    """``weights (k, n+1)``, ``ctrl (..., n+1, d)`` -> ``(..., k, d)``: rows of weights
    applied to the control points.

    Written as an unrolled sum over the ``n+1`` control points rather than an
    ``einsum``: on CPU, XLA lowers the einsum to a dot whose output must then be
    transposed to ``(..., k, d)``, while the sum fuses into a single pass over the
    output (1.9-2.2x faster for 10^5 degree-5 curves; ``docs/benchmarks.md``).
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
    return _evaluate(_as_ctrl(ctrl), _as_params(s))


# --------------------------------------------------------------------- subdivision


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
    ctrl = _as_ctrl(ctrl)
    _check_unit_interval(s0, "s0")
    return _split(ctrl, jnp.asarray(s0, dtype=jnp.float64))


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
    depth = _as_count(depth, "depth", 0, _MAX_SUBDIVISION_DEPTH)
    return _subdivide(_as_ctrl(ctrl), depth)


# ------------------------------------------------------------ derivatives, degree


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
    ctrl = _as_ctrl(ctrl)
    order = _as_count(order, "order", 0, ctrl.shape[-2] - 1)
    duration = _as_duration(duration)
    points = ctrl
    for _ in range(order):
        points = _hodograph(points)
    if order == 0:
        return points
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
    ctrl = _as_ctrl(ctrl)
    times = _as_count(times, "times", 0)
    for _ in range(times):
        ctrl = _elevate_once(ctrl)
    return ctrl


# ------------------------------------------------------- scalar Bernstein polynomials


@functools.lru_cache(maxsize=64)
def _product_tensor(n: int, m: int) -> np.ndarray:
    """``S[i, j, i+j] = C(n,i) C(m,j) / C(n+m, i+j)``: the Bernstein product rule."""
    tensor = np.zeros((n + 1, m + 1, n + m + 1))
    for i in range(n + 1):
        for j in range(m + 1):
            tensor[i, j, i + j] = comb(n, i) * comb(m, j) / comb(n + m, i + j)
    tensor.setflags(write=False)
    return tensor


def _product(a: Array, b: Array) -> Array:
    gram = jnp.einsum("...id,...jd->...ij", a, b)
    return jnp.einsum("...ij,ijk->...k", gram, _product_tensor(a.shape[-2] - 1, b.shape[-2] - 1))


def product(a: ControlPoints, b: ControlPoints) -> BernsteinCoeffs:
    """Bernstein coefficients of the dot product ``a(s) . b(s)``.

    Exact (up to round-off): the product of Bernstein polynomials of degrees ``n``
    and ``m`` is one of degree ``n + m``. ``product(D, D)`` with ``D`` a hodograph
    gives the squared speed as a scalar Bernstein polynomial.

    Args:
        a: ``(..., n+1, d)`` control points (``n >= 0``).
        b: ``(..., m+1, d)`` control points with the same ``d``; batch axes
            broadcast against ``a``'s.

    Returns:
        ``(..., n+m+1)`` Bernstein coefficients, in the product of the two units.

    Raises:
        ValueError: bad shapes or a dimension mismatch between ``a`` and ``b``.
    """
    a = _as_ctrl(a, "a")
    b = _as_ctrl(b, "b")
    if a.shape[-1] != b.shape[-1]:
        raise ValueError(
            f"a and b must have the same dimension d (axis -1); got {a.shape[-1]} and "
            f"{b.shape[-1]}."
        )
    return _product(a, b)


@functools.lru_cache(maxsize=64)
def squared_derivative_forms(
    n: int, order: int = 1, depth: int | None = 0, num_samples: int | None = None
) -> np.ndarray:
    """Quadratic forms giving ``|d^order P / ds^order|^2`` from the control points.

    ``|P^(r)(s)|^2`` is a quadratic form of the control points ``P (n+1, d)``, the
    same one in every coordinate: each returned matrix ``M[k]`` gives one value
    ``sum_d P[:, d] @ M[k] @ P[:, d] = einsum("ij,id,jd->", M[k], P, P)``. Two kinds:

    * ``num_samples=None``: the Bernstein coefficients of ``|P^(r)|^2`` (degree
      ``2 (n - r)``) on each of the ``2**depth`` pieces of :func:`subdivide`, piece
      by piece (what ``subdivide(product(D, D)[..., None], depth)`` gives for the
      hodograph ``D``): they bound the squared derivative on every piece;
    * ``num_samples=K``: its values at ``K`` equally spaced parameters, ends
      included.

    The matrices are symmetric and built on the host (cached). Divide by
    ``T**(2 r)`` for derivatives with respect to time ``tau = s T``. With them the
    value and the gradient ``2 M[k] @ P`` of every row cost one small matrix
    product, which the solver uses instead of differentiating the construction.

    Args:
        n: degree of the curve.
        order: derivative order, ``1 <= order <= n``.
        depth: subdivision depth (coefficient forms).
        num_samples: number of samples (sample forms), or ``None``.

    Returns:
        ``(2**depth (2 (n - order) + 1), n+1, n+1)`` or ``(num_samples, n+1, n+1)``.

    Examples:
        >>> forms = squared_derivative_forms(2, 1)  # |P'|^2 of a quadratic, degree 2
        >>> forms.shape
        (3, 3, 3)
    """
    n = _as_count(n, "n", 1)
    order = _as_count(order, "order", 1, n)
    hodograph = np.eye(n + 1)  # the hodograph applied to the identity: its matrix
    for _ in range(order):
        hodograph = _hodograph(hodograph)  # (q+1, n+1) at the end, q = n - order
    q = n - order
    if num_samples is not None:
        samples = _as_count(num_samples, "num_samples", 2)
        basis = np.asarray(_bernstein(q, jnp.linspace(0.0, 1.0, samples)))  # (K, q+1)
        rows = basis @ hodograph  # (K, n+1): P^(r)(s_k) = rows[k] @ P
        forms = rows[:, :, None] * rows[:, None, :]
    else:
        depth = _as_count(depth, "depth", 0, _MAX_SUBDIVISION_DEPTH)
        tensor = _product_tensor(q, q)  # (q+1, q+1, 2q+1)
        coefficients = np.einsum("ijk,ia,jb->kab", tensor, hodograph, hodograph)
        pieces = _subdivision_matrices(2 * q, depth)  # (2**depth, 2q+1, 2q+1)
        forms = np.einsum("plk,kab->plab", pieces, coefficients).reshape(-1, n + 1, n + 1)
    forms = 0.5 * (forms + np.swapaxes(forms, -1, -2))
    forms.setflags(write=False)
    return forms


def _rounding_allowance(coeffs: Array, depth: int) -> Array:
    """A bound on the float64 error of subdivided coefficients, per polynomial.

    Each coefficient of a piece is a convex combination of the originals, formed by
    ``depth * n`` averaging steps; each step adds at most one rounding of relative
    size ``eps`` of the largest magnitude, so ``2 (n+1) (depth+1) eps max|c|`` is a
    safe margin.
    """
    n = coeffs.shape[-1] - 1
    return 2.0 * (n + 1) * (depth + 1) * _EPS * jnp.max(jnp.abs(coeffs), axis=-1)


def _bounds(coeffs: Array, depth: int) -> tuple[Array, Array]:
    pieces = _subdivide(coeffs[..., None], depth)[..., 0]  # (..., 2**depth, n+1)
    slack = _rounding_allowance(coeffs, depth)
    lower = jnp.min(pieces, axis=(-2, -1)) - slack
    upper = jnp.max(pieces, axis=(-2, -1)) + slack
    return lower, upper


def bounds(coeffs: BernsteinCoeffs, depth: int = 0) -> tuple[Array, Array]:
    """Certified enclosure ``[lower, upper]`` of a scalar polynomial over ``[0, 1]``.

    A Bernstein polynomial lies between its smallest and largest coefficient
    (convex-hull property). Subdividing into ``2**depth`` pieces first tightens the
    enclosure; the excess over the true range shrinks like ``4**-depth``. The
    enclosure is widened by a float64 rounding allowance
    (``2 (n+1) (depth+1) eps max|c|``) so that it holds for the computed numbers,
    not only in exact arithmetic.

    Args:
        coeffs: ``(..., n+1)`` Bernstein coefficients.
        depth: subdivision levels, an int in ``[0, 20]``.

    Returns:
        ``(lower, upper)``, each of the batch shape ``(...)``, with
        ``lower <= p(s) <= upper`` for every ``s`` in ``[0, 1]``.

    Examples:
        >>> lower, upper = bounds(jnp.array([1.0, -1.0, 1.0]))  # 1 - 4 s (1 - s)
        >>> float(lower) < 0.0 < 1.0 <= float(upper)  # true range is [0, 1]
        True
    """
    depth = _as_count(depth, "depth", 0, _MAX_SUBDIVISION_DEPTH)
    return _bounds(_as_coeffs(coeffs), depth)


# ------------------------------------------------------------------ length, energy


def _safe_norm(x: Array, axis: int = -1) -> Array:
    """Euclidean norm whose gradient is 0 (not NaN) at the zero vector."""
    squared = jnp.sum(x * x, axis=axis)
    positive = squared > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, squared, 1.0)), 0.0)


@functools.lru_cache(maxsize=32)
def _composite_gauss_legendre(num_nodes: int, num_pieces: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of ``num_pieces`` equal Gauss-Legendre panels on ``[0, 1]``."""
    nodes, weights = np.polynomial.legendre.leggauss(num_nodes)
    left = np.arange(num_pieces)[:, None] / num_pieces
    s = (left + (nodes[None, :] + 1.0) / (2.0 * num_pieces)).ravel()
    w = np.tile(weights / (2.0 * num_pieces), num_pieces)
    s.setflags(write=False)
    w.setflags(write=False)
    return s, w


def arc_length(ctrl: ControlPoints, *, num_nodes: int = 16, num_pieces: int = 32) -> Array:
    """Arc length ``integral_0^1 |P'(s)| ds`` by composite Gauss-Legendre quadrature.

    The parameter interval is cut into ``num_pieces`` equal panels with
    ``num_nodes`` Gauss-Legendre nodes each. The integrand ``|P'(s)|`` is analytic
    where the speed stays away from zero, but its complex singularities (zeros of
    ``|P'|**2``) can sit close to ``[0, 1]`` for high degrees, so the panels are
    what buys accuracy: with the defaults the relative error stayed below 3e-12
    on random curves of degree <= 10 whose speed stays above a quarter of its mean
    (8 panels gave 2e-6; see ``docs/bezier.md``). Near a cusp (``P'(s) = 0``) the
    integrand has a kink and the error decays only algebraically; raise
    ``num_pieces`` there.

    Args:
        ctrl: ``(..., n+1, d)`` control points in metres.
        num_nodes: Gauss-Legendre nodes per panel, an int ``>= 1``.
        num_pieces: panels, an int ``>= 1``.

    Returns:
        ``(...)`` lengths in metres. The gradient is finite everywhere (zero where
        the speed is exactly zero).
    """
    ctrl = _as_ctrl(ctrl, min_points=2)
    num_nodes = _as_count(num_nodes, "num_nodes", 1)
    num_pieces = _as_count(num_pieces, "num_pieces", 1)
    s, w = _composite_gauss_legendre(num_nodes, num_pieces)
    velocity = _evaluate(_hodograph(ctrl), jnp.asarray(s))
    return jnp.einsum("k,...k->...", w, _safe_norm(velocity))


def energy(ctrl: ControlPoints, duration: ArrayLike = 1.0) -> Array:
    """Energy ``integral_0^T |dP/dtau|**2 dtau`` in closed form.

    With ``tau = s T``, the integral is ``(1/T) integral_0^1 |P'(s)|**2 ds``; the
    integrand is the Bernstein polynomial ``product(D, D)`` and the integral of a
    Bernstein polynomial over ``[0, 1]`` is the mean of its coefficients. The
    result is a quadratic form in the control points.

    Args:
        ctrl: ``(..., n+1, d)`` control points in metres.
        duration: ``T`` in seconds, a scalar or one per curve ``(...)``.

    Returns:
        ``(...)`` energies in m**2 / s.
    """
    ctrl = _as_ctrl(ctrl, min_points=2)
    duration = _as_duration(duration)
    hodograph = _hodograph(ctrl)
    return jnp.mean(_product(hodograph, hodograph), axis=-1) / duration
