"""The lane pool: the solver's only host loop (continuous batching, repair, packing).

``S`` instances run on the ``config.lanes`` lanes of the compiled kernels
(`jaxbez.solver._kernel`), in groups of ``group_size`` lanes. The lanes run in
segments of ``segment_steps`` iterations; between segments (on the host, not per
iteration) the lanes still running are packed into the first groups, new instances
fill the lanes after them, and every finished lane hands its result back
(`Lanes`): a batch does not wait for its slowest
instance before new work starts, and the pool's tail runs on as few groups as it
needs (the others are skipped).

Repair (``config.repair``): a lane that stops ``CONVERGED`` although the cold dense
separation (`jaxbez.solver._kernel.compiled_check`) says a constraint is
violated (its trackers missed a basin of the distance) starts over once, from its
current point: fresh trackers, zero multipliers. Its counts carry over and the
budgets are shared by both passes, so a repair never makes the loop longer than
``max_steps``. The kernels do not know about repairs.

Every compiled call runs on the solve's `Executor`, its wait
watched (a wedged call raises `HangError`).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import jax
import numpy as np

from jaxbez._chunks import padded_chunks, take
from jaxbez._threads import Executor, factorisation_guard, wait_all
from jaxbez.scenarios import Scenario
from jaxbez.solver import _kernel
from jaxbez.solver._lanes import Lanes
from jaxbez.solver._solution import Status

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = ["CHECK_CHUNK", "check_lanes", "prepare", "run_groups", "run_pool"]

# Lanes per call of the repair's cold check (it runs on the few lanes that just
# converged, gathered and padded to this size: one compilation).
CHECK_CHUNK = 32


def _host(tree):
    """The pytree's leaves as numpy arrays (indexing them compiles nothing)."""
    return jax.tree.map(np.asarray, tree)


def check_lanes(
    z, lane_x0, lane_scenario, selected: np.ndarray, config: SolverConfig, executor: Executor
) -> np.ndarray:
    """`compiled_check` on the ``selected`` lanes only.

    The selected lanes (a few per segment) are gathered into padded chunks of
    `CHECK_CHUNK`, so that the check costs what they need, not a full pool.

    Returns:
        ``(L,)`` bool, True where a selected lane's point violates a cold row.
    """
    check = _kernel.compiled_check(config.compiled())
    index = np.flatnonzero(selected)
    size = min(CHECK_CHUNK, len(selected))
    out = np.zeros(len(selected), bool)
    z = np.asarray(z)
    chunks = [index[position] for _, position in padded_chunks(len(index), size)]

    def run(chunk):
        return np.asarray(check(z[chunk], lane_x0[chunk], take(lane_scenario, chunk)))

    for chunk, violated in zip(chunks, executor.map(run, chunks, kernel="check"), strict=True):
        out[chunk] = violated
    return out


def run_groups(segment, state, lane_x0, lane_scenario, groups: int, width: int, executor: Executor):
    """One segment of the first ``groups`` groups, on the executor's threads.

    Each group is one call of the compiled group ``segment`` (``width`` lanes); the
    calls run at once on the executor's threads (XLA runs one call on about one
    core), and the groups after them are left as they are. A group's largest
    factorisation is its lanes' ``N x N`` model matrices
    (`jaxbez._threads.factorisation_guard`; ``tests/test_solver_kernel.py``
    checks that no kernel factorises more).
    """
    size = np.shape(state.lane.z)[-1]
    guard = functools.partial(factorisation_guard, width * size * size)

    def run(g):
        part = slice(g * width, (g + 1) * width)
        inputs = (jax.tree.map(lambda x: x[part], tree) for tree in (state, lane_x0, lane_scenario))
        with guard():
            return _host(jax.block_until_ready(segment(*inputs)))

    done = executor.map(run, range(groups), kernel="segment")
    rest = jax.tree.map(lambda x: np.asarray(x)[groups * width :], state)
    return jax.tree.map(lambda *parts: np.concatenate(parts), *done, rest)


def _idle_lanes(x0: np.ndarray, scenario: Scenario, config: SolverConfig) -> Lanes:
    """The pool before its first instance: every lane holds instance 0's start and
    scenario and a zero state (numpy; idle: not RUNNING)."""
    lanes = np.zeros(config.lanes, int)
    lane_x0, lane_scenario = x0[lanes], take(scenario, lanes)
    state = _host(_kernel.initial_state(config.compiled(), lane_x0, lane_scenario))
    return Lanes(state, lane_x0, lane_scenario)


def run_pool(
    x0: np.ndarray, scenario: Scenario, config: SolverConfig, progress, executor: Executor
):
    """Solves ``S`` instances on the pool's lanes (``config.lanes``).

    Args:
        x0: ``(S, m, n-3, d)`` start points (m).
        scenario: ``(S,)`` host (numpy) scenarios, one per instance.
        config: the solver options.
        progress: a tqdm bar to advance by finished instances, or ``None``.
        executor: the solve's threads for compiled calls.

    Returns:
        ``(states, starts)``: the final `State` of every
        instance (numpy leaves, leading axis ``S``) and ``(S, m, n-3, d)`` the point
        its last pass started from (``x0``, or the repair's start).
    """
    total, width = x0.shape[0], config.group_size
    key = config.compiled()
    start, segment = _kernel.compiled_start(key), _kernel.compiled_segment(key)
    starts = np.array(x0)
    repaired = np.zeros(total, bool)
    lanes = _idle_lanes(starts, scenario, config)
    leaves, treedef = jax.tree.flatten(lanes.state)
    final = [np.empty((total, *x.shape[1:]), x.dtype) for x in leaves]
    pending = 0
    while True:
        packed = lanes.pack(starts, scenario, pending)
        pending += packed.new
        if not packed.occupied:
            break
        if packed.fresh.any():
            started = executor.submit(start, lanes.state, lanes.x0, lanes.scenario, packed.fresh)
            lanes.state = _host(wait_all([started], kernel="start")[0])
        lanes.carry_counts()
        groups = -(-packed.occupied // width)
        lanes.state = run_groups(
            segment, lanes.state, lanes.x0, lanes.scenario, groups, width, executor
        )
        done = lanes.finished()
        again = _repairs(lanes, done, repaired, config, executor)
        if again.any():
            repaired[lanes.item[again]] = True
            lanes.restart(again, starts, config.length_scale)
            done &= ~again
        if done.any():
            items, states = lanes.harvest(done)
            for out, part in zip(final, states, strict=True):
                out[items] = part
            if progress is not None:
                progress.update(len(items))
    return jax.tree.unflatten(treedef, final), starts


def prepare(x0: np.ndarray, scenario: Scenario, config: SolverConfig) -> None:
    """Has the group segment and the repair check compiled in the background.

    For instances like ``x0 (S, m, n-3, d)`` and ``scenario (S,)`` (their shapes
    only), so that they compile while the caller's thread compiles the start kernel
    (`jaxbez._cache.StoredProgram.prepare`); `run_pool` then waits for them.
    """
    key = config.compiled()
    lanes = _idle_lanes(x0, scenario, config)
    group = np.arange(config.group_size)
    _kernel.compiled_segment(key).prepare(
        *(take(tree, group) for tree in (lanes.state, lanes.x0, lanes.scenario))
    )
    if config.repair:
        chunk = np.arange(min(CHECK_CHUNK, config.lanes))
        _kernel.compiled_check(key).prepare(
            lanes.state.lane.z[chunk], lanes.x0[chunk], take(lanes.scenario, chunk)
        )


def _repairs(
    lanes: Lanes, done: np.ndarray, repaired: np.ndarray, config: SolverConfig, executor: Executor
) -> np.ndarray:
    """``(L,)`` bool: lanes that stopped ``CONVERGED`` for the first time although the
    cold check sees a violated row (``config.repair``); they start a second pass."""
    again = np.zeros(lanes.count, bool)
    if not config.repair:
        return again
    status = np.asarray(lanes.state.lane.status)
    candidate = done & (status == int(Status.CONVERGED)) & ~repaired[np.maximum(lanes.item, 0)]
    if candidate.any():
        violated = check_lanes(
            lanes.state.lane.z, lanes.x0, lanes.scenario, candidate, config, executor
        )
        again = candidate & violated
    return again
