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
  the hodograph of a straight line); the path quantities [`arc_length`][jaxbez.bezier.arc_length]
  and [`energy`][jaxbez.bezier.energy] need at least two control points.

Every function here is pure and works on any number of leading batch axes, under
`jax.jit`, `jax.vmap` and `jax.grad`. The degree ``n`` and the
dimension ``d`` are read from array shapes, so they are static under ``jit``.
Input is checked on the host where the values are known (``ValueError`` with the
reason); under ``jit`` only shape checks can run, since values are abstract.

The package's private modules: ``_curves`` (basis, evaluation, subdivision,
derivatives), ``_polynomials`` (scalar Bernstein polynomials) and ``_paths`` (arc
length, energy); the names below are the API.

Examples:
    >>> import jax.numpy as jnp
    >>> from jaxbez import bezier
    >>> ctrl = jnp.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.0]])  # degree 2, 2D
    >>> bezier.evaluate(ctrl, jnp.array([0.0, 0.5, 1.0]))
    Array([[0., 0.],
           [1., 1.],
           [2., 0.]], dtype=float64)
"""

from jaxbez.bezier._curves import bernstein, derivative, elevate, evaluate, split, subdivide
from jaxbez.bezier._paths import arc_length, energy
from jaxbez.bezier._polynomials import (
    bounds,
    derivative_forms,
    product,
    squared_derivative_forms,
)

__all__ = [
    "arc_length",
    "bernstein",
    "bounds",
    "derivative",
    "derivative_forms",
    "elevate",
    "energy",
    "evaluate",
    "product",
    "split",
    "squared_derivative_forms",
    "subdivide",
]
