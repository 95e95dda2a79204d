"""Free arrival time: each scenario's duration ``T`` chosen with its paths.

The paper fixes the flight time ``T`` (simultaneous arrival). Here ``T`` is a variable
of the problem as well, bounded per scenario by ``[min_duration, max_duration]``, and the
objective is

    J(x, T) = cost(x, T) + w T        (cost: the config's objective, energy by default)

with a time weight ``w`` per scenario (m^2/s^2 for the energy); ``w = inf`` asks for the
shortest duration at which a certified path exists. The joint minimum over ``(x, T)``
is the minimum over ``T`` of the value function ``J*(T) = cost*(T) + w T`` (the optimum
of the fixed-``T`` problem, what [`jaxbez.solve`][] computes), so the duration is found
by a one-dimensional search on ``J*`` -- the time allocation of trajectory planners
(Mellinger and Kumar, ICRA 2011, optimise segment times on the cost's value function):

1. a grid: ``num_grid`` durations spread over the bounds, every scenario at every one
   of them in one batched solve;
2. a refinement, batched over the scenarios still open: golden-section search on
   ``J*`` in the two grid intervals around the best grid point (finite ``w``), or
   bisection between the last uncertified and the first certified grid duration
   (``w = inf``), each probe solved from the solver's own start and warm-started from
   the best path found so far (the better certified answer counts: either can land in
   a worse local minimum), until the bracket is shorter than ``tol`` seconds.

Only certified paths count (``Solution.success``, the solver's certified re-check): an
uncertified probe has ``J = inf``. The search finds the best duration of the grid's
basin, not a global optimum over every basin of ``J*``; where ``J*`` has several local
minima a finer grid is the remedy.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from jaxbez.scenarios import Scenario, check_batch
from jaxbez.solver import Solution, SolverConfig, initial_guesses, solve

__all__ = ["ArrivalSolution", "solve_free_time"]

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # 0.618...


@dataclasses.dataclass(frozen=True)
class ArrivalSolution:
    """What [`solve_free_time`][jaxbez.arrival.solve_free_time] returns, per scenario.

    Attributes:
        scenarios: the input scenarios with each one's chosen ``duration`` (s): the
            problem that ``solution`` solves, so that ``jaxbez.sensitivity(
            result.scenarios, result.solution, config=config)`` differentiates it.
        solution: the [`Solution`][jaxbez.solver.Solution] at the chosen durations (the
            best certified probe of each scenario; where none is certified, the probe
            with the smallest ``max_violation``).
        duration: ``(B,)`` the chosen duration (s).
        objective: ``(B,)`` ``J = cost + w T`` at it (``T`` itself where ``w = inf``);
            ``inf`` where ``found`` is False.
        bracket: ``(B,)`` width of the final bracket (s): the optimal duration lies
            within it of ``duration`` (0 where the answer is a bound of the range).
        found: ``(B,)`` bool: a certified path exists at ``duration``.
        solves: ``(B,)`` how many durations were solved for the scenario.
    """

    scenarios: Scenario
    solution: Solution
    duration: np.ndarray
    objective: np.ndarray
    bracket: np.ndarray
    found: np.ndarray
    solves: np.ndarray

    def __len__(self) -> int:
        return len(self.duration)


def _per_scenario(value, batch: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    try:
        return np.broadcast_to(array, (batch,)).copy()
    except ValueError:
        raise ValueError(
            f"{name} must be a scalar or have shape ({batch},); got {array.shape}."
        ) from None


def _checked_inputs(scenarios, time_weight, min_duration, max_duration, num_grid, tol):
    check_batch(scenarios)
    batch = len(scenarios)
    duration = np.asarray(scenarios.duration, dtype=np.float64)
    weight = _per_scenario(time_weight, batch, "time_weight")
    if np.any(np.isnan(weight)) or np.any(weight < 0):
        raise ValueError(
            "time_weight must be >= 0 (inf: the shortest duration); got "
            f"{weight[np.isnan(weight) | (weight < 0)][:3]}."
        )
    low = _per_scenario(
        0.5 * duration if min_duration is None else min_duration, batch, "min_duration"
    )
    high = _per_scenario(
        2.0 * duration if max_duration is None else max_duration, batch, "max_duration"
    )
    bad = ~(np.isfinite(low) & np.isfinite(high) & (low > 0) & (low <= high))
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            "min_duration and max_duration must be finite with 0 < min_duration <= "
            f"max_duration; scenario {k} has [{low[k]}, {high[k]}]."
        )
    airspace = _longest_in_airspace(scenarios)
    high = np.minimum(high, airspace)
    bad = low > high
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"min_duration {low[k]} s of scenario {k} is longer than {high[k]:.6g} s, the "
            "longest duration at which its fixed control points P1 = P0 + (T/n) v0 and "
            "P(n-1) = Pn - (T/n) vn stay in the airspace."
        )
    if isinstance(num_grid, bool) or not isinstance(num_grid, int | np.integer) or num_grid < 2:
        raise ValueError(f"num_grid must be an int >= 2; got {num_grid!r}.")
    if not (isinstance(tol, int | float) and math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a positive number of seconds; got {tol!r}.")
    return weight, low, high


def _longest_in_airspace(scenarios: Scenario) -> np.ndarray:
    """``(B,)`` the longest ``T`` (s) at which every fixed control point lies in the
    airspace: ``|p + t v - centre| <= radius`` with ``t = T / n`` for ``P1`` (``p``
    the start, ``v`` its velocity) and ``P(n-1)`` (the final point, minus its velocity),
    whose larger root bounds ``t`` (``p`` itself is inside)."""
    centre = np.asarray(scenarios.centre, np.float64)[:, None, :]
    radius = np.asarray(scenarios.radius, np.float64)[:, None]
    longest = np.full(len(scenarios), np.inf)
    for point, velocity in (
        (scenarios.start, scenarios.start_velocity),
        (scenarios.final, -np.asarray(scenarios.final_velocity)),
    ):
        p = np.asarray(point, np.float64) - centre  # (B, m, d)
        v = np.asarray(velocity, np.float64)
        a = np.sum(v * v, axis=-1)
        b = np.sum(p * v, axis=-1)
        c = np.minimum(np.sum(p * p, axis=-1) - radius**2, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(a > 0, (-b + np.sqrt(b * b - a * c)) / a, np.inf)
        longest = np.minimum(longest, t.min(axis=-1) * scenarios.degree)
    return longest * (1 - 1e-9)


class _Best:
    """Each scenario's best probe so far: certified and lowest ``J`` first, then (none
    certified) the smallest violation."""

    def __init__(self, scenarios: Scenario):
        batch = len(scenarios)
        self.scenarios = scenarios
        self.value = np.full(batch, np.inf)
        self.violation = np.full(batch, np.inf)
        self.found = np.zeros(batch, bool)
        self.duration = np.asarray(scenarios.duration, dtype=np.float64).copy()
        self.solution: Solution | None = None
        self.solves = np.zeros(batch, np.int64)

    def add(self, index, duration, values, solution: Solution) -> None:
        """Takes the probes ``(index[k], duration[k])`` with objectives ``values[k]``
        (``inf`` where not certified)."""
        certified = np.isfinite(values)
        violation = np.asarray(solution.max_violation, np.float64)
        violation = np.where(np.isnan(violation), np.inf, violation)
        np.add.at(self.solves, index, 1)
        # Each scenario's best probe of this batch (a scenario may have several).
        order = np.lexsort((np.where(certified, values, violation), ~certified, index))
        starts = np.r_[True, index[order][1:] != index[order][:-1]]
        first = order[starts]
        if self.solution is None:  # the grid: every scenario once at least
            self.solution = jax.tree.map(np.array, solution[first])
            take = first
        else:
            i = index[first]
            better = np.where(
                self.found[i],
                certified[first] & (values[first] < self.value[i]),
                certified[first] | (violation[first] < self.violation[i]),
            )
            take = first[better]
        i = index[take]
        self.value[i] = values[take]
        self.violation[i] = violation[take]
        self.found[i] |= certified[take]
        self.duration[i] = duration[take]
        for name, field in self.solution.as_dict().items():
            field[i] = np.asarray(getattr(solution, name))[take]


class _Bar:
    """The optional progress bar: one step for the grid, then one per refinement step."""

    def __init__(self, show: bool):
        self.bar = None
        if show:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=1, desc="jaxbez.solve_free_time", unit="step")

    def plan(self, open_, width, tol, shortest) -> None:
        """After the grid: the steps that the widest open bracket needs."""
        if self.bar is None:
            return
        with np.errstate(divide="ignore"):
            golden = np.log(tol / width) / np.log(_GOLDEN)
            halvings = np.log2(width / tol)
        needed = np.ceil(np.where(shortest, halvings, golden + 1.0))
        self.bar.total = 1 + int(np.max(needed[open_], initial=0.0))
        self.bar.update(1)

    def step(self, open_) -> None:
        if self.bar is not None:
            self.bar.set_postfix(open=int(open_.sum()))
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.n = self.bar.total
            self.bar.close()


def _probe(scenarios, best: _Best, index, duration, weight, config, warm):
    """Solves scenario ``index[k]`` at ``duration[k]`` (with ``warm``: twice in one
    solve, from the solver's own start and from the best path so far); returns each
    probe's best ``J``."""
    index = np.asarray(index, np.int64)
    duration = np.asarray(duration, np.float64)
    x0 = None
    if warm:  # the cold copies start as the solver would (its own first start)
        cold = initial_guesses(scenarios[index].replace(duration=duration), config)[:, 0]
        x0 = np.concatenate([cold, np.asarray(best.solution.free)[index]])
        index, duration = np.r_[index, index], np.r_[duration, duration]
    solution = solve(scenarios[index].replace(duration=duration), config=config, x0=x0)
    w = weight[index]
    shortest = np.isinf(w)
    cost = np.asarray(solution.cost, np.float64)
    values = np.where(shortest, duration, cost + np.where(shortest, 0.0, w) * duration)
    values = np.where(np.asarray(solution.success, bool) & np.isfinite(values), values, np.inf)
    best.add(index, duration, values, solution)
    if warm:
        half = len(index) // 2
        return np.minimum(values[:half], values[half:])
    return values


def solve_free_time(
    scenarios: Scenario,
    *,
    time_weight,
    min_duration=None,
    max_duration=None,
    config: SolverConfig | None = None,
    num_grid: int = 9,
    tol: float = 1.0,
    progress: bool = False,
) -> ArrivalSolution:
    """Solves each scenario with its duration ``T`` free in ``[min_duration, max_duration]``.

    Minimises ``J = cost + time_weight * T`` over the paths and ``T`` (the module's
    docstring has the method), or finds the shortest ``T`` with a certified path where
    ``time_weight`` is ``inf``. The grid is one batched [`jaxbez.solve`][] of ``B *
    num_grid`` scenarios, each refinement step one solve of the scenarios still open,
    each twice (cold and warm-started), all with one compilation: about ``num_grid + 2
    log(2 (max - min) / ((num_grid - 1) tol)) / log(1.618)`` fixed-duration solves per
    scenario for a finite weight, ``num_grid + 2 log2((max - min) / ((num_grid - 1)
    tol))`` for the shortest duration.

    Args:
        scenarios: a [`Scenario`][jaxbez.scenarios.Scenario] with batch shape ``(B,)``;
            its ``duration`` is only the default centre of the range.
        time_weight: ``w`` (the cost's unit per second: m^2/s^2 for the energy), a
            scalar or ``(B,)``, ``>= 0``; ``inf`` for the shortest duration.
        min_duration: the shortest allowed ``T`` (s), scalar or ``(B,)``; default half
            each scenario's ``duration``.
        max_duration: the longest allowed ``T`` (s), scalar or ``(B,)``; default twice
            each scenario's ``duration``. Cut, where shorter, to the longest ``T`` at
            which the fixed control points ``P1 = P0 + (T/n) v0`` and ``P(n-1) = Pn -
            (T/n) vn`` lie in the airspace (beyond it the scenario is invalid).
        config: the [`SolverConfig`][jaxbez.solver.SolverConfig] of every probe.
        num_grid: durations of the first, grid stage (evenly spaced, bounds included).
        tol: the refinement stops when the bracket is shorter than this (s).
        progress: show a progress bar over the search's steps (the grid, then each
            refinement step, with the number of scenarios still open).

    Returns:
        An [`ArrivalSolution`][jaxbez.arrival.ArrivalSolution]: per scenario the chosen
        duration, the objective there, the bracket's width, whether a certified path
        was found, and the scenarios and `Solution` at the chosen durations.

    Raises:
        TypeError: ``scenarios`` is not a Scenario.
        ValueError: a weight that is negative or NaN, bounds that are not finite with
            ``0 < min <= max``, a ``min_duration`` beyond the airspace's cut of
            ``max_duration``, ``num_grid < 2`` or ``tol <= 0``.

    Examples:
        >>> import jaxbez
        >>> scen = jaxbez.scenarios.generate(0, 2, "paper")
        >>> result = jaxbez.arrival.solve_free_time(scen, time_weight=300.0, num_grid=5, tol=10.0)
        >>> result.duration.shape, result.scenarios.duration.shape
        ((2,), (2,))
    """
    cfg = SolverConfig() if config is None else config
    weight, low, high = _checked_inputs(
        scenarios, time_weight, min_duration, max_duration, num_grid, tol
    )
    batch = len(scenarios)
    best = _Best(scenarios)
    if batch == 0:
        return _result(scenarios, best, solve(scenarios, config=cfg), np.zeros(0))
    # 1. The grid: every scenario at every grid duration, one solve.
    fractions = np.linspace(0.0, 1.0, num_grid)
    grid = low[:, None] + (high - low)[:, None] * fractions  # (B, K)
    index = np.repeat(np.arange(batch), num_grid)
    bar = _Bar(progress)
    values = _probe(scenarios, best, index, grid.ravel(), weight, cfg, warm=False)
    values = values.reshape(batch, num_grid)
    # 2. The brackets: golden section around the best grid point, or bisection below
    # the first certified one.
    shortest = np.isinf(weight)
    found = np.isfinite(values).any(axis=1)
    first = np.argmax(np.isfinite(values), axis=1)
    lowest = np.argmin(values, axis=1)
    centre = np.where(shortest, first, lowest)
    rows = np.arange(batch)
    a = grid[rows, np.maximum(centre - 1, 0)]
    b = grid[rows, np.where(shortest, centre, np.minimum(centre + 1, num_grid - 1))]
    # Nothing to refine: no certified grid point, a fixed duration, or (shortest) the
    # lower bound itself certified.
    open_ = found & (b - a > tol) & ~(shortest & (centre == 0))
    c = b - _GOLDEN * (b - a)
    d = a + _GOLDEN * (b - a)
    fc = np.full(batch, np.inf)
    fd = np.full(batch, np.inf)
    golden = open_ & ~shortest
    bar.plan(open_, b - a, tol, shortest)
    g = np.flatnonzero(golden)
    if len(g):  # the two interior points of each golden bracket
        both = _probe(scenarios, best, np.r_[g, g], np.r_[c[g], d[g]], weight, cfg, warm=True)
        fc[g], fd[g] = both[: len(g)], both[len(g) :]
        bar.step(open_)
    while open_.any():
        g = np.flatnonzero(open_ & ~shortest)
        s = np.flatnonzero(open_ & shortest)
        left = fc[g] <= fd[g]  # the minimum is in [a, d]: drop (d, b]
        new = np.empty(len(g))
        gl, gr = g[left], g[~left]
        b[gl], d[gl], fd[gl] = d[gl], c[gl], fc[gl]
        c[gl] = b[gl] - _GOLDEN * (b[gl] - a[gl])
        new[left] = c[gl]
        a[gr], c[gr], fc[gr] = c[gr], d[gr], fd[gr]
        d[gr] = a[gr] + _GOLDEN * (b[gr] - a[gr])
        new[~left] = d[gr]
        mid = 0.5 * (a[s] + b[s])
        index = np.r_[g, s]
        values = _probe(scenarios, best, index, np.r_[new, mid], weight, cfg, warm=True)
        fc[gl], fd[gr] = values[: len(g)][left], values[: len(g)][~left]
        certified = np.isfinite(values[len(g) :])
        b[s[certified]] = mid[certified]
        a[s[~certified]] = mid[~certified]
        open_ &= b - a > tol
        bar.step(open_)
    bar.close()
    width = np.where(found & ~(shortest & (centre == 0)), b - a, 0.0)
    return _result(scenarios, best, best.solution, width)


def _result(scenarios, best: _Best, solution, bracket) -> ArrivalSolution:
    return ArrivalSolution(
        scenarios=scenarios.replace(duration=best.duration) if len(best.value) else scenarios,
        solution=solution,
        duration=best.duration,
        objective=best.value,
        bracket=np.asarray(bracket, np.float64),
        found=best.found,
        solves=best.solves,
    )
