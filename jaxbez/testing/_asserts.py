"""The assertions of :mod:`jaxbez.testing`."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from jaxbez import verify as verifier
from jaxbez.scenarios import Scenario, check_batch
from jaxbez.solver import Solution, SolverConfig, solve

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
        **options: passed to :func:`jaxbez.verify.verify` (``tol``, ``bound_depth``...).

    Raises:
        AssertionError: naming each failing scenario (the first ten) and its violated
            constraints with their margins, e.g. ``scenario 5: separation -0.031
            (paths 58.1 m apart, E_min 60 m)``.
    """
    check_batch(scenarios)
    result = verifier.verify(scenarios, ctrl, **options)
    passed = np.asarray(result.passed)
    mask = np.ones_like(passed) if where is None else np.asarray(where, bool)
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
    """A list of :class:`jaxbez.reference.ReferenceResult` (one per scenario) as arrays."""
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
    """What :func:`assert_matches_reference` found (also returned when it passes).

    Attributes:
        common: scenarios that both solvers solved (verified).
        same: common successes whose objectives agree within ``rtol``.
        other_minimum: common successes with different objectives where polishing the
            worse answer with the other solver does not improve it: two local minima.
        not_a_minimum: common successes where the polish did improve the worse
            answer: one solver stopped short of a minimum (the failures).
        relative_difference: ``(B,)`` ``(jax - reference) / |reference|`` (NaN
            outside ``common``).
    """

    common: np.ndarray
    same: np.ndarray
    other_minimum: np.ndarray
    not_a_minimum: np.ndarray
    relative_difference: np.ndarray


def _polish_with_jax(scenarios, free, config):
    solution = solve(scenarios, config=dataclasses.replace(config, num_starts=1), x0=free)
    return np.where(np.asarray(solution.success), np.asarray(solution.cost), np.inf)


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
) -> Comparison:
    """Asserts that ``solution`` and a reference solver agree where both succeed.

    On every common success the objectives agree within ``rtol``, or the two answers
    are different local minima: the worse answer, polished by the solver that found
    the better one (warm-started from it), does not improve by more than ``rtol``. A
    worse answer that the polish does improve is a solver that stopped short of a
    minimum: a failure.

    Args:
        scenarios: batch shape ``(B,)``.
        solution: :func:`jaxbez.solve`'s answer for them.
        reference: the reference's answers: a list of
            :class:`jaxbez.reference.ReferenceResult` or :func:`stack_references`.
        rtol: relative tolerance on the objective.
        config: the config of the solve (its objective and constraints; default
            ``SolverConfig()``), used by both polishes.
        method: the reference's method for its polish, one of
            :data:`jaxbez.reference.METHODS` (``"ipopt"`` needs CasADi).

    Returns:
        A :class:`Comparison`.

    Raises:
        AssertionError: naming the scenarios whose worse answer was not a minimum.
    """
    check_batch(scenarios)
    cfg = SolverConfig() if config is None else config
    ref = reference if isinstance(reference, References) else stack_references(reference)
    if len(ref.cost) != solution.num_scenarios:
        raise ValueError(
            f"{solution.num_scenarios} solutions but {len(ref.cost)} reference results."
        )
    ours = np.asarray(solution.cost)
    common = np.asarray(solution.success) & ref.success
    relative = np.where(common, (ours - ref.cost) / np.abs(ref.cost), np.nan)
    differ = common & ~(np.abs(np.nan_to_num(relative)) <= rtol)
    not_a_minimum = np.zeros_like(common)
    jax_better = np.flatnonzero(differ & (ours < ref.cost))  # polish the reference's answer
    if len(jax_better):
        polished = _polish_with_jax(scenarios[jax_better], ref.free[jax_better], cfg)
        not_a_minimum[jax_better] = polished < ref.cost[jax_better] * (1 - rtol)
    ref_better = np.flatnonzero(differ & (ours > ref.cost))  # polish jaxbez's answer
    if len(ref_better):
        free = np.asarray(solution.free)[ref_better]
        polished = _polish_with_reference(scenarios[ref_better], free, cfg, method)
        not_a_minimum[ref_better] = polished < ours[ref_better] * (1 - rtol)
    comparison = Comparison(
        common, common & ~differ, differ & ~not_a_minimum, not_a_minimum, relative
    )
    bad = np.flatnonzero(not_a_minimum)
    if len(bad):
        lines = [
            f"{len(bad)} of {int(common.sum())} common successes differ by more than "
            f"rtol={rtol:g} and the worse answer is not a local minimum:"
        ]
        for k in bad[:_SHOWN]:
            worse = "jaxbez" if ours[k] > ref.cost[k] else "the reference"
            lines.append(
                f"  scenario {k}: jaxbez {ours[k]:.6g}, reference {ref.cost[k]:.6g} "
                f"(relative {relative[k]:+.2e}); {worse}'s answer improves when "
                "polished by the other solver"
            )
        raise AssertionError("\n".join(lines))
    return comparison
