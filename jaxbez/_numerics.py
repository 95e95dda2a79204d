"""Floating-point helpers shared by the curve, distance and solver code (private)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxbez._types import Array

EPS = float(np.finfo(np.float64).eps)
"""float64 machine epsilon."""

TINY = 1e-300
"""A positive number far below any length or squared length that matters."""


def safe_norm(x: Array, axis: int = -1) -> Array:
    """Euclidean norm whose gradient is 0 (not NaN) at the zero vector."""
    squared = jnp.sum(x * x, axis=axis)
    positive = squared > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, squared, 1.0)), 0.0)
