"""The assertions of [`jaxbez.testing`][]."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from jaxbez import verify as verifier
from jaxbez.scenarios import Scenario, check_batch
from jaxbez.solver import AugmentedLagrangian, Solution, SolverConfig, solve

__all__ = [
    "Comparison",
    "References",
    "assert_matches_reference",
    "assert_paths_verified",
    "stack_references",
]

_SHOWN = 10  # scenarios listed in a failure message


def assert_paths_verified(scenarios: Scenario, ctrl, *, where=None, **options) -> None:
    """Asserts that the paths pass the independent certified check.

    Args:
        scenarios: batch shape ``(B,)``.
        ctrl: ``(B, m, n+1, d)`` control points (m), e.g. ``solution.ctrl``.
        where: optional ``(B,)`` bool mask of the scenarios to check (e.g.
            ``solution.success``: every claimed success must pass).
        **options: passed to [`jaxbez.verify.verify`][] (``tol``, ``bound_depth``...).

    Raises:
        AssertionError: naming each failing scenario (the first ten) and its violated
            constraints with their margins, e.g. ``scenario 5: separation -0.031
            (paths 58.1 m apart, E_min 60 m)``.
    """
    __tracebackhide__ = True  # pytest shows the caller's line, not this helper
    check_batch(scenarios)
    total = scenarios.batch_shape[0]
    if where is not None:
        where = np.asarray(where)
        if where.dtype != bool or where.shape != (total,):
            raise ValueError(
                f"where must be a ({total},) bool mask of the scenarios to check; got "
                f"{where.dtype} of shape {where.shape}."
            )
    result = verifier.verify(scenarios, ctrl, **options)
    passed = np.asarray(result.passed)
    mask = np.ones_like(passed) if where is None else where
    failing = np.flatnonzero(mask & ~passed)
    if not len(failing):
        return
    lines = [f"{len(failing)} of {int(mask.sum())} paths fail the independent check:"]
    for k in failing[:_SHOWN]:
        lines.append(f"  scenario {k}: " + _violations(result, scenarios, int(k), options))
    if len(failing) > _SHOWN:
        lines.append(f"  ... and {len(failing) - _SHOWN} more: {failing[_SHOWN:].tolist()}")
    raise AssertionError("\n".join(lines))


def _violations(result, scenarios: Scenario, k: int, options: dict) -> str:
    tol = options.get("tol", 0.0)
    parts = []
    if float(result.boundary_error[k]) > options.get("boundary_tol", 1e-6):
        parts.append(f"boundary conditions off by {float(result.boundary_error[k]):.3g}")
    for name in verifier.MARGINS:
        margin = float(getattr(result, name)[k])
        if margin < -tol:
            text = f"{name} {margin:.3g}"
            if name == "separation":
                text += (
                    f" (paths {float(result.min_separation[k]):.4g} m apart, E_min "
                    f"{float(scenarios.min_separation[k]):.4g} m)"
                )
            parts.append(text)
    return ", ".join(parts) or "non-finite paths"


class References(NamedTuple):
    """A reference solver's answers for a batch: every field has leading axis ``B``."""

    free: np.ndarray
    cost: np.ndarray
    success: np.ndarray


def stack_references(results) -> References:
    """A list of [`jaxbez.reference.ReferenceResult`][] (one per scenario) as arrays."""
    results = list(results)
    if not results:
        raise ValueError("no reference results to stack.")
    return References(
        free=np.stack([np.asarray(r.free) for r in results]),
        cost=np.array([float(r.cost) for r in results]),
        success=np.array([bool(r.success) for r in results]),
    )


@dataclasses.dataclass(frozen=True)
class Comparison:
    """What [`assert_matches_reference`][jaxbez.testing.assert_matches_reference] found (also
    returned when it passes).

    Attributes:
        common: scenarios that both solvers solved (verified).
        same: common successes whose objectives agree within ``rtol``.
        other_minimum: common successes with different objectives where polishing the
            worse answer with the other solver does not improve it: two local minima.
        not_a_minimum: common successes where the polish did improve the worse
            answer: one solver stopped short of a minimum (the failures).
        reference_short: the part of ``not_a_minimum`` where the worse answer was
            the reference's (not a failure with ``fail_on="jaxbez"``).
        relative_difference: ``(B,)`` ``(jax - reference) / |reference|`` (NaN
            outside ``common``).
        polished: ``(B,)`` the worse answer's objective after the other solver's
            polish (``inf`` where the polish failed the check, NaN where none ran).
        self_polished: ``(B,)`` where the reference's polish improved jaxbez's
            answer: jaxbez's own polish of it at tight tolerances (the config's
            modelling options, `SolverConfig.tight`'s tolerances and budgets). Not
            below the answer by more than ``rtol``: the answer is a minimum of
            jaxbez's problem, and the reference's polish left its basin (counted in
            ``other_minimum``). NaN where none ran.
    """

    common: np.ndarray
    same: np.ndarray
    other_minimum: np.ndarray
    not_a_minimum: np.ndarray
    reference_short: np.ndarray
    relative_difference: np.ndarray
    polished: np.ndarray
    self_polished: np.ndarray


def _polish_with_jax(scenarios, free, config):
    solution = solve(scenarios, config=dataclasses.replace(config, num_starts=1), x0=free)
    return np.where(np.asarray(solution.success), np.asarray(solution.cost), np.inf)


def _tightened(config: SolverConfig) -> SolverConfig:
    """``config``'s problem (objective, rows, margins) at `SolverConfig.tight`'s
    tolerances and budgets, from one start."""
    tight = SolverConfig.tight()
    method = config.method
    if isinstance(method, AugmentedLagrangian):
        method = dataclasses.replace(
            method, max_outer=max(method.max_outer, tight.method.max_outer)
        )
    return dataclasses.replace(
        config,
        stationarity_tol=min(config.stationarity_tol, tight.stationarity_tol),
        feasibility_tol=min(config.feasibility_tol, tight.feasibility_tol),
        max_steps=max(config.max_steps, tight.max_steps),
        method=method,
        num_starts=1,
    )


def _polish_with_reference(scenarios, free, config, method):
    from jaxbez.reference import solve_reference

    costs = []
    for k in range(len(free)):
        result = solve_reference(scenarios[k], method=method, config=config, x0=free[k])
        costs.append(result.cost if result.success else np.inf)
    return np.array(costs)


def assert_matches_reference(
    scenarios: Scenario,
    solution: Solution,
    reference,
    *,
    rtol: float = 1e-3,
    config: SolverConfig | None = None,
    method: str = "SLSQP",
    fail_on: str = "either",
) -> Comparison:
    """Asserts that ``solution`` and a reference solver agree where both succeed.

    On every common success the objectives agree within ``rtol``, or the two answers
    are different local minima: the worse answer, polished by the solver that found
    the better one (warm-started from it), does not improve by more than ``rtol``. A
    worse answer that the polish does improve is a solver that stopped short of a
    minimum: a failure.

    Args:
        scenarios: batch shape ``(B,)``.
        solution: [`jaxbez.solve`][]'s answer for them.
        reference: the reference's answers: a list of
            [`jaxbez.reference.ReferenceResult`][] or
            [`stack_references`][jaxbez.testing.stack_references].
        rtol: relative tolerance on the objective.
        config: the config of the solve (its objective and constraints; default
            ``SolverConfig()``), used by both polishes.
        method: the reference's method for its polish, one of
            `jaxbez.reference.METHODS` (``"ipopt"`` needs CasADi).
        fail_on: ``"either"`` fails when either solver stopped short of a minimum
            (a comparison of the two); ``"jaxbez"`` only when jaxbez did: a test
            *of jaxbez*, where a reference that stopped short is reported in the
            [`Comparison`][jaxbez.testing.Comparison] (``reference_short``), not failed.

    Returns:
        A [`Comparison`][jaxbez.testing.Comparison].

    Raises:
        AssertionError: naming the scenarios whose worse answer was not a minimum,
            with both objectives and the polished one.
        ValueError: a bad ``rtol`` or ``fail_on``, a reference of another length, or
            a reference success without a finite objective.
        TypeError: a reference that is neither a list of results nor References.
    """
    __tracebackhide__ = True  # pytest shows the caller's line, not this helper
    check_batch(scenarios)
    if not (isinstance(rtol, int | float) and np.isfinite(rtol) and rtol >= 0):
        raise ValueError(f"rtol must be a finite number >= 0; got {rtol!r}.")
    if fail_on not in ("either", "jaxbez"):
        raise ValueError(f"fail_on must be 'either' or 'jaxbez'; got {fail_on!r}.")
    cfg = SolverConfig() if config is None else config
    ref = _as_references(reference)
    if len(ref.cost) != solution.num_scenarios:
        raise ValueError(
            f"{solution.num_scenarios} solutions but {len(ref.cost)} reference results."
        )
    broken = np.flatnonzero(ref.success & ~np.isfinite(ref.cost))
    if len(broken):
        raise ValueError(f"reference successes without a finite cost: scenarios {broken}.")
    ours = np.asarray(solution.cost)
    common = np.asarray(solution.success) & ref.success
    relative = np.where(common, (ours - ref.cost) / np.abs(ref.cost), np.nan)
    differ = common & ~(np.abs(np.nan_to_num(relative)) <= rtol)
    polished = np.full(len(ours), np.nan)
    jax_better = np.flatnonzero(differ & (ours < ref.cost))  # polish the reference's answer
    if len(jax_better):
        polished[jax_better] = _polish_with_jax(scenarios[jax_better], ref.free[jax_better], cfg)
    ref_better = np.flatnonzero(differ & (ours > ref.cost))  # polish jaxbez's answer
    if len(ref_better):
        free = np.asarray(solution.free)[ref_better]
        polished[ref_better] = _polish_with_reference(scenarios[ref_better], free, cfg, method)
    worse = np.maximum(ours, ref.cost)
    improved = differ & (polished < worse * (1 - rtol))  # NaN compares False
    # The reference improved jaxbez's answer: is that answer a minimum of jaxbez's problem
    # all the same? An interior-point polish (IPOPT) first moves off the active rows and
    # can fall into a neighbouring basin; jaxbez's own tight polish stays where it is.
    self_polished = np.full(len(ours), np.nan)
    check = np.flatnonzero(improved & (ours > ref.cost))
    if len(check):
        free = np.asarray(solution.free)[check]
        self_polished[check] = _polish_with_jax(scenarios[check], free, _tightened(cfg))
    a_minimum = self_polished >= ours * (1 - rtol)  # NaN compares False
    not_a_minimum = improved & ~a_minimum
    reference_short = not_a_minimum & (ours < ref.cost)
    comparison = Comparison(
        common,
        common & ~differ,
        differ & ~not_a_minimum,
        not_a_minimum,
        reference_short,
        relative,
        polished,
        self_polished,
    )
    failing = not_a_minimum & ~reference_short if fail_on == "jaxbez" else not_a_minimum
    bad = np.flatnonzero(failing)
    if len(bad):
        raise AssertionError(_mismatch_message(bad, comparison, ours, ref.cost, rtol, method))
    return comparison


def _as_references(reference) -> References:
    if isinstance(reference, References):
        return reference
    if isinstance(reference, dict | str) or not hasattr(reference, "__iter__"):
        raise TypeError(
            "reference must be a list of jaxbez.reference.ReferenceResult (one per "
            f"scenario) or jaxbez.testing.References; got {type(reference).__name__}."
        )
    return stack_references(reference)


def _mismatch_message(bad, comparison: Comparison, ours, theirs, rtol, method) -> str:
    common = int(comparison.common.sum())
    lines = [
        f"{len(bad)} of {common} common successes differ by more than rtol={rtol:g} "
        "and the worse answer is not a local minimum:"
    ]
    for k in bad[:_SHOWN]:
        worse, other = ("jaxbez", method) if ours[k] > theirs[k] else ("the reference", "jaxbez")
        lines.append(
            f"  scenario {k}: jaxbez {ours[k]:.6g}, reference {theirs[k]:.6g} "
            f"(relative {comparison.relative_difference[k]:+.2e}); {worse}'s answer "
            f"polished by {other}: {comparison.polished[k]:.6g}"
            + (
                f" (jaxbez's own tight polish: {comparison.self_polished[k]:.6g})"
                if not np.isnan(comparison.self_polished[k])
                else ""
            )
        )
    if len(bad) > _SHOWN:
        lines.append(f"  ... and {len(bad) - _SHOWN} more: {bad[_SHOWN:].tolist()}")
    return "\n".join(lines)
