"""Why scenarios fail, and statistics for comparing solvers on the same scenarios.

* [`failure_causes`][jaxbez.analysis.failure_causes] gives every failure a cause from the proofs of
  [`jaxbez.feasibility`][] ([`clearance_bound`][jaxbez.feasibility.clearance_bound],
  [`kinematic_bound`][jaxbez.feasibility.kinematic_bound]) and from what other solvers and restarts
  found;
* [`wilson_interval`][jaxbez.analysis.wilson_interval], [`agreement`][jaxbez.analysis.agreement],
  [`objective_differences`][jaxbez.analysis.objective_differences] and
  [`distribution`][jaxbez.analysis.distribution] are the statistics of the paper's experiment.

The proofs live in [`jaxbez.feasibility`][] (the solver's screen uses the clearance
bound too); their names here are deprecated aliases. numpy on host arrays.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

from jaxbez import feasibility, problem
from jaxbez.feasibility import KINEMATIC_SLACK

__all__ = [
    "CAUSES",
    "PAPER_FAILURE_RATE",
    "PAPER_ITERATIONS",
    "PAPER_RUNS",
    "Agreement",
    "Distribution",
    "agreement",
    "binding_blocks",
    "distribution",
    "ends_infeasible",
    "failure_causes",
    "objective_differences",
    "wilson_interval",
]

_MOVED = ("Clearance", "clearance_bound", "kinematic_bound", "proven_infeasible")


def __getattr__(name: str):
    """The proofs' former names here: deprecated aliases of [`jaxbez.feasibility`][]'s."""
    if name in _MOVED:
        warnings.warn(
            f"jaxbez.analysis.{name} is deprecated; use jaxbez.feasibility.{name}.",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(feasibility, name)
    raise AttributeError(f"module 'jaxbez.analysis' has no attribute {name!r}")


# The paper's Section V: 252 random runs, 12.4 % of them did not converge, and the
# converged ones took 150-300 iterations.
PAPER_RUNS = 252
PAPER_FAILURE_RATE = 0.124
PAPER_ITERATIONS = (150, 300)


def wilson_interval(successes: int, trials: int, *, confidence: float = 0.95):
    """Wilson score interval of a binomial proportion.

    Args:
        successes: number of successes, ``0 <= successes <= trials``.
        trials: number of trials, ``>= 1``.
        confidence: two-sided level in ``(0, 1)``.

    Returns:
        ``(low, high)``, fractions in ``[0, 1]``.

    Examples:
        >>> low, high = wilson_interval(221, 252)  # the paper's 87.6 %
        >>> round(low, 3), round(high, 3)
        (0.831, 0.912)
    """
    from scipy.stats import norm

    successes, trials = int(successes), int(trials)
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(
            f"need 0 <= successes <= trials and trials >= 1; got {successes}/{trials}."
        )
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence}.")
    z = float(norm.ppf(0.5 + confidence / 2))
    p = successes / trials
    centre = (p + z**2 / (2 * trials)) / (1 + z**2 / trials)
    half = z / (1 + z**2 / trials) * np.sqrt(p * (1 - p) / trials + z**2 / (4 * trials**2))
    # At 0 (or all) successes the end is exactly 0 (1): centre and half agree, which
    # float rounding would leave a few ulps off.
    low = 0.0 if successes == 0 else max(0.0, float(centre - half))
    high = 1.0 if successes == trials else min(1.0, float(centre + half))
    return low, high


class Agreement(NamedTuple):
    """Counts of the agreement matrix of two solvers' successes."""

    both: int
    only_first: int
    only_second: int
    neither: int


def agreement(first, second) -> Agreement:
    """The agreement matrix of two boolean success arrays ``(B,)``."""
    first, second = np.asarray(first, bool), np.asarray(second, bool)
    if first.shape != second.shape or first.ndim != 1:
        raise ValueError(f"need two (B,) arrays; got {first.shape} and {second.shape}.")
    return Agreement(
        int(np.sum(first & second)),
        int(np.sum(first & ~second)),
        int(np.sum(~first & second)),
        int(np.sum(~first & ~second)),
    )


def objective_differences(cost, reference, common) -> np.ndarray:
    """Relative differences ``(cost - reference) / |reference|`` on ``common`` scenarios."""
    cost, reference, common = np.asarray(cost), np.asarray(reference), np.asarray(common, bool)
    return (cost[common] - reference[common]) / np.abs(reference[common])


# ------------------------------------------------------- failure causes

CAUSES = (
    "infeasible-clearance",
    "infeasible-kinematics",
    "infeasible-ends",
    "solver",
    "nearly-infeasible",
    "unexplained",
    "contradiction",
)
"""Failure causes of [`failure_causes`][jaxbez.analysis.failure_causes], in the order they are
tested."""


def failure_causes(
    success,
    *,
    clearance,
    min_separation,
    kinematic,
    found_elsewhere,
    ends=None,
    near_band: float = 0.25,
) -> np.ndarray:
    """A cause for every failed scenario of one solver.

    Tested in the order of [`CAUSES`][jaxbez.analysis.CAUSES]; the first that holds is the cause:

    * ``infeasible-clearance``: [`clearance_bound`][jaxbez.feasibility.clearance_bound] ``< E_min``
      (proof);
    * ``infeasible-kinematics``: [`kinematic_bound`][jaxbez.feasibility.kinematic_bound] ``> 1``
      (proof);
    * ``infeasible-ends``: ``ends``, a start or final point inside a no-fly zone, a
      boundary velocity steeper than the climb limit, or a zone that every path within
      the acceleration bound enters near an end (proof;
      [`ends_infeasible`][jaxbez.analysis.ends_infeasible]);
    * ``solver``: another solver or a restart found verified paths;
    * ``nearly-infeasible``: clearance bound below ``(1 + near_band) E_min``;
    * ``unexplained``: none of these.

    ``contradiction`` marks a scenario that is proven infeasible yet solved by
    someone (a bug in a proof or in the verifier; it should never appear), for
    successes and failures alike.

    Args:
        success: ``(B,)`` bool, this solver's verified successes.
        clearance: ``(B,)`` [`clearance_bound`][jaxbez.feasibility.clearance_bound] (m).
        min_separation: ``(B,)`` or scalar ``E_min`` (m).
        kinematic: ``(B,)`` [`kinematic_bound`][jaxbez.feasibility.kinematic_bound].
        found_elsewhere: ``(B,)`` bool, any other solver or restart succeeded
            (verified).
        ends: ``(B,)`` bool [`ends_infeasible`][jaxbez.analysis.ends_infeasible], or ``None``
            (no scenario proven so).
        near_band: relative band above ``E_min`` that counts as nearly infeasible.

    Returns:
        ``(B,)`` strings: ``""`` for successes, else a name in [`CAUSES`][jaxbez.analysis.CAUSES].
    """
    success = np.asarray(success, bool)
    clearance, kinematic = np.asarray(clearance, float), np.asarray(kinematic, float)
    found = np.asarray(found_elsewhere, bool)
    e_min = np.broadcast_to(np.asarray(min_separation, float), success.shape)
    if not (clearance.shape == kinematic.shape == found.shape == success.shape):
        raise ValueError("success, clearance, kinematic and found_elsewhere must share (B,).")
    ends = np.zeros(success.shape, bool) if ends is None else np.asarray(ends, bool)
    if ends.shape != success.shape:
        raise ValueError(f"ends must have shape {success.shape}; got {ends.shape}.")
    proven = [clearance < e_min, kinematic > 1.0 + KINEMATIC_SLACK, ends]
    tests = [*proven, found, clearance < (1.0 + near_band) * e_min]
    causes = np.full(success.shape, "unexplained", dtype=object)
    for name, holds in reversed(list(zip(CAUSES[:5], tests, strict=True))):
        causes = np.where(holds, name, causes)
    causes = np.where(success, "", causes)
    contradiction = (proven[0] | proven[1] | proven[2]) & (success | found)
    return np.where(contradiction, "contradiction", causes).astype(str)


def binding_blocks(scenarios, solution, *, active: float = 1e-6) -> dict[str, np.ndarray]:
    """Which constraint blocks bind at each returned point: from its multipliers.

    A block binds where a multiplier of its rows exceeds ``active`` times the
    scenario's largest multiplier (`Solution.multipliers` lists the rows in
    [`jaxbez.problem.Constraints.flat`][]'s block order, every separation tracker's row
    last). Read it for the successes: a failed scenario's multipliers describe the
    point where the solver stopped.

    Args:
        scenarios: batch shape ``(B,)``.
        solution: what [`jaxbez.solve`][] returned for them.
        active: the relative threshold.

    Returns:
        ``{block: (B,) bool}`` for every name of [`jaxbez.problem.BLOCKS`][].
    """
    free = np.asarray(solution.free)
    slices = problem.constraints(free[:1], scenarios[:1]).slices()
    multipliers = np.nan_to_num(np.asarray(solution.multipliers, np.float64))
    top = np.max(np.abs(multipliers), axis=-1, initial=0.0)
    out = {}
    for name, where in slices.items():
        if name == "separation":  # one row per tracker, not per pair
            where = slice(where.start, None)
        block = np.max(multipliers[:, where], axis=-1, initial=0.0)
        out[name] = block > active * np.maximum(top, np.finfo(np.float64).tiny)
    return out


def ends_infeasible(scenarios) -> np.ndarray:
    """``(B,)`` bool: proven infeasible by its ends (a start or final point inside a zone,
    [`zone_end_margin`][jaxbez.feasibility.zone_end_margin] ``< 0``; a boundary velocity
    steeper than the climb limit, [`end_climb_margin`][jaxbez.feasibility.end_climb_margin]
    ``< 0``; or a zone that every path leaving and reaching the ends within the
    acceleration bound enters, [`zone_cut_margin`][jaxbez.feasibility.zone_cut_margin]
    ``< 0``); all False for scenarios without zones and limits."""
    return (
        (feasibility.end_climb_margin(scenarios) < 0)
        | (feasibility.zone_end_margin(scenarios) < 0)
        | (feasibility.zone_cut_margin(scenarios) < 0)
    )


class Distribution(NamedTuple):
    """Quartiles of a count and the fraction of runs in a range."""

    median: float
    q1: float
    q3: float
    minimum: float
    maximum: float
    in_range: float


def distribution(values, *, low: float = 150, high: float = 300) -> Distribution:
    """Summary of ``values (k,)``; ``in_range`` is the fraction in ``[low, high]``.

    The default range is the paper's 150-300 iterations of converged runs.
    """
    values = np.asarray(values, float)
    if values.size == 0:
        return Distribution(*([np.nan] * 6))
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    inside = float(np.mean((values >= low) & (values <= high)))
    return Distribution(
        float(median), float(q1), float(q3), float(values.min()), float(values.max()), inside
    )
