"""Path quantities: arc length (quadrature) and energy (closed form)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._checks import as_count, as_ctrl, as_duration
from jaxbez._numerics import safe_norm
from jaxbez._types import Array, ArrayLike, ControlPoints
from jaxbez.bezier._curves import _evaluate, _hodograph
from jaxbez.bezier._polynomials import _product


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
    ctrl = as_ctrl(ctrl, min_points=2)
    num_nodes = as_count(num_nodes, "num_nodes", 1)
    num_pieces = as_count(num_pieces, "num_pieces", 1)
    return _arc_length(ctrl, num_nodes, num_pieces)


# Compiled once per shape and quadrature: eager, a batch of curves of every new shape
# would dispatch each operation on its own.
@functools.partial(jax.jit, static_argnums=(1, 2))
def _arc_length(ctrl: Array, num_nodes: int, num_pieces: int) -> Array:
    s, w = _composite_gauss_legendre(num_nodes, num_pieces)
    velocity = _evaluate(_hodograph(ctrl), jnp.asarray(s))
    return jnp.einsum("k,...k->...", w, safe_norm(velocity))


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
    return _energy(as_ctrl(ctrl, min_points=2), as_duration(duration))


@jax.jit  # once per shape, as _arc_length
def _energy(ctrl: Array, duration: Array) -> Array:
    hodograph = _hodograph(ctrl)
    return jnp.mean(_product(hodograph, hodograph), axis=-1) / duration
