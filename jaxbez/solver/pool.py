"""The lane pool: the solver's only host loop (continuous batching, repair, packing).

``S`` instances run on the ``config.lanes`` lanes of the compiled kernels
(:mod:`jaxbez.solver.kernel`), in groups of ``group_size`` lanes. The lanes run in
segments of ``segment_steps`` iterations; between segments (on the host, not per
iteration) every finished lane hands its result back, the lanes still running are
packed into the first groups, and new instances fill the lanes after them: a batch
does not wait for its slowest instance before new work starts, and the pool's tail
runs on as few groups as it needs (the others are skipped). Moving a lane changes
nothing in its arithmetic (the group code does not depend on the lane's position).

Repair (``config.repair``): a lane that stops ``CONVERGED`` although the cold dense
separation (:func:`jaxbez.solver.kernel.compiled_check`) says a constraint is
violated (its trackers missed a basin of the distance) starts over once, from its
current point: fresh trackers, zero multipliers. Its counts carry over and the
budgets (``max_steps``, ``max_outer``) are shared by both passes, so a repair never
makes the loop longer than ``max_steps``. The counts are carried here, on the host:
the kernels do not know about repairs.
"""

from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor

import jax
import numpy as np

from jaxbez._chunks import cpu_threads, padded_chunks, take
from jaxbez.scenarios import Scenario
from jaxbez.solver import kernel
from jaxbez.solver.config import SolverConfig
from jaxbez.solver.solution import RUNNING, Status

__all__ = ["CHECK_CHUNK", "check_lanes", "run_groups", "run_pool"]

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


def _carry_counts(state, lanes: np.ndarray, counts: np.ndarray):
    """The repaired ``lanes`` continue from ``counts (k, 3)`` (outer, steps, evaluations).

    On the host's (numpy) state: nothing to compile.
    """
    changes = {}
    for k, name in enumerate(_COUNTS):
        field = np.array(getattr(state, name))
        field[lanes] += counts[:, k].astype(field.dtype)
        changes[name] = field
    return state._replace(**changes)


def _host(tree):
    """The pytree's leaves as numpy arrays (indexing them compiles nothing)."""
    return jax.tree.map(np.asarray, tree)


def _arrange(lane: np.ndarray, full: np.ndarray, *, keep, new, idle) -> np.ndarray:
    """A lane field after packing: the kept lanes, the new instances, idle filler."""
    return np.concatenate([lane[keep], full[new], lane[:idle]])


def run_groups(segment, state, lane_x0, lane_scenario, groups: int, width: int, executor):
    """One segment of the first ``groups`` groups, on the executor's threads.

    Each group is one call of the compiled group ``segment`` (``width`` lanes); the
    calls run at once on up to one thread per CPU (XLA runs one call on about one
    core), and the groups after them are left as they are.
    """

    def run(g):
        part = slice(g * width, (g + 1) * width)
        inputs = (jax.tree.map(lambda x: x[part], tree) for tree in (state, lane_x0, lane_scenario))
        return jax.block_until_ready(segment(*inputs))

    done = [_host(part) for part in executor.map(run, range(groups))]
    rest = jax.tree.map(lambda x: np.asarray(x)[groups * width :], state)
    return jax.tree.map(lambda *parts: np.concatenate(parts), *done, rest)


def _idle_lanes(x0: np.ndarray, scenario: Scenario, config: SolverConfig):
    """The pool before its first instance: every lane holds instance 0's start and
    scenario and a zero state (numpy; idle: not RUNNING)."""
    lanes = np.zeros(config.lanes, int)
    lane_x0, lane_scenario = x0[lanes], take(scenario, lanes)
    return (
        lane_x0,
        lane_scenario,
        _host(kernel.initial_state(config.compiled(), lane_x0, lane_scenario)),
    )


def run_pool(x0: np.ndarray, scenario: Scenario, config: SolverConfig, progress):
    """Solves ``S`` instances on the pool's lanes (``config.lanes``).

    Args:
        x0: ``(S, m, n-3, d)`` start points (m).
        scenario: ``(S,)`` host (numpy) scenarios, one per instance.
        config: the solver options.
        progress: a tqdm bar to advance by finished instances, or ``None``.

    Returns:
        ``(states, starts)``: the final :class:`~jaxbez.solver.al.State` of every
        instance (numpy leaves, leading axis ``S``) and ``(S, m, n-3, d)`` the point
        its last pass started from (``x0``, or the repair's start).
    """
    total, lanes, width = x0.shape[0], config.lanes, config.group_size
    key = config.compiled()
    start, segment = kernel.compiled_start(key), kernel.compiled_segment(key)
    starts = np.array(x0)
    repaired = np.zeros(total, bool)
    item = np.full(lanes, -1)  # the instance on each lane; -1: idle
    lane_x0, lane_scenario, state = _idle_lanes(starts, scenario, config)
    leaves, treedef = jax.tree.flatten(state)
    final = [np.empty((total, *x.shape[1:]), x.dtype) for x in leaves]
    pending, again = 0, np.zeros(lanes, bool)
    executor = ThreadPoolExecutor(max_workers=cpu_threads(), thread_name_prefix="jaxbez-group")
    with executor:
        while True:
            # Pack: the running lanes first, then the repaired ones, then new instances.
            running = np.flatnonzero((item >= 0) & ~again)
            repairs = np.flatnonzero(again)
            others = np.setdiff1d(np.arange(lanes), np.concatenate([running, repairs]))
            order = np.concatenate([running, repairs, others])
            used = len(running) + len(repairs)
            new = np.arange(pending, min(total, pending + lanes - used))
            pending += len(new)
            counts = np.stack([np.asarray(getattr(state, n))[repairs] for n in _COUNTS], -1)
            state = take(state, order)
            item = np.concatenate([item[order[:used]], new, np.full(lanes - used - len(new), -1)])
            occupied = used + len(new)
            fresh = np.zeros(lanes, bool)
            fresh[len(running) : occupied] = True
            lane_x0 = lane_x0[order]
            lane_x0[fresh] = starts[item[fresh]]
            arrange = functools.partial(_arrange, keep=order[:used], new=new, idle=lanes - occupied)
            lane_scenario = jax.tree.map(arrange, lane_scenario, scenario)
            if not occupied:
                break
            if fresh.any():
                state = _host(start(state, lane_x0, lane_scenario, fresh))
            state = _carry_counts(state, np.arange(len(running), used), counts)
            groups = -(-occupied // width)
            state = run_groups(segment, state, lane_x0, lane_scenario, groups, width, executor)
            status = np.asarray(state.status)
            done = (status != RUNNING) & (item >= 0)
            again = _repairs(state, status, done, item, repaired, lane_x0, lane_scenario, config)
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
            item[done] = -1
    return jax.tree.unflatten(treedef, final), starts


def prepare(x0: np.ndarray, scenario: Scenario, config: SolverConfig) -> None:
    """Has the group segment and the repair check compiled in the background.

    For instances like ``x0 (S, m, n-3, d)`` and ``scenario (S,)`` (their shapes
    only), so that they compile while the caller's thread compiles the start kernel
    (:meth:`jaxbez._cache.StoredProgram.prepare`); :func:`run_pool` then waits for them.
    """
    key = config.compiled()
    lane_x0, lane_scenario, state = _idle_lanes(x0, scenario, config)
    group = np.arange(config.group_size)
    kernel.compiled_segment(key).prepare(
        *(take(tree, group) for tree in (state, lane_x0, lane_scenario))
    )
    if config.repair:
        chunk = np.arange(min(CHECK_CHUNK, config.lanes))
        kernel.compiled_check(key).prepare(
            state.z[chunk], lane_x0[chunk], take(lane_scenario, chunk)
        )


def _repairs(state, status, done, item, repaired, lane_x0, lane_scenario, config) -> np.ndarray:
    """``(L,)`` bool: lanes that stopped ``CONVERGED`` for the first time although the
    cold check sees a violated row (``config.repair``); they start a second pass."""
    again = np.zeros(len(status), bool)
    if not config.repair:
        return again
    candidate = done & (status == int(Status.CONVERGED)) & ~repaired[np.maximum(item, 0)]
    if candidate.any():
        again = candidate & check_lanes(state.z, lane_x0, lane_scenario, candidate, config)
    return again
