"""The compiled kernels the pool calls: start lanes, run a segment, check lanes.

A *lane* holds one instance (scenario x start) of the pool; the kernels take every
lane's `State`, start point ``x0 (L, m, n-3, d)`` and
scenario ``(L,)``. They are built once per
[`SolverConfig.compiled`][jaxbez.solver.SolverConfig.compiled] key (and ``jax.jit`` compiles once
per lane count, which the config fixes):

* `compiled_start` starts the lanes flagged ``fresh`` on their (new) instance;
* `compiled_segment` runs up to ``segment_steps`` iterations of the running
  lanes of one group of ``group_size`` lanes (a ``while_loop`` of ``vmap`` of the
  shared evaluation and the method's step, `jaxbez.solver._core`);
  finished lanes do nothing;
* `compiled_check`, the repair's test: does the cold dense separation
  (`jaxbez.solver.rows.cold_rows`) see a violated row at ``z``?

What to do with the results (packing, refill, repair) is the host's:
`jaxbez.solver.pool`.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez._cache import StoredProgram
from jaxbez._chunks import take
from jaxbez.solver import _core, rows
from jaxbez.solver._solution import RUNNING

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = ["RESTART_CHUNK", "compiled_check", "compiled_segment", "compiled_start", "initial_state"]

# Lanes started per pass of the start loop: only the fresh lanes (a few dozen of 256
# in a pool's steady state) are started, in chunks of this size.
RESTART_CHUNK = 32


def _strict(state):
    """No weak types: every call sees the same signature (one compilation)."""
    return jax.tree.map(lambda x: jnp.asarray(x, x.dtype), state)


@functools.lru_cache(maxsize=16)
def compiled_start(config: SolverConfig):
    """jit: ``(state, x0, scenario, fresh) -> state`` with the ``fresh`` lanes started.

    Only the fresh lanes are started (initial trackers and the cost's Hessian cost
    about an iteration), gathered in chunks of `RESTART_CHUNK`.
    """

    def start(state, x0, scenario, fresh):
        lanes = fresh.shape[0]
        chunk = min(RESTART_CHUNK, lanes)
        index = jnp.nonzero(fresh, size=lanes + chunk, fill_value=lanes)[0]

        def body(carry):
            k, state = carry
            lane = jax.lax.dynamic_slice(index, (k * chunk,), (chunk,))  # `lanes`: none
            safe = jnp.minimum(lane, lanes - 1)
            new = _strict(jax.vmap(_init(config))(x0[safe], take(scenario, safe)))
            state = jax.tree.map(lambda s, n: s.at[lane].set(n, mode="drop"), state, new)
            return k + 1, state

        count = jnp.sum(fresh)
        _, state = jax.lax.while_loop(
            lambda carry: carry[0] * chunk < count, body, (jnp.array(0), state)
        )
        return state

    return StoredProgram("start", start, repr(config))


@functools.lru_cache(maxsize=16)
def compiled_segment(config: SolverConfig):
    """jit: ``(state, x0, scenario) -> state``: one group after up to ``segment_steps`` steps.

    A group is ``config.group_size`` lanes; the pool runs every occupied group through
    this one compiled function (several at once, on threads). Each call is a
    ``while_loop`` of ``vmap`` of one step over the group's lanes, which ends after
    ``segment_steps`` iterations or once none of them is running. Every instance is
    therefore computed by the same compiled code, whatever lane, group or batch it
    runs in: its arithmetic, and so its result, does not depend on the batch (XLA's
    code for a ``vmap`` depends on its width, not on the position of a lane in it).

    The iteration counter ``k`` is one scalar per group, so the trackers' search
    (where ``k mod separation_search_every == 0``) is a real branch. Every pass of an
    instance starts at a segment's start, so ``k`` is the pass's own iteration count
    modulo ``segment_steps``: the schedule counts the instance's own iterations,
    whatever lane, group or batch it runs in.
    """

    def advance(state, x0, scenario, search):
        culled = _core.recull(state, x0, scenario, config, search)
        here = _core.evaluate(culled.lane, x0, scenario, config, search)
        new = _strict(config.method.step(culled, here, config))
        running = state.lane.status == RUNNING
        return jax.tree.map(lambda a, b: jnp.where(running, a, b), new, state)

    def run_group(state, x0, scenario):
        lanes = jax.vmap(advance, in_axes=(0, 0, 0, None))

        def body(carry):
            k, st = carry
            return k + 1, lanes(st, x0, scenario, k % config.separation_search_every == 0)

        _, state = jax.lax.while_loop(
            lambda carry: (
                (carry[0] < config.segment_steps) & jnp.any(carry[1].lane.status == RUNNING)
            ),
            body,
            (jnp.array(0), state),
        )
        return state

    return StoredProgram("segment", run_group, repr(config))


@functools.lru_cache(maxsize=16)
def compiled_check(config: SolverConfig):
    """jit(vmap): ``(z, x0, scenario) -> (L,)`` bool, a cold row above ``feasibility_tol``.

    The rows are `jaxbez.solver.rows.cold_rows` (the kinematic rows and one
    separation row per pair from a fresh local distance search, what the scipy
    reference uses).
    """

    def violated(z, x0, scenario):
        scale = rows.scaling(x0, scenario, config)
        return jnp.max(rows.cold_rows(z, scale, scenario, config)) > config.feasibility_tol

    return StoredProgram("check", jax.vmap(violated), repr(config))


@functools.lru_cache(maxsize=16)
def _init(config: SolverConfig):
    """jit: one instance's `jaxbez.solver._core.init`, shared by `initial_state`
    and the start kernel, so that JAX traces it once (its trace is cached by shapes)."""
    return jax.jit(lambda x, s: _core.init(x, s, config))


@functools.lru_cache(maxsize=16)
def _compiled_init(config: SolverConfig):
    """`_init` as a stored program (a warm cache gives its shapes untraced)."""
    return StoredProgram("init", _init(config), repr(config))


def initial_state(config: SolverConfig, x0, scenario):
    """A zero state of the pool's shape (``x0 (L, ...)``, ``scenario (L,)``), in numpy
    (eager ``jnp.zeros`` would compile a program per field)."""
    shapes = _compiled_init(config).shapes(x0[0], take(scenario, 0))
    lanes = x0.shape[0]
    return jax.tree.map(lambda x: np.zeros((lanes, *x.shape), x.dtype), shapes)
