"""Vehicle pairs: their order, and the check of a group of curves."""

from __future__ import annotations

import functools

import numpy as np

from jaxbez._checks import as_ctrl
from jaxbez._types import Array, ArrayLike


@functools.lru_cache(maxsize=32)
def pair_indices(num_vehicles: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(i, j)``, ``i < j``, of the ``m (m-1) / 2`` vehicle pairs, in row order."""
    i, j = np.triu_indices(num_vehicles, k=1)
    i.setflags(write=False)
    j.setflags(write=False)
    return i, j


def require_group(ctrl: ArrayLike) -> Array:
    """Checks a group of curves ``(..., m, n+1, d)`` with ``m >= 2``; float64."""
    ctrl = as_ctrl(ctrl)
    if ctrl.ndim < 3 or ctrl.shape[-3] < 2:
        raise ValueError(f"ctrl must have shape (..., m, n+1, d) with m >= 2; got {ctrl.shape}.")
    return ctrl
