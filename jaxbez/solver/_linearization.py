"""The solver's rows and their Jacobian at a point, kept in the problem's blocks."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from jaxbez._types import Array

__all__ = ["Linearization"]


class Linearization(NamedTuple):
    """The solver's rows at a point and their Jacobian, kept in the problem's blocks.

    Every kinematic row (speed, acceleration, airspace) depends on one vehicle's
    free points only, so its Jacobian is stored per vehicle, ``(m, R, L)`` with
    ``L = (n-3) d`` local variables, instead of a dense ``(m R, N)`` matrix that
    is mostly zeros; the separation rows (few) are dense.

    Attributes:
        values: ``(G,)`` rows ``g + margin``: the ``m R`` kinematic rows
            vehicle-major (row ``v R + r``), then the ``P K`` separation rows.
        kinematic: ``(m, R, L)`` derivatives of vehicle ``v``'s rows with respect
            to its own scaled variables ``z[v L:(v+1) L]``.
        separation: ``(P K, N)`` derivatives of the separation rows.
    """

    values: Array
    kinematic: Array
    separation: Array

    def transpose_times(self, weights: Array) -> Array:
        """``J^T weights``: ``(G,)`` -> ``(N,)``."""
        m, rows, _ = self.kinematic.shape
        kin = jnp.einsum("vrl,vr->vl", self.kinematic, weights[: m * rows].reshape(m, rows))
        return kin.reshape(-1) + self.separation.T @ weights[m * rows :]

    def times(self, direction: Array) -> Array:
        """``J direction``: ``(N,)`` -> ``(G,)``, the rows' first-order change."""
        m, _, local = self.kinematic.shape
        kin = jnp.einsum("vrl,vl->vr", self.kinematic, direction.reshape(m, local))
        return jnp.concatenate([kin.reshape(-1), self.separation @ direction])

    def gram(self, weights: Array) -> Array:
        """``J^T diag(weights) J``: ``(G,)`` -> ``(N, N)``, block-diagonal plus separation."""
        m, rows, local = self.kinematic.shape
        w = weights[: m * rows].reshape(m, rows)
        blocks = jnp.einsum("vrl,vr,vrk->vlk", self.kinematic, w, self.kinematic)
        eye = jnp.eye(m, dtype=blocks.dtype)
        kin = (eye[:, None, :, None] * blocks[:, :, None, :]).reshape(m * local, m * local)
        sep = self.separation
        return kin + sep.T @ (weights[m * rows :, None] * sep)

    def dense(self) -> Array:
        """The whole ``(G, N)`` Jacobian (tests and diagnostics)."""
        m, rows, _ = self.kinematic.shape
        eye = jnp.eye(m, dtype=self.kinematic.dtype)
        kin = (eye[:, None, :, None] * self.kinematic[:, :, None, :]).reshape(m * rows, -1)
        return jnp.concatenate([kin, self.separation])
