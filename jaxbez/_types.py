"""Shape aliases used in signatures and docstrings across jaxbez.

One convention everywhere (see ``shared/DESIGN.md``):

* control points: ``(..., n+1, d)`` -- one row per control point, ``d`` spatial
  coordinates (2 or 3 for paths, any ``d >= 1`` for the curve math); leading axes
  are batch axes;
* scalar Bernstein coefficients: ``(..., n+1)`` -- a polynomial of degree ``n`` on
  ``[0, 1]`` such as ``|P'(s)|**2``;
* curve parameters: ``(k,)`` values of ``s`` in ``[0, 1]``.

The aliases are plain ``jax.Array`` at runtime; they exist to make signatures read
like the docstrings.
"""

from __future__ import annotations

from typing import TypeAlias

import jax
import numpy as np

Array: TypeAlias = jax.Array
ArrayLike: TypeAlias = jax.Array | np.ndarray | float | int

ControlPoints: TypeAlias = jax.Array
"""``(..., n+1, d)`` control points, in metres for paths."""

BernsteinCoeffs: TypeAlias = jax.Array
"""``(..., n+1)`` Bernstein coefficients of a scalar polynomial on ``[0, 1]``."""

Params: TypeAlias = jax.Array
"""``(k,)`` curve parameters ``s`` in ``[0, 1]``."""
