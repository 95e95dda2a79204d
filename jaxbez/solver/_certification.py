"""The certified check of returned points, and the costs reported with them.

``success`` in a `Solution` is this check, never the
optimiser's own view: speed and acceleration through Bernstein coefficients on
``2**bound_depth`` pieces, the airspace on the control points, and a branch-and-bound
lower bound of every vehicle pair's path distance
(`jaxbez.distance.branch_and_bound.search`), or for temporal separation the certified
closest approach at one instant (`jaxbez.distance.closest_approach` at depth
`TEMPORAL_DEPTH`); and the scenario itself
([`jaxbez.scenarios.is_valid`][]: one built without validation, with a fixed point
outside the airspace or a negative radius, is never a success). The independent verifier,
[`jaxbez.verify`][], shares none of this code.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier, distance, problem
from jaxbez._cache import StoredProgram
from jaxbez._checks import check_free
from jaxbez._chunks import map_padded, take
from jaxbez._types import Array
from jaxbez.distance import branch_and_bound
from jaxbez.scenarios import Scenario, is_valid
from jaxbez.solver._scaling import scaling

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = ["TEMPORAL_DEPTH", "certify", "certify_one", "finish", "prepare_finish"]

# Subdivision depth of the temporal separation's certified bound: its excess over the
# true closest approach shrinks like 4**-depth (docs/distance.md).
TEMPORAL_DEPTH = 16


def certify_one(free: Array, scenario: Scenario, bound_depth: int, tol) -> tuple[Array, Array]:
    """``(max_violation, min_separation)`` of one scenario's free points ``(m, n-3, d)``."""
    blocks = problem.constraints(
        free, scenario, "certified", bound_depth=bound_depth, include_separation=False
    )
    worst = jnp.max(
        jnp.concatenate(
            [
                blocks.speed_min,
                blocks.speed_max,
                blocks.accel,
                blocks.airspace,
                *(blocks.climb, blocks.turn_rate, blocks.load_factor),  # 0 rows without limits
                blocks.zones,  # 0 rows without zones
            ]
        )
    )
    pair_i, pair_j = distance.pair_indices(scenario.num_vehicles)
    if len(pair_i) and scenario.separation == "temporal":
        ctrl = problem.control_points(free, scenario)
        found = distance.pairwise_closest_approach(ctrl, depth=TEMPORAL_DEPTH)
        min_separation = jnp.min(found.lower)
        worst = jnp.maximum(worst, 1.0 - min_separation / scenario.min_separation)
    elif len(pair_i):
        ctrl = problem.control_points(free, scenario)
        search = functools.partial(
            branch_and_bound.search, capacity=64, batch=8, max_iterations=200, initial_depth=2
        )
        found = jax.vmap(search, in_axes=(0, 0, None))(ctrl[pair_i], ctrl[pair_j], tol)
        min_separation = jnp.min(found.lower)
        worst = jnp.maximum(worst, 1.0 - min_separation / scenario.min_separation)
    else:
        min_separation = jnp.array(jnp.inf)
    max_violation = jnp.maximum(worst, 0.0)
    accepted = jnp.isfinite(max_violation) & is_valid(scenario)
    return jnp.where(accepted, max_violation, jnp.inf), min_separation


@functools.partial(jax.jit, static_argnames=("bound_depth",))
def _certify_batch(free, scenarios, tol, bound_depth):
    return jax.vmap(lambda x, s: certify_one(x, s, bound_depth, tol))(free, scenarios)


def certify(
    free: Array, scenarios: Scenario, *, bound_depth: int = 2, tol: float = 1e-3
) -> tuple[Array, Array]:
    """The solver's certified check of free points, for a batch ``(B,)``.

    Speed and acceleration through Bernstein coefficients on ``2**bound_depth``
    pieces, the airspace on the control points, and every vehicle pair's
    branch-and-bound distance lower bound (tolerance ``tol`` metres), or for temporal
    separation its certified closest approach at one instant; a scenario that
    [`jaxbez.scenarios.is_valid`][] refuses gets an infinite violation.

    Args:
        free: ``(B, m, n-3, d)`` free control points (m).
        scenarios: batch shape ``(B,)``.
        bound_depth: subdivision depth of the Bernstein bounds.
        tol: distance tolerance (m) of the branch and bound (spatial separation).

    Returns:
        ``(max_violation, min_separation)``, each ``(B,)``: the largest residual
        ``max(0, g)`` (dimensionless; 0 passes) and the certified smallest distance
        (m).
    """
    free = check_free(free, scenarios)
    return _certify_batch(free, scenarios, jnp.asarray(tol, jnp.float64), bound_depth)


@functools.lru_cache(maxsize=16)
def _compiled_finish(config: SolverConfig):
    """jit(vmap(certified check + costs)) of final points."""

    def finish_chunk(free, starts, scenario, invalid):
        max_violation, min_sep = jax.vmap(
            lambda x, s: certify_one(x, s, config.bound_depth, config.certify_tol)
        )(free, scenario)
        max_violation = jnp.where(invalid, jnp.inf, max_violation)
        ctrl = problem.control_points(free, scenario)
        energy = jnp.sum(bezier.energy(ctrl, scenario.duration[:, None]), axis=-1)
        length = jnp.sum(bezier.arc_length(ctrl), axis=-1)
        unit = jax.vmap(lambda x, s: scaling(x, s, config).cost)(starts, scenario)
        return ctrl, energy, length, max_violation, min_sep, unit

    return StoredProgram("finish", finish_chunk, repr(config))


def prepare_finish(x0: np.ndarray, scenario: Scenario, config: SolverConfig) -> None:
    """Has `finish`'s program compiled in the background, for ``S`` instances like
    ``x0 (S, m, n-3, d)`` and ``scenario (S,)`` (their shapes only), while they are solved."""
    chunk = np.minimum(np.arange(config.group_size), x0.shape[0] - 1)
    example = take((x0, scenario), chunk)
    invalid = np.zeros(config.group_size, bool)
    _compiled_finish(config.compiled()).prepare(example[0], example[0], example[1], invalid)


def finish(
    free: np.ndarray,
    starts: np.ndarray,
    scenario: Scenario,
    invalid: np.ndarray,
    config: SolverConfig,
    executor=None,
):
    """The certified check and costs of all instances, in padded chunks of ``group_size``.

    One compiled width for every batch (a chunk's slowest pair sets its loop length,
    so small chunks are cheap), and an instance's check does not depend on its batch.

    Args:
        free: ``(S, m, n-3, d)`` the returned free points (m).
        starts: ``(S, m, n-3, d)`` where each instance's last pass started (m).
        scenario: ``(S,)`` one scenario per instance.
        invalid: ``(S,)`` bool, instances with invalid input (never a success).
        config: the solver options.
        executor: the solve's `Executor` (a new one if ``None``).

    Returns:
        numpy ``(ctrl, energy, length, max_violation, min_separation, cost_unit)``,
        leading axis ``S``: ``cost_unit`` is the scaled cost's unit (the objective at
        the start, `Scaling`), for the multipliers.
    """
    compiled = _compiled_finish(config.compiled())
    out = map_padded(
        compiled,
        free.shape[0],
        config.group_size,
        free,
        starts,
        scenario,
        invalid,
        executor=executor,
        kernel="finish",
    )
    return list(out)
