"""Scalar Bernstein polynomials: exact products, quadratic forms, certified bounds."""

from __future__ import annotations

import functools
from math import comb

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._checks import as_coeffs, as_count, as_ctrl
from jaxbez._numerics import EPS
from jaxbez._types import Array, BernsteinCoeffs, ControlPoints
from jaxbez.bezier._curves import (
    _MAX_SUBDIVISION_DEPTH,
    _bernstein,
    _hodograph,
    _subdivide,
    _subdivision_matrices,
)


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
    a = as_ctrl(a, "a")
    b = as_ctrl(b, "b")
    if a.shape[-1] != b.shape[-1]:
        raise ValueError(
            f"a and b must have the same dimension d (axis -1); got {a.shape[-1]} and "
            f"{b.shape[-1]}."
        )
    return _compiled_product(a, b)


_compiled_product = jax.jit(_product)  # the public entry point's, once per shape


@functools.lru_cache(maxsize=64)
def squared_derivative_forms(
    n: int, order: int = 1, depth: int | None = 0, num_samples: int | None = None
) -> np.ndarray:
    """Quadratic forms giving ``|d^order P / ds^order|^2`` from the control points.

    ``|P^(r)(s)|^2`` is a quadratic form of the control points ``P (n+1, d)``, the
    same one in every coordinate: each returned matrix ``M[k]`` gives one value
    ``sum_d P[:, d] @ M[k] @ P[:, d] = einsum("ij,id,jd->", M[k], P, P)``. Two kinds:

    * ``num_samples=None``: the Bernstein coefficients of ``|P^(r)|^2`` (degree
      ``2 (n - r)``) on each of the ``2**depth`` pieces of [`subdivide`][jaxbez.bezier.subdivide],
      piece by piece (what ``subdivide(product(D, D)[..., None], depth)`` gives for the hodograph
      ``D``): they bound the squared derivative on every piece;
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
    n = as_count(n, "n", 1)
    order = as_count(order, "order", 1, n)
    hodograph = np.eye(n + 1)  # the hodograph applied to the identity: its matrix
    for _ in range(order):
        hodograph = _hodograph(hodograph)  # (q+1, n+1) at the end, q = n - order
    q = n - order
    if num_samples is not None:
        samples = as_count(num_samples, "num_samples", 2)
        basis = _bernstein(q, np.linspace(0.0, 1.0, samples), xp=np)  # (K, q+1)
        rows = basis @ hodograph  # (K, n+1): P^(r)(s_k) = rows[k] @ P
        forms = rows[:, :, None] * rows[:, None, :]
    else:
        depth = as_count(depth, "depth", 0, _MAX_SUBDIVISION_DEPTH)
        tensor = _product_tensor(q, q)  # (q+1, q+1, 2q+1)
        coefficients = np.einsum("ijk,ia,jb->kab", tensor, hodograph, hodograph)
        pieces = _subdivision_matrices(2 * q, depth)  # (2**depth, 2q+1, 2q+1)
        forms = np.einsum("plk,kab->plab", pieces, coefficients).reshape(-1, n + 1, n + 1)
    forms = 0.5 * (forms + np.swapaxes(forms, -1, -2))
    forms.setflags(write=False)
    return forms


def _derivative_matrix(n: int, order: int) -> np.ndarray:
    """``(n - order + 1, n+1)``: the ``s``-derivative's control points from the curve's."""
    matrix = np.eye(n + 1)
    for _ in range(order):
        matrix = _hodograph(matrix)
    return matrix


def _elevation_matrix(p: int, q: int) -> np.ndarray:
    """``(q+1, p+1)``: degree-``p`` Bernstein coefficients raised to degree ``q >= p``."""
    matrix = np.eye(p + 1)
    for k in range(p, q):  # degree k -> k + 1
        ratio = (np.arange(1, k + 1) / (k + 1))[:, None]
        interior = ratio * matrix[:-1] + (1.0 - ratio) * matrix[1:]
        matrix = np.concatenate([matrix[:1], interior, matrix[-1:]])
    return matrix


@functools.lru_cache(maxsize=64)
def derivative_forms(
    n: int,
    orders: tuple[int, ...],
    degree: int,
    depth: int | None = 0,
    num_samples: int | None = None,
) -> np.ndarray:
    """Linear (one order) or bilinear (two orders) forms of derivative polynomials.

    For one coordinate sequence ``u (n+1,)`` of a curve's control points (and ``v``
    for a second), the Bernstein coefficients of ``u^(r)(s)`` (``orders = (r,)``) or
    of the product ``u^(r1)(s) v^(r2)(s)`` (``orders = (r1, r2)``), raised to
    ``degree`` and taken on each of the ``2**depth`` pieces (or, with
    ``num_samples``, the values at ``K`` equally spaced parameters) are ``F[q] @ u``
    or ``u @ F[q] @ v``. The airframe rows of the solver are built from them (a turn
    rate's ``x' y'' - y' x''`` is ``x @ F @ y - y @ F @ x`` with ``orders = (1, 2)``).
    ``s``-derivatives; the matrices are built on the host (cached).

    Args:
        n: degree of the curve.
        orders: one or two derivative orders in ``[0, n]``.
        degree: the degree to raise the polynomial to (coefficient forms), at least
            its own (``n - r`` or ``2 n - r1 - r2``).
        depth: subdivision depth (coefficient forms).
        num_samples: number of samples (sample forms), or ``None``.

    Returns:
        ``(Q, n+1)`` (one order) or ``(Q, n+1, n+1)`` (two), ``Q = 2**depth (degree+1)``
        or ``num_samples``.

    Examples:
        >>> derivative_forms(3, (1, 2), 3).shape  # x' y'' of a cubic, degree 3
        (4, 4, 4)
    """
    n = as_count(n, "n", 1)
    if len(orders) not in (1, 2):
        raise ValueError(f"orders must hold one or two derivative orders; got {orders!r}.")
    orders = tuple(as_count(r, "order", 0, n) for r in orders)
    matrices = [_derivative_matrix(n, r) for r in orders]  # (n - r + 1, n+1) each
    own = sum(n - r for r in orders)
    if num_samples is not None:
        samples = np.linspace(0.0, 1.0, as_count(num_samples, "num_samples", 1))
        values = [
            _bernstein(n - r, samples, xp=np) @ m for r, m in zip(orders, matrices, strict=True)
        ]
        forms = values[0] if len(values) == 1 else values[0][:, :, None] * values[1][:, None, :]
    else:
        degree = as_count(degree, "degree", own)
        depth = as_count(depth, "depth", 0, _MAX_SUBDIVISION_DEPTH)
        if len(orders) == 1:
            coefficients = matrices[0]  # (own+1, n+1)
        else:
            tensor = _product_tensor(n - orders[0], n - orders[1])
            coefficients = np.einsum("ijk,ia,jb->kab", tensor, *matrices)
        raised = np.einsum("qk,k...->q...", _elevation_matrix(own, degree), coefficients)
        pieces = _subdivision_matrices(degree, depth)  # (2**depth, degree+1, degree+1)
        forms = np.einsum("plk,k...->pl...", pieces, raised)
        forms = forms.reshape(-1, *forms.shape[2:])
    forms = np.ascontiguousarray(forms, dtype=np.float64)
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
    return 2.0 * (n + 1) * (depth + 1) * EPS * jnp.max(jnp.abs(coeffs), axis=-1)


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
    depth = as_count(depth, "depth", 0, _MAX_SUBDIVISION_DEPTH)
    return _compiled_bounds(as_coeffs(coeffs), depth)


# The public entry point, compiled once per shape and depth (eager, each level of the
# subdivision would dispatch its operations on their own); traced callers use _bounds.
_compiled_bounds = jax.jit(_bounds, static_argnums=1)
