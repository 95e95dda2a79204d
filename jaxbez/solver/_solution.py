"""What [`jaxbez.solve`][] returns: the per-scenario [`Solution`][jaxbez.solver.Solution] and
[`Status`][jaxbez.solver.Status]."""

from __future__ import annotations

import dataclasses
import enum
import warnings

import jax
import numpy as np

from jaxbez._checks import check_batch_index
from jaxbez._types import Array
from jaxbez.scenarios import fixed_control_points

__all__ = ["RUNNING", "Solution", "Status", "check_solution_of"]


class Status(enum.IntEnum):
    """Why the optimiser stopped (per scenario and start)."""

    CONVERGED = 0
    """KKT conditions met within the tolerances."""

    MAX_ITERATIONS = 1
    """Step or outer-iteration budget spent."""

    STALLED = 2
    """Penalty at its cap, infeasibility no longer falling (SQP: or no step accepted)."""

    NON_FINITE = 3
    """A NaN/inf appeared; the last finite iterate is returned."""

    INVALID_INPUT = 4
    """Non-finite scenario data or initial guess: not attempted."""

    INFEASIBLE = 5
    """Proven infeasible before the solve (clearance bound): not attempted."""


RUNNING = -1
"""The status code of an instance that has not stopped (never in a
[`Solution`][jaxbez.solver.Solution])."""

# The statuses of a scenario that was never attempted: it has no objective of its own.
_NOT_ATTEMPTED = (int(Status.INVALID_INPUT), int(Status.INFEASIBLE))


@dataclasses.dataclass(frozen=True, eq=False)
class Solution:
    """Per-scenario result of [`jaxbez.solve`][]; every field has leading axis ``B``.

    A JAX pytree (its fields are the leaves) that behaves as a batch, as
    [`Scenario`][jaxbez.scenarios.Scenario] does: ``len(solution)`` is ``B`` and
    ``solution[k]`` is scenario ``k``'s result; ``solution.replace(cost=...)`` is a
    copy with fields changed; `Solution.fields` names the fields.

    Attributes:
        ctrl: ``(B, m, n+1, d)`` control points of the returned paths (m).
        free: ``(B, m, n-3, d)`` their free control points (m).
        cost: ``(B,)`` the objective that was minimised (``energy`` or ``length``);
            NaN where the scenario was not attempted (``INVALID_INPUT``,
            ``INFEASIBLE``), as in [`jaxbez.tables.columns`][].
        energy: ``(B,)`` total ``sum_k integral |P_k'(tau)|^2 dtau`` (m^2/s); NaN
            where not attempted.
        length: ``(B,)`` total arc length (m); NaN where not attempted.
        max_violation: ``(B,)`` largest certified constraint residual ``max(0, g)``
            (dimensionless, no margin; 0 means every constraint holds for every
            ``tau``).
        achieved_separation: ``(B,)`` certified lower bound of the smallest
            path-to-path distance of the returned paths (m; ``inf`` for one vehicle),
            to compare with the scenario's required ``min_separation`` (``E_min``).
            The table's column of the same name. (``min_separation``, its old name,
            still reads it, with a ``DeprecationWarning``.)
        stationarity: ``(B,)`` inf-norm of the Lagrangian's gradient (scaled
            variables) at the last multiplier estimate.
        status: ``(B,)`` [`Status`][jaxbez.solver.Status] codes.
        success: ``(B,)`` bool, the certified re-check passed.
        outer_iterations: ``(B,)`` multiplier updates (0 for the SQP method).
        inner_iterations: ``(B,)`` iterations (the augmented Lagrangian's inner steps,
            or the SQP's steps).
        function_evaluations: ``(B,)`` evaluations of the constraints (with or
            without derivatives), line-search trials included.
        multipliers: ``(B, G)`` the constraint multipliers at the returned point, in
            units of the objective (m^2/s for the energy, m for the length) per unit of
            the dimensionless row ``g``: at a KKT point ``grad f + sum_r
            multipliers[r] grad g_r = 0`` in metres (the scaled cost's multipliers
            times its unit, the objective at the start). Row order: the kinematic
            rows in [`jaxbez.problem.Constraints.flat`][]'s block order
            (``speed_min``, ``speed_max``, ``accel``, each ``m Q`` rows
            vehicle-major; ``airspace``, ``m (n-3)``), then ``P K`` separation rows,
            row ``p K + k`` the distance of pair ``p`` ([`jaxbez.distance.pair_indices`][]
            order) at its tracker ``k`` (see ``trackers``): ``1 - |a(s) - b(t)| /
            E_min``. All zeros where the scenario was not attempted, and for a
            pair that had no rows at the end (``SolverConfig.pair_slots``).
        trackers: ``(B, P, K, 2)`` the final trackers of every vehicle pair: the
            curve parameters ``(s, t)`` of ``K`` tracked local minima of the pair's
            path distance (``s = t`` for temporal separation), those of the
            separation rows of ``multipliers``; spread on ``s = t`` for a pair that
            had no rows.
        start_index: ``(B,)`` the winning start (0: 45-degree, 1: line, 2+: random).
    """

    ctrl: Array
    free: Array
    cost: Array
    energy: Array
    length: Array
    max_violation: Array
    achieved_separation: Array
    stationarity: Array
    status: Array
    success: Array
    outer_iterations: Array
    inner_iterations: Array
    function_evaluations: Array
    multipliers: Array
    trackers: Array
    start_index: Array

    fields = (
        "ctrl",
        "free",
        "cost",
        "energy",
        "length",
        "max_violation",
        "achieved_separation",
        "stationarity",
        "status",
        "success",
        "outer_iterations",
        "inner_iterations",
        "function_evaluations",
        "multipliers",
        "trackers",
        "start_index",
    )

    def __len__(self) -> int:
        """``B``, the scenarios."""
        if not self.status.shape:
            raise TypeError("the Solution of one scenario has no length")
        return int(self.status.shape[0])

    def __getitem__(self, index) -> Solution:
        """The scenarios at ``index`` (an int, a slice, an int array or a bool mask).

        ``solution[k]`` is scenario ``k``'s result (every field at ``k``), as
        ``scenarios[k]`` is its scenario; fields are attributes (``solution.cost``).

        Raises:
            IndexError: an index out of range, or a mask of another length.
        """
        check_batch_index(index, len(self), "Solution")
        return Solution(**{name: getattr(self, name)[index] for name in self.fields})

    @property
    def min_separation(self) -> Array:
        """Deprecated: `achieved_separation` (a scenario's ``min_separation`` is
        its required ``E_min``)."""
        warnings.warn(
            "Solution.min_separation is now Solution.achieved_separation (the scenario's "
            "min_separation is the required E_min); the old name goes in the next release.",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.achieved_separation

    @property
    def num_scenarios(self) -> int:
        """``B`` (as ``len(solution)``)."""
        return len(self)

    def replace(self, **changes) -> Solution:
        """A copy with the given fields changed."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """The fields by name (the arrays themselves)."""
        return {name: getattr(self, name) for name in self.fields}


jax.tree_util.register_dataclass(Solution, data_fields=list(Solution.fields), meta_fields=[])


def check_solution_of(scenarios, solution: Solution) -> None:
    """Checks that ``solution`` is what a solve of ``scenarios`` returned.

    The paths must start and end as the scenarios do: their four fixed control points
    (``P0, P1, P(n-1), Pn``) equal the scenarios' to ``1e-9`` of the largest coordinate.
    A solution of another batch of the same size is the mistake this catches (its
    table rows or derivatives would be silently wrong). Concrete arrays only.

    Args:
        scenarios: a [`Scenario`][jaxbez.scenarios.Scenario] with batch shape ``(B,)``.
        solution: a [`Solution`][jaxbez.Solution] with ``B`` scenarios.

    Raises:
        ValueError: the paths of some scenarios (named, the first ten) start or end
            elsewhere.
    """
    ctrl = np.asarray(solution.ctrl)
    fixed = np.asarray(fixed_control_points(scenarios))  # P0, P1, P(n-1), Pn
    if ctrl.shape[:-2] != fixed.shape[:-2] or ctrl.shape[-1] != fixed.shape[-1]:
        raise ValueError(
            f"the solution's paths have shape {ctrl.shape}; these scenarios' fixed points "
            f"{fixed.shape}: pass the scenarios that were solved."
        )
    ends = ctrl[..., [0, 1, -2, -1], :]
    finite = np.isfinite(fixed)
    scale = max(1.0, float(np.max(np.abs(fixed), initial=0.0, where=finite)))
    differs = np.abs(ends - fixed) > 1e-9 * scale
    other = np.flatnonzero(np.any(differs & finite, axis=tuple(range(1, differs.ndim))))
    if len(other):
        raise ValueError(
            f"the solution's paths do not start and end as these scenarios do (scenarios "
            f"{other[:10].tolist()}): pass the scenarios that were solved."
        )
