"""The solver's rows and their Jacobian at a point, kept in the problem's blocks."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from jaxbez._types import Array

__all__ = ["DENSE_UP_TO", "Linearization"]

# Up to this many vehicles the separation rows' products go through their dense
# ``(S K, N)`` matrix (small enough, and one matrix product instead of scatters); above,
# through the pair blocks, whose work grows with the pairs rather than with m^3.
DENSE_UP_TO = 8


class Linearization(NamedTuple):
    """The solver's rows at a point and their Jacobian, kept in the problem's blocks.

    Every kinematic row (speed, acceleration, airspace) depends on one vehicle's
    free points only, so its Jacobian is stored per vehicle, ``(m, R, L)`` with
    ``L = (n-3) d`` local variables; every separation row depends on the two
    vehicles of its pair only, so its Jacobian is stored per pair, ``(S, K, 2, L)``
    (``K`` rows per pair slot, the first vehicle's block then the second's). Storage
    and work grow with the pairs, never with a dense ``(G, N)`` matrix that is mostly
    zeros.

    Up to `DENSE_UP_TO` vehicles the separation products use the dense form of the
    blocks (`dense_separation`).

    Attributes:
        values: ``(G,)`` rows ``g + margin``: the ``m R`` kinematic rows
            vehicle-major (row ``v R + r``), then the ``S K`` separation rows
            (row ``m R + s K + k``).
        kinematic: ``(m, R, L)`` derivatives of vehicle ``v``'s rows with respect
            to its own scaled variables ``z[v L:(v+1) L]``.
        separation: ``(S, K, 2, L)`` derivatives of pair slot ``s``'s rows with
            respect to the scaled variables of its two vehicles.
        pairs: ``(S, 2)`` int, the two vehicles of each pair slot.
    """

    values: Array
    kinematic: Array
    separation: Array
    pairs: Array

    def _split(self, weights: Array) -> tuple[Array, Array]:
        """``(G,)`` -> ``(m, R)`` kinematic and ``(S, K)`` separation parts."""
        m, rows, _ = self.kinematic.shape
        slots, per_slot = self.separation.shape[:2]
        return weights[: m * rows].reshape(m, rows), weights[m * rows :].reshape(slots, per_slot)

    def _dense(self) -> bool:
        return self.kinematic.shape[0] <= DENSE_UP_TO

    def dense_separation(self) -> Array:
        """The separation rows' ``(S K, N)`` Jacobian (zeros outside each pair's blocks)."""
        m, _, local = self.kinematic.shape
        slots, per_slot = self.separation.shape[:2]
        one_hot = (self.pairs[:, :, None] == jnp.arange(m)).astype(self.separation.dtype)
        sep = jnp.einsum("sv,skl->skvl", one_hot[:, 0], self.separation[:, :, 0])
        sep += jnp.einsum("sv,skl->skvl", one_hot[:, 1], self.separation[:, :, 1])
        return sep.reshape(slots * per_slot, m * local)

    def transpose_times(self, weights: Array) -> Array:
        """``J^T weights``: ``(G,)`` -> ``(N,)``."""
        w_kin, w_sep = self._split(weights)
        out = jnp.einsum("vrl,vr->vl", self.kinematic, w_kin)
        if self._dense():
            return out.reshape(-1) + self.dense_separation().T @ w_sep.reshape(-1)
        pair_part = jnp.einsum("skpl,sk->spl", self.separation, w_sep)  # (S, 2, L)
        return out.at[self.pairs].add(pair_part).reshape(-1)

    def times(self, direction: Array) -> Array:
        """``J direction``: ``(N,)`` -> ``(G,)``, the rows' first-order change."""
        m, _, local = self.kinematic.shape
        per_vehicle = direction.reshape(m, local)
        kin = jnp.einsum("vrl,vl->vr", self.kinematic, per_vehicle)
        if self._dense():
            return jnp.concatenate([kin.reshape(-1), self.dense_separation() @ direction])
        sep = jnp.einsum("skpl,spl->sk", self.separation, per_vehicle[self.pairs])
        return jnp.concatenate([kin.reshape(-1), sep.reshape(-1)])

    def gram(self, weights: Array) -> Array:
        """``J^T diag(weights) J``: ``(G,)`` -> ``(N, N)``: per vehicle, plus per pair."""
        m, _, local = self.kinematic.shape
        w_kin, w_sep = self._split(weights)
        blocks = jnp.einsum("vrl,vr,vrk->vlk", self.kinematic, w_kin, self.kinematic)
        if self._dense():
            eye = jnp.eye(m, dtype=blocks.dtype)
            kin = (eye[:, None, :, None] * blocks[:, :, None, :]).reshape(m * local, m * local)
            sep = self.dense_separation()
            return kin + sep.T @ (w_sep.reshape(-1)[:, None] * sep)
        out = jnp.zeros((m, local, m, local), blocks.dtype)
        out = out.at[jnp.arange(m), :, jnp.arange(m), :].add(blocks)
        pair_blocks = jnp.einsum("skpl,sk,skqj->spqlj", self.separation, w_sep, self.separation)
        rows, cols = self.pairs[:, :, None], self.pairs[:, None, :]  # (S, 2, 1), (S, 1, 2)
        out = out.at[rows, :, cols, :].add(pair_blocks)
        return out.reshape(m * local, m * local)

    def dense(self) -> Array:
        """The whole ``(G, N)`` Jacobian (tests and diagnostics)."""
        m, rows, _ = self.kinematic.shape
        eye = jnp.eye(m, dtype=self.kinematic.dtype)
        kin = (eye[:, None, :, None] * self.kinematic[:, :, None, :]).reshape(m * rows, -1)
        return jnp.concatenate([kin, self.dense_separation()])
