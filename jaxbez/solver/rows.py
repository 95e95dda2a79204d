"""The problem of one scenario as the solver sees it: scaled variables, cost and rows.

What the solver and the reference solvers ([`jaxbez.reference`][]) share, so that
they solve the same scaled problem. The solver works in scaled variables ``z (N,)``,
``N = m (n-3) d``: the free points are ``scaling.free(z) = origin + length * z``
(kilometres around the instance's start, `Scaling`), and the cost is the
objective divided by its value at the start. Every function here is pure, for one
scenario (no batch axes), and takes ``(z, scaling, scenario, config)``.

The rows are the constraints ``g + margin <= 0`` (``margin`` is
``config.constraint_margin``):

* **kinematic rows**, ``R`` per vehicle: speed minimum, speed maximum, acceleration
  (Bernstein coefficients of ``2**bound_depth`` pieces in ``certified`` mode,
  samples in ``sampled`` mode) and airspace; quadratic in ``z``, since ``|P'|^2`` and
  ``|P''|^2`` are quadratic forms of the control points. `cold_kinematic_rows`
  lists them in [`jaxbez.problem.Constraints.flat`][]'s block order; the solver
  keeps them vehicle-major, and `kinematic_order` maps one order to the other;
* **separation rows**, one per vehicle pair from a fresh local distance search
  (`cold_separation`): ``1 - distance / E_min``, the distance of the paths (spatial
  separation) or of the vehicles at one instant (temporal).

`cold_rows` stacks both: the rows the scipy reference and the repair's check
use. The solver's own in-loop separation rows follow tracked local minima of each
pair's distance instead.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from jaxbez import distance, problem
from jaxbez._types import Array
from jaxbez.distance import temporal, tracking
from jaxbez.scenarios import Scenario
from jaxbez.solver._kinematic import kinematic_order, kinematic_sizes
from jaxbez.solver._scaling import Scaling, scaling

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = [
    "Scaling",
    "cold_kinematic_rows",
    "cold_rows",
    "cold_separation",
    "cost",
    "kinematic_order",
    "kinematic_sizes",
    "pair_curves",
    "scaling",
    "tracker_kind",
]


def cost(z: Array, scaling: Scaling, scenario: Scenario, config: SolverConfig) -> Array:
    """The objective at ``z``, in units of its value at the start: ``()``."""
    return problem.objective(scaling.free(z), scenario, config.objective) / scaling.cost


def pair_curves(
    z: Array, scaling: Scaling, scenario: Scenario, pairs: Array | None = None
) -> tuple[Array, Array]:
    """The control points of the vehicle pairs: ``a, b (P, n+1, d)`` (m).

    Every pair in [`jaxbez.distance.pair_indices`][] order, or the ``(S, 2)``
    vehicles of ``pairs`` (the solver's pair slots, `jaxbez.solver._slots`).
    """
    ctrl = problem.control_points(scaling.free(z), scenario)
    if pairs is not None:
        return ctrl[pairs[:, 0]], ctrl[pairs[:, 1]]
    pair_i, pair_j = distance.pair_indices(scenario.num_vehicles)
    return ctrl[pair_i], ctrl[pair_j]


def cold_kinematic_rows(z, scaling: Scaling, scenario: Scenario, config: SolverConfig) -> Array:
    """``(m R,)``: the kinematic rows in block order, with the margin (quadratic in ``z``)."""
    blocks = problem.constraints(
        scaling.free(z),
        scenario,
        config.mode,
        num_samples=config.num_samples,
        bound_depth=config.bound_depth,
        include_separation=False,
    )
    rows = [blocks.speed_min, blocks.speed_max, blocks.accel, blocks.airspace]
    rows += [blocks.climb, blocks.turn_rate, blocks.load_factor, blocks.zones]  # 0 rows if none
    return jnp.concatenate(rows) + config.constraint_margin


def tracker_kind(scenario: Scenario, config: SolverConfig | None = None):
    """``(module, samples)``: the one-pair tracker functions of ``scenario``'s kind of
    separation (`jaxbez.distance.tracking`, or `jaxbez.distance.temporal` for temporal
    separation; one signature) and, given ``config``, their grid length per search
    (``separation_samples`` per axis of the spatial ``(s, t)`` grid;
    ``separation_samples * separation_starts`` on the temporal 1-D grid)."""
    if scenario.separation == "temporal":
        module, per_search = temporal, lambda c: c.separation_samples * c.separation_starts
    else:
        module, per_search = tracking, lambda c: c.separation_samples
    return module, None if config is None else per_search(config)


def cold_separation(z, scaling: Scaling, scenario: Scenario, config: SolverConfig):
    """``(distance, s, t)``, each ``(P,)``: a fresh local distance search per pair (m).

    `jaxbez.distance.tracking.local_min_pair` (or, for temporal separation,
    `jaxbez.distance.temporal.local_min_pair`, then ``s = t``) with twice the solver's
    samples and refinement steps; differentiable in ``z`` with the parameters held fixed.
    """
    kind, samples = tracker_kind(scenario, config)
    local = functools.partial(
        kind.local_min_pair,
        num_samples=2 * samples,
        num_starts=config.separation_starts,
        refine_steps=2 * config.separation_refine,
    )
    return jax.vmap(local)(*pair_curves(z, scaling, scenario))


def cold_rows(z, scaling: Scaling, scenario: Scenario, config: SolverConfig) -> Array:
    """``(G',)``: kinematic rows in block order, one cold separation row per pair.

    The separation rows come from a fresh
    [`jaxbez.distance.local_min_distance`][] search (`cold_separation`, no
    trackers); with the margin.
    """
    kinematic = cold_kinematic_rows(z, scaling, scenario, config)
    if scenario.num_vehicles < 2:
        return kinematic
    sep, _, _ = cold_separation(z, scaling, scenario, config)
    separation = 1.0 - sep / scenario.min_separation + config.constraint_margin
    return jnp.concatenate([kinematic, separation])
