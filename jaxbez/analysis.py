"""Statistics for comparing solvers on the same scenarios (issue 6, first part).

Pure numpy on per-scenario arrays; the failure-cause analysis of the paper's
experiment builds on these.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Agreement", "agreement", "objective_differences", "wilson_interval"]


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
    return max(0.0, float(centre - half)), min(1.0, float(centre + half))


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
        int(np.sum(first & second)), int(np.sum(first & ~second)),
        int(np.sum(~first & second)), int(np.sum(~first & ~second)),
    )  # fmt: skip


def objective_differences(cost, reference, common) -> np.ndarray:
    """Relative differences ``(cost - reference) / |reference|`` on ``common`` scenarios."""
    cost, reference, common = np.asarray(cost), np.asarray(reference), np.asarray(common, bool)
    return (cost[common] - reference[common]) / np.abs(reference[common])
