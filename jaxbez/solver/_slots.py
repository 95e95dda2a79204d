"""Pair slots: which vehicle pairs have trackers and rows in the solver's loop.

In a fleet most pairs of vehicles never come near each other, and their rows are
inactive from the first iteration to the last. The solver therefore gives trackers
and rows to ``S`` *pair slots* per instance (`slot_count`), not to all ``P = m (m-1)
/ 2`` pairs: the slots hold the pairs whose certified lower distance bound
(`jaxbez.distance.culling.pair_lower_bounds`, boxes of ``2**CULL_DEPTH`` pieces) is
smallest. ``lane.pairs (S, 2)`` names each slot's two vehicles; every row block of a
pair (its trackers, rows, Jacobian blocks, curvature, multipliers) is indexed by slot.

At every iteration with the trackers' grid search the slots are *re-culled*
(`recull`): the ``S`` pairs with the smallest bounds (clipped at `REACH` ``E_min``, so
that pairs far apart never displace one another, and a pair already in a slot wins a
tie) keep or take a slot. A pair that keeps its slot keeps its trackers and
multipliers; a slot that takes a new pair starts with spread trackers (the grid
search that follows finds the pair's closest points) and zero multipliers. A method's
own per-row state (the SQP's warm start of its QP) is left as it is: it is only where
the next QP starts.

Culling changes which rows the optimiser sees, never what counts as a success: the
final check (`jaxbez.solver._certification`) is over all pairs, and a pair that
came within ``E_min`` without a slot fails it. With ``S = P`` (the paper preset,
spatial separation by default) there is nothing to cull and the loop is unchanged.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import distance, problem
from jaxbez._types import Array
from jaxbez.distance import culling
from jaxbez.scenarios import Scenario

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = [
    "CULL_DEPTH",
    "PER_VEHICLE",
    "REACH",
    "all_pairs",
    "culls",
    "every_pair",
    "initial_pairs",
    "pair_numbers",
    "recull",
    "slot_count",
    "spread_trackers",
]

# Pieces per path of the broad phase: 2**CULL_DEPTH.
CULL_DEPTH = 3
# Slots per vehicle of the automatic slot count for temporal separation.
PER_VEHICLE = 4
# Pairs whose bound is above REACH * E_min are all alike to the re-cull.
REACH = 2.0


def slot_count(scenario: Scenario, config: SolverConfig) -> int:
    """``S``: the pair slots of an instance of ``scenario``'s shape (static).

    ``config.pair_slots`` capped at ``P``; ``0`` (the default) is ``P`` for spatial
    separation (the paths of a fleet cross wherever they go, whenever each vehicle
    passes) and ``min(P, PER_VEHICLE m)`` for temporal separation.
    """
    m = scenario.num_vehicles
    pairs = m * (m - 1) // 2
    if config.pair_slots:
        return min(pairs, config.pair_slots)
    if scenario.separation == "temporal":
        return min(pairs, PER_VEHICLE * m)
    return pairs


def culls(scenario: Scenario, config: SolverConfig) -> bool:
    """Whether the instances of ``scenario``'s shape have fewer slots than pairs."""
    m = scenario.num_vehicles
    return slot_count(scenario, config) < m * (m - 1) // 2


def all_pairs(num_vehicles: int) -> np.ndarray:
    """``(P, 2)`` int32: every pair's two vehicles, in pair order."""
    return np.stack(distance.pair_indices(num_vehicles), -1).astype(np.int32)


def pair_numbers(pairs: Array, num_vehicles: int) -> Array:
    """``(..., 2)`` vehicles ``i < j`` -> their pair's number in pair order ``(...,)``."""
    i, j = pairs[..., 0], pairs[..., 1]
    return i * num_vehicles - i * (i + 1) // 2 + (j - i - 1)


def _bounds(free: Array, scenario: Scenario) -> Array:
    ctrl = problem.control_points(free, scenario)
    return culling.pair_lower_bounds(ctrl, separation=scenario.separation, depth=CULL_DEPTH)


def initial_pairs(free: Array, scenario: Scenario, config: SolverConfig) -> Array:
    """``(S, 2)`` int32: the slots' pairs at the free points ``(m, n-3, d)`` (m).

    Every pair in order without culling; else the ``S`` pairs with the smallest
    bounds, in pair order.
    """
    everything = all_pairs(scenario.num_vehicles)
    if not culls(scenario, config):
        return jnp.asarray(everything)
    slots = slot_count(scenario, config)
    _, chosen = jax.lax.top_k(-_bounds(free, scenario), slots)
    return jnp.asarray(everything)[jnp.sort(chosen)]


def spread_trackers(slots: int, config: SolverConfig) -> Array:
    """``(slots, K, 2)``: the trackers of a slot that takes a new pair (spread on the
    diagonal; the grid search that follows finds the pair's closest points)."""
    k = config.separation_trackers
    spread = (jnp.arange(k) + 0.5) / k
    return jnp.broadcast_to(jnp.stack([spread, spread], -1), (slots, k, 2))


def recull(
    pairs: Array, trackers: Array, multipliers: Array, free: Array, scenario: Scenario, config
) -> tuple[Array, Array, Array]:
    """The slots re-culled at the free points ``free (m, n-3, d)``.

    Args:
        pairs: ``(S, 2)`` the slots' pairs; trackers: ``(S, K, 2)``.
        multipliers: ``(G,)`` the rows' multipliers (kinematic rows first, then ``K``
            separation rows per slot).
        free: the current free points (m).
        scenario: the instance's scenario.
        config: the solver options.

    Returns:
        ``(pairs, trackers, multipliers)``: a slot whose pair stays keeps its
        trackers and multipliers; one that takes a new pair gets `spread_trackers`
        and zero multipliers.
    """
    m = scenario.num_vehicles
    total = m * (m - 1) // 2
    slots, per_slot = trackers.shape[:2]
    reach = REACH * scenario.min_separation
    current = pair_numbers(jnp.asarray(pairs), m)  # (S,)
    in_slot = jnp.zeros(total, bool).at[current].set(True)
    # Far pairs tie at the reach; of two tied pairs the one in a slot wins.
    priority = jnp.minimum(_bounds(free, scenario), reach) + jnp.where(in_slot, 0.0, 1e-9 * reach)
    _, wanted = jax.lax.top_k(-priority, slots)
    wanted = jnp.zeros(total, bool).at[wanted].set(True)
    keep = wanted[current]  # (S,)
    # As many newcomers as freed slots: the r-th newcomer takes the r-th freed slot.
    newcomers = jnp.nonzero(wanted & ~in_slot, size=slots, fill_value=0)[0]
    freed = jnp.nonzero(~keep, size=slots, fill_value=slots)[0]
    current = current.at[freed].set(newcomers.astype(current.dtype), mode="drop")
    new_pairs = jnp.asarray(all_pairs(m))[current]
    trackers = jnp.where(keep[:, None, None], trackers, spread_trackers(slots, config))
    kinematic = multipliers.shape[0] - slots * per_slot
    separation = multipliers[kinematic:].reshape(slots, per_slot)
    separation = jnp.where(keep[:, None], separation, 0.0).reshape(-1)
    return new_pairs, trackers, jnp.concatenate([multipliers[:kinematic], separation])


def every_pair(pairs, trackers, multipliers, num_vehicles: int):
    """The slots' trackers and multipliers laid out over every pair (numpy, host side).

    Args:
        pairs: ``(L, S, 2)`` the slots' vehicles; trackers: ``(L, S, K, 2)``.
        multipliers: ``(L, G)``: the kinematic rows', then ``K`` per slot.
        num_vehicles: ``m``.

    Returns:
        ``(trackers (L, P, K, 2), multipliers (L, G - S K + P K))``: a pair without a
        slot has the `spread_trackers` and zero multipliers (its rows were not in the
        problem the solver saw).
    """
    pairs, trackers, multipliers = map(np.asarray, (pairs, trackers, multipliers))
    lanes, slots, per_slot = trackers.shape[:3]
    total = num_vehicles * (num_vehicles - 1) // 2
    if slots == total:  # no culling: the slots are the pairs in order
        return trackers, multipliers
    number = np.asarray(pair_numbers(pairs, num_vehicles))  # (L, S)
    lane = np.arange(lanes)[:, None]
    spread = (np.arange(per_slot) + 0.5) / per_slot
    full = np.broadcast_to(np.stack([spread, spread], -1), (lanes, total, per_slot, 2)).copy()
    full[lane, number] = trackers
    kinematic = multipliers.shape[1] - slots * per_slot
    separation = np.zeros((lanes, total, per_slot), multipliers.dtype)
    separation[lane, number] = multipliers[:, kinematic:].reshape(lanes, slots, per_slot)
    flat = np.concatenate([multipliers[:, :kinematic], separation.reshape(lanes, -1)], axis=1)
    return full.astype(trackers.dtype), flat
