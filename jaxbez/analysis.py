"""Why scenarios fail, and statistics for comparing solvers on the same scenarios.

* :func:`clearance_bound` and :func:`kinematic_bound` prove scenarios infeasible by
  construction (the end-of-path geometry against the acceleration bound; the speed
  and acceleration budget of each vehicle alone), with the measured quantity;
* :func:`failure_causes` gives every failure a cause from those proofs and from
  what other solvers and restarts found;
* :func:`wilson_interval`, :func:`agreement`, :func:`objective_differences` and
  :func:`distribution` are the statistics of the paper's experiment.

numpy (and scipy's ``linprog``) on host arrays, except the clearance grid, which is
jit-compiled (the solver screens every batch with it).
"""

from __future__ import annotations

import functools
import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import bezier
from jaxbez._chunks import padded_chunks
from jaxbez.scenarios import Scenario, fixed_control_points

__all__ = [
    "CAUSES",
    "PAPER_FAILURE_RATE",
    "PAPER_ITERATIONS",
    "PAPER_RUNS",
    "Agreement",
    "Clearance",
    "Distribution",
    "agreement",
    "clearance_bound",
    "distribution",
    "failure_causes",
    "kinematic_bound",
    "objective_differences",
    "proven_infeasible",
    "wilson_interval",
]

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


# ------------------------------------------------------- failure causes

CAUSES = (
    "infeasible-clearance",
    "infeasible-kinematics",
    "solver",
    "nearly-infeasible",
    "unexplained",
    "contradiction",
)
"""Failure causes of :func:`failure_causes`, in the order they are tested."""


class Clearance(NamedTuple):
    """:func:`clearance_bound`'s result; every field has the batch shape ``(B,)``.

    Attributes:
        bound: an upper bound (m) on the smallest path-to-path distance that any
            paths meeting the scenario's acceleration bound can have.
        first, second: the vehicle pair that attains it.
        first_end, second_end: which end of each path it comes from (0: start,
            1: end).
    """

    bound: np.ndarray
    first: np.ndarray
    second: np.ndarray
    first_end: np.ndarray
    second_end: np.ndarray


_CLEARANCE_CHUNK = 1024  # scenarios per call of the clearance grid (bounds its memory)


def clearance_bound(scenarios: Scenario, *, num_times: int = 97) -> Clearance:
    """An upper bound on the separation any feasible paths can reach, from the ends.

    Every path starts at ``p0`` with velocity ``v0`` and ends at ``pf`` with ``vf``,
    and its acceleration is at most ``s_max`` for every ``tau``, so by Taylor's
    theorem it stays within ``s_max t^2 / 2`` of its end tangent for a time ``t``
    from either end: ``|P(t) - (p0 + v0 t)| <= s_max t^2 / 2`` and
    ``|P(T - t) - (pf - vf t)| <= s_max t^2 / 2``. For two vehicles ``i, j`` and
    any times ``t, t'`` from an end of each, the distance of those two path
    points, hence the path-to-path distance, is at most::

        |tangent_i(t) - tangent_j(t')| + s_max (t^2 + t'^2) / 2.

    The minimum over a grid of ``(t, t')`` in ``[0, sqrt(2 E_min / s_max)]^2``
    (longer times cannot give a bound below ``E_min``), over the four end
    combinations and every pair, is a valid upper bound (a grid only makes it
    looser). When it is below ``E_min`` **no** paths, Bézier or not, satisfy both
    the acceleration and the separation constraints: the scenario is infeasible by
    construction. This is what happens in the paper preset when the final heading
    is close to the world x axis, along which the formation's +150 m / +300 m
    offsets lie: the trailing vehicle's final point sits on the line the leader
    flies in on.

    Args:
        scenarios: batch shape ``(B,)``, ``m >= 2``.
        num_times: grid points per end time.

    Returns:
        :class:`Clearance`.
    """
    s = _numpy_fields(scenarios)
    if s["start"].shape[1] < 2:
        raise ValueError("clearance_bound needs at least two vehicles.")
    if isinstance(num_times, bool) or not isinstance(num_times, int) or num_times < 2:
        raise ValueError(f"num_times must be an int >= 2; got {num_times!r}.")
    fields = [s[k] for k in ("start", "final", "start_velocity", "final_velocity", "max_accel",
                             "min_separation", "duration")]  # fmt: skip
    # Larger batches in padded chunks of _CLEARANCE_CHUNK scenarios (one compilation):
    # the grid's differences take about 0.3 MB per scenario at the default num_times,
    # 3.4 GB at once for 16384 scenarios.
    total = fields[0].shape[0]
    if total <= _CLEARANCE_CHUNK:
        bound, which = _clearance_grid(*fields, num_times=num_times)
        return Clearance(np.asarray(bound), *np.asarray(which).T)
    bounds, whiches = [], []
    for begin, index in padded_chunks(total, _CLEARANCE_CHUNK):
        bound, which = _clearance_grid(*(f[index] for f in fields), num_times=num_times)
        bounds.append(np.asarray(bound)[: total - begin])
        whiches.append(np.asarray(which)[: total - begin])
    return Clearance(np.concatenate(bounds), *np.concatenate(whiches).T)


@functools.partial(jax.jit, static_argnames="num_times")
def _clearance_grid(start, final, start_velocity, final_velocity, max_accel, min_separation,
                    duration, *, num_times):  # fmt: skip
    """:func:`clearance_bound`'s minimum over the grid, every pair and end: ``(B,)``, ``(B, 4)``."""
    anchors = jnp.stack([start, final], axis=2)  # (B, m, 2, d)
    tangents = jnp.stack([start_velocity, -final_velocity], axis=2)
    horizon = jnp.minimum(jnp.sqrt(2 * min_separation / max_accel), duration)
    times = jnp.linspace(0.0, 1.0, num_times)[None, :] * horizon[:, None]  # (B, K)
    growth = 0.5 * max_accel[:, None, None] * (times[:, :, None] ** 2 + times[:, None, :] ** 2)
    m = anchors.shape[1]
    combos = np.array([(i, j, a, b) for i, j, a, b in itertools.product(range(m), range(m),
                       range(2), range(2)) if j > i])  # fmt: skip
    values = []
    for i, j, end_i, end_j in combos:  # a dozen or so: unrolled, one fused pass each
        point_i = anchors[:, i, end_i, None] + tangents[:, i, end_i, None] * times[..., None]
        point_j = anchors[:, j, end_j, None] + tangents[:, j, end_j, None] * times[..., None]
        gap = jnp.linalg.norm(point_i[:, :, None] - point_j[:, None, :], axis=-1) + growth
        values.append(gap.reshape(gap.shape[0], -1).min(axis=-1))
    values = jnp.stack(values, axis=-1)  # (B, combos)
    best = jnp.argmin(values, axis=-1)  # the first minimum, as in a loop over combos
    return jnp.take_along_axis(values, best[:, None], axis=-1)[:, 0], jnp.asarray(combos)[best]


def kinematic_bound(scenarios: Scenario, *, num_samples: int = 33) -> np.ndarray:
    """A lower bound on the peak acceleration (in units of ``s_max``) of any path.

    For each vehicle alone, a linear programme over its free control points
    minimises ``t`` subject to ``u . a(s_k) <= t s_max``, ``u . v(s_k) <= f_max``
    at ``num_samples`` parameters ``s_k`` and for every direction ``u`` of the
    ``3^d - 1`` axis and diagonal directions (normalised), and ``u . (P_i - c) <=
    R`` for the free points. Each row is implied by the true constraint
    (``u . x <= |x|``), so the programme is a relaxation: its optimum ``t*`` is at
    most the least peak ``|a| / s_max`` of any path that keeps the speed and
    airspace bounds. ``t* > 1`` proves the vehicle cannot meet its acceleration
    bound: the scenario is kinematically infeasible. The minimum speed is left
    out (it is not convex).

    Args:
        scenarios: batch shape ``(B,)``.
        num_samples: parameters ``s_k`` (ends included).

    Returns:
        ``(B,)`` the largest ``t*`` over the vehicles (``inf`` where the speed and
        airspace rows alone are infeasible).
    """
    from scipy.optimize import linprog

    s = _numpy_fields(scenarios)
    degree = int(scenarios.degree)
    fixed = np.asarray(fixed_control_points(scenarios))  # (B, m, 4, d)
    num, m, _, d = fixed.shape
    samples = np.linspace(0.0, 1.0, num_samples)
    basis = np.eye(degree + 1)[:, :, None]  # one unit curve per control point
    w1 = np.asarray(bezier.evaluate(bezier.derivative(basis, 1), samples))[..., 0].T  # (K, n+1)
    w2 = np.asarray(bezier.evaluate(bezier.derivative(basis, 2), samples))[..., 0].T
    fixed_cols, free_cols = [0, 1, degree - 1, degree], list(range(2, degree - 1))
    directions = np.array([u for u in itertools.product((-1.0, 0.0, 1.0), repeat=d) if any(u)])
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)  # (U, d)
    n_free = len(free_cols)
    eye_free = np.eye(n_free)
    result = np.zeros(num)
    for b, k in itertools.product(range(num), range(m)):
        duration = s["duration"][b]
        rows, rhs = [], []
        blocks = ((w2, duration**2, s["max_accel"][b], True),
                  (w1, duration, s["max_speed"][b], False))  # fmt: skip
        for weights, scale, bound, epigraph in blocks:
            known = weights[:, fixed_cols] @ fixed[b, k] / scale  # (K, d)
            # u . (W_free P_free / scale + known) <= bound (t).
            coeff = np.einsum("kf,ud->kufd", weights[:, free_cols] / scale, directions)
            coeff = coeff.reshape(-1, n_free * d)
            last = -bound * np.ones((len(coeff), 1)) if epigraph else np.zeros((len(coeff), 1))
            rows.append(np.hstack([coeff, last]))
            offset = np.einsum("kd,ud->ku", known, directions).reshape(-1)
            rhs.append((0.0 if epigraph else bound) - offset)
        coeff = np.einsum("fg,ud->fugd", eye_free, directions).reshape(-1, n_free * d)
        rows.append(np.hstack([coeff, np.zeros((len(coeff), 1))]))
        centre_proj = np.tile(directions @ s["centre"][b], n_free)
        rhs.append(s["radius"][b] + centre_proj)
        cost = np.zeros(n_free * d + 1)
        cost[-1] = 1.0
        bounds = [(None, None)] * (n_free * d) + [(0.0, None)]
        lp = linprog(cost, A_ub=np.vstack(rows), b_ub=np.concatenate(rhs), bounds=bounds,
                     method="highs")  # fmt: skip
        result[b] = max(result[b], lp.fun if lp.status == 0 else np.inf)
    return result


# Relative slack on the LP optimum before ``kinematic_bound > 1`` counts as a proof
# (HiGHS's default feasibility tolerance is 1e-7).
_LP_SLACK = 1e-6


def proven_infeasible(clearance, min_separation, kinematic) -> np.ndarray:
    """``(B,)`` bool: a proof of infeasibility holds (clearance or kinematics).

    Args:
        clearance: ``(B,)`` :func:`clearance_bound` (m).
        min_separation: ``(B,)`` or scalar ``E_min`` (m).
        kinematic: ``(B,)`` :func:`kinematic_bound`.
    """
    clearance, kinematic = np.asarray(clearance, float), np.asarray(kinematic, float)
    return (clearance < np.asarray(min_separation, float)) | (kinematic > 1.0 + _LP_SLACK)


def failure_causes(
    success,
    *,
    clearance,
    min_separation,
    kinematic,
    found_elsewhere,
    near_band: float = 0.25,
) -> np.ndarray:
    """A cause for every failed scenario of one solver.

    Tested in the order of :data:`CAUSES`; the first that holds is the cause:

    * ``infeasible-clearance``: :func:`clearance_bound` ``< E_min`` (proof);
    * ``infeasible-kinematics``: :func:`kinematic_bound` ``> 1`` (proof);
    * ``solver``: another solver or a restart found verified paths;
    * ``nearly-infeasible``: clearance bound below ``(1 + near_band) E_min``;
    * ``unexplained``: none of these.

    ``contradiction`` marks a scenario that is proven infeasible yet solved by
    someone (a bug in a proof or in the verifier; it should never appear), for
    successes and failures alike.

    Args:
        success: ``(B,)`` bool, this solver's verified successes.
        clearance: ``(B,)`` :func:`clearance_bound` (m).
        min_separation: ``(B,)`` or scalar ``E_min`` (m).
        kinematic: ``(B,)`` :func:`kinematic_bound`.
        found_elsewhere: ``(B,)`` bool, any other solver or restart succeeded
            (verified).
        near_band: relative band above ``E_min`` that counts as nearly infeasible.

    Returns:
        ``(B,)`` strings: ``""`` for successes, else a name in :data:`CAUSES`.
    """
    success = np.asarray(success, bool)
    clearance, kinematic = np.asarray(clearance, float), np.asarray(kinematic, float)
    found = np.asarray(found_elsewhere, bool)
    e_min = np.broadcast_to(np.asarray(min_separation, float), success.shape)
    if not (clearance.shape == kinematic.shape == found.shape == success.shape):
        raise ValueError("success, clearance, kinematic and found_elsewhere must share (B,).")
    proven = [clearance < e_min, kinematic > 1.0 + _LP_SLACK]
    tests = [*proven, found, clearance < (1.0 + near_band) * e_min]
    causes = np.full(success.shape, "unexplained", dtype=object)
    for name, holds in reversed(list(zip(CAUSES[:4], tests, strict=True))):
        causes = np.where(holds, name, causes)
    causes = np.where(success, "", causes)
    contradiction = (proven[0] | proven[1]) & (success | found)
    return np.where(contradiction, "contradiction", causes).astype(str)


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
    return Distribution(float(median), float(q1), float(q3), float(values.min()),
                        float(values.max()), inside)  # fmt: skip


def _numpy_fields(scenarios: Scenario) -> dict[str, np.ndarray]:
    if not isinstance(scenarios, Scenario) or len(scenarios.batch_shape) != 1:
        raise ValueError("scenarios must be a Scenario with batch shape (B,).")
    return {k: np.asarray(v, np.float64) for k, v in scenarios.as_numpy().items()
            if k != "degree"}  # fmt: skip
