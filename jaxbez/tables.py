"""Results as tables: one row per scenario, for pandas, pyarrow and Parquet files.

[`columns`][jaxbez.tables.columns] is the one map from a batch of scenarios and its
[`Solution`][jaxbez.Solution] to named columns; [`to_dataframe`][jaxbez.tables.to_dataframe] and
[`to_arrow`][jaxbez.tables.to_arrow] wrap it, and the sweep engine writes the same columns
(``docs/sweeps.md``). The scenario's required distance is ``min_separation`` (m); the distance the
returned paths achieve is ``achieved_separation``. Scenarios that were not attempted
(``INFEASIBLE``, ``INVALID_INPUT``) have NaN ``cost``, ``energy`` and ``length``, so that means over
rows are means over attempts.
"""

from __future__ import annotations

import numpy as np

from jaxbez.scenarios import Scenario, check_batch
from jaxbez.solver import Solution, Status, check_solution_of

__all__ = ["SCENARIO_COLUMNS", "columns", "to_arrow", "to_dataframe"]

# The scenario's parameters in a table (E_min is ``min_separation``).
SCENARIO_COLUMNS = ("duration", "min_speed", "max_speed", "max_accel", "min_separation", "radius")
_NOT_ATTEMPTED = (int(Status.INFEASIBLE), int(Status.INVALID_INPUT))


def _final_heading(scenarios: Scenario) -> np.ndarray:
    """The first vehicle's final heading in degrees, in ``[0, 360)``."""
    velocity = np.asarray(scenarios.final_velocity)[:, 0]
    return np.mod(np.rad2deg(np.arctan2(velocity[:, 1], velocity[:, 0])), 360.0)


def columns(scenarios: Scenario, solution: Solution) -> dict[str, np.ndarray]:
    """Named ``(B,)`` numpy columns of a solved batch, in table order.

    Args:
        scenarios: the solved [`Scenario`][jaxbez.scenarios.Scenario], batch shape ``(B,)``.
        solution: what [`jaxbez.solve`][] returned for them.

    Returns:
        ``scenario`` (the row's index in the batch), ``num_vehicles``, the scenario
        parameters `SCENARIO_COLUMNS`, the airframe limits the scenarios have
        (``max_climb_angle`` rad, ``max_turn_rate`` rad/s, ``max_load_factor``; NaN: none)
        and, with zones, ``num_zones`` (the zones of each scenario, padding not
        counted), ``final_heading_deg`` (degrees), then
        ``status`` (the [`Status`][jaxbez.Status] name), ``success`` (the certified
        check passed), ``proven_infeasible``, ``cost``, ``energy`` (m^2/s), ``length``
        (m), ``achieved_separation`` (m, a certified lower bound), ``max_violation``,
        ``stationarity``, ``inner_iterations``, ``outer_iterations``,
        ``function_evaluations`` and ``start_index``.

    Raises:
        TypeError: ``solution`` is not a Solution.
        ValueError: ``scenarios`` and ``solution`` have different lengths, or the
            solution's paths do not start and end as these scenarios do (a solution of
            another batch).
    """
    check_batch(scenarios)
    if not isinstance(solution, Solution):
        raise TypeError(f"solution must be a jaxbez Solution; got {type(solution).__name__}.")
    total = scenarios.batch_shape[0]
    if solution.num_scenarios != total:
        raise ValueError(f"{total} scenarios but a solution of {solution.num_scenarios}.")
    check_solution_of(scenarios, solution)
    status = np.asarray(solution.status)
    attempted = ~np.isin(status, _NOT_ATTEMPTED)

    def attempted_only(x):
        return np.where(attempted, np.asarray(x, np.float64), np.nan)

    out = dict(scenario=np.arange(total, dtype=np.int64))
    out["num_vehicles"] = np.full(total, scenarios.num_vehicles, np.int16)
    for name in (*SCENARIO_COLUMNS, *scenarios.limits):
        out[name] = np.asarray(getattr(scenarios, name), np.float64)
    if scenarios.num_zones:
        out["num_zones"] = np.sum(~np.isnan(np.asarray(scenarios.zone_radius)), -1).astype(np.int16)
    out["final_heading_deg"] = _final_heading(scenarios)
    out.update(
        status=np.array([Status(int(s)).name for s in status], dtype=object),
        success=np.asarray(solution.success, bool),
        proven_infeasible=status == int(Status.INFEASIBLE),
        cost=attempted_only(solution.cost),
        energy=attempted_only(solution.energy),
        length=attempted_only(solution.length),
        achieved_separation=np.asarray(solution.achieved_separation, np.float64),
        max_violation=np.asarray(solution.max_violation, np.float64),
        stationarity=np.asarray(solution.stationarity, np.float64),
        inner_iterations=np.asarray(solution.inner_iterations, np.int32),
        outer_iterations=np.asarray(solution.outer_iterations, np.int32),
        function_evaluations=np.asarray(solution.function_evaluations, np.int32),
        start_index=np.asarray(solution.start_index, np.int16),
    )
    return out


def to_dataframe(scenarios: Scenario, solution: Solution):
    """A pandas DataFrame, one row per scenario ([`columns`][jaxbez.tables.columns]).

    Examples:
        >>> import jaxbez
        >>> scen = jaxbez.scenarios.generate(0, 4, "paper")
        >>> frame = jaxbez.to_dataframe(scen, jaxbez.solve(scen))  # doctest: +SKIP
        >>> frame[["status", "success", "min_separation", "achieved_separation"]]  # doctest: +SKIP
    """
    import pandas as pd

    return pd.DataFrame(columns(scenarios, solution))


def to_arrow(scenarios: Scenario, solution: Solution):
    """A ``pyarrow.Table``, one row per scenario ([`columns`][jaxbez.tables.columns]), e.g. for
    Parquet."""
    import pyarrow as pa

    return pa.table(columns(scenarios, solution))
