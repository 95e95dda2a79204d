"""The lane pool: the solver's only host loop (continuous batching, repair, tail).

``S`` instances run on ``L`` lanes of the compiled kernels
(:mod:`jaxbez.solver.kernel`). The lanes run in segments of ``segment_steps``
iterations; between segments (on the host, not per iteration) every finished lane
hands its result back and takes the next pending instance, so that a batch does not
wait for its slowest instance before new work starts.

Repair (``config.repair``): a lane that stops ``CONVERGED`` although the cold dense
separation (:func:`jaxbez.solver.kernel.compiled_check`) says a constraint is
violated (its trackers missed a basin of the distance) starts over once, in place,
from its current point: fresh trackers, zero multipliers. Its counts carry over and
the budgets (``max_steps``, ``max_outer``) are shared by both passes, so a repair
never makes the loop longer than ``max_steps``. The counts are carried here, on the
host: the kernels do not know about repairs.

The tail (``config.tail_lanes``): once nothing is pending and at most
``tail_lanes`` lanes run, they move to a pool of that many lanes, which costs less
per iteration.
"""

from __future__ import annotations

import jax
import numpy as np

from jaxbez._chunks import padded_chunks, take
from jaxbez.scenarios import Scenario
from jaxbez.solver import kernel
from jaxbez.solver.config import SolverConfig
from jaxbez.solver.solution import RUNNING, Status

__all__ = ["CHECK_CHUNK", "check_lanes", "run_pool"]

# Lanes per call of the repair's cold check (it runs on the few lanes that just
# converged, gathered and padded to this size: one compilation).
CHECK_CHUNK = 32

_COUNTS = ("outer", "steps", "evaluations")  # what a repair pass continues from


def check_lanes(z, lane_x0, lane_scenario, selected: np.ndarray, config: SolverConfig):
    """:func:`~jaxbez.solver.kernel.compiled_check` on the ``selected`` lanes only.

    The selected lanes (a few per segment) are gathered into padded chunks of
    :data:`CHECK_CHUNK`, so that the check costs what they need, not a full pool.

    Returns:
        ``(L,)`` bool, True where a selected lane's point violates a cold row.
    """
    check = kernel.compiled_check(config.compiled())
    index = np.flatnonzero(selected)
    size = min(CHECK_CHUNK, len(selected))
    out = np.zeros(len(selected), bool)
    z = np.asarray(z)
    for _, position in padded_chunks(len(index), size):
        chunk = index[position]
        violated = np.asarray(check(z[chunk], lane_x0[chunk], take(lane_scenario, chunk)))
        out[chunk] = violated
    return out


@jax.jit
def _add_counts(state, offsets):
    """``state`` with ``offsets (L, 3)`` added to (outer, steps, evaluations)."""
    return state._replace(**{
        name: getattr(state, name) + offsets[:, k].astype(getattr(state, name).dtype)
        for k, name in enumerate(_COUNTS)
    })  # fmt: skip


def _carry_counts(state, lanes: np.ndarray, counts: np.ndarray):
    """The repaired ``lanes`` continue from ``counts (k, 3)`` (outer, steps, evaluations).

    One compiled addition over all lanes (zeros elsewhere): a per-lane update would
    compile again for every number of repaired lanes.
    """
    if not len(lanes):
        return state
    offsets = np.zeros((state.steps.shape[0], len(_COUNTS)), np.int64)
    offsets[lanes] = counts
    return _add_counts(state, offsets)


def run_pool(x0: np.ndarray, scenario: Scenario, config: SolverConfig, progress, lanes: int):
    """Solves ``S`` instances on ``lanes`` lanes (some idle if ``S < lanes``).

    Args:
        x0: ``(S, m, n-3, d)`` start points (m).
        scenario: ``(S,)`` host (numpy) scenarios, one per instance.
        config: the solver options.
        progress: a tqdm bar to advance by finished instances, or ``None``.
        lanes: the pool's lane count (one compilation per lane count).

    Returns:
        ``(states, starts)``: the final :class:`~jaxbez.solver.al.State` of every
        instance (numpy leaves, leading axis ``S``) and ``(S, m, n-3, d)`` the point
        its last pass started from (``x0``, or the repair's start).
    """
    total = x0.shape[0]
    key = config.compiled()
    start, segment = kernel.compiled_start(key), kernel.compiled_segment(key)
    starts = np.array(x0)
    repaired = np.zeros(total, bool)
    item = np.where(np.arange(lanes) < total, np.arange(lanes), -1)  # instance per lane; -1: idle
    pending = min(lanes, total)
    lane_x0, lane_scenario = starts[item], take(scenario, item)  # idle lanes: a copy
    fresh = item >= 0
    carried, counts = np.zeros(0, int), np.zeros((0, 3), np.int64)
    state = kernel.initial_state(key, lane_x0, lane_scenario)
    leaves, treedef = jax.tree.flatten(state)
    final = [np.empty((total, *x.shape[1:]), x.dtype) for x in leaves]
    while True:
        state = start(state, lane_x0, lane_scenario, fresh)
        state = _carry_counts(state, carried, counts)
        state = segment(state, lane_x0, lane_scenario)
        status = np.asarray(state.status)
        done = (status != RUNNING) & (item >= 0)
        again = np.zeros(lanes, bool)
        if config.repair:
            candidate = done & (status == int(Status.CONVERGED))
            candidate &= ~repaired[np.maximum(item, 0)]
            if candidate.any():
                again = candidate & check_lanes(state.z, lane_x0, lane_scenario, candidate, config)
        if again.any():
            k = item[again]
            repaired[k] = True
            z = np.asarray(state.z)[again].reshape(starts[k].shape)
            starts[k] = lane_x0[again] + config.length_scale * z
            done &= ~again
        if done.any():
            for out, leaf in zip(final, jax.tree.leaves(state), strict=True):
                out[item[done]] = np.asarray(leaf)[done]
            if progress is not None:
                progress.update(int(done.sum()))
        free_lanes = np.flatnonzero(done)
        new = free_lanes[: max(0, min(len(free_lanes), total - pending))]
        item[free_lanes] = -1
        item[new] = np.arange(pending, pending + len(new))
        pending += len(new)
        if np.all(item < 0):
            break
        if (
            pending >= total
            and 0 < config.tail_lanes < lanes
            and np.sum(item >= 0) <= config.tail_lanes
        ):
            # The tail: the running lanes (and idle ones to fill up) move to a pool of
            # tail_lanes lanes. Idle lanes are not running (finished, or never used).
            keep = np.concatenate([np.flatnonzero(item >= 0), np.flatnonzero(item < 0)])
            keep = keep[: config.tail_lanes]
            taken = np.zeros(lanes, bool)
            taken[new] = True  # lanes that just took the last pending instances
            state = take(state, keep)
            lane_x0, lane_scenario = lane_x0[keep], take(lane_scenario, keep)
            item, again, new = item[keep], again[keep], np.flatnonzero(taken[keep])
            lanes = config.tail_lanes
        fresh = np.zeros(lanes, bool)
        fresh[new] = True
        fresh |= again
        carried = np.flatnonzero(again)
        counts = np.stack([np.asarray(getattr(state, name))[again] for name in _COUNTS], -1)
        if fresh.any():
            lane_x0 = np.array(lane_x0)
            lane_x0[fresh] = starts[item[fresh]]
            if len(new):

                def refill(lane, full, new=new, item=item):
                    lane = np.array(lane)
                    lane[new] = full[item[new]]
                    return lane

                lane_scenario = jax.tree.map(refill, lane_scenario, scenario)
    return jax.tree.unflatten(treedef, final), starts
