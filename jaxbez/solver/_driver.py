"""``jaxbez.solve``: screen, start, run the pool, certify, pick the best start.

The top of the solver package: it validates the input, proves what it can
infeasible ([`jaxbez.feasibility.clearance_bound`][]), builds the initial guesses,
runs every instance (scenario x start) on the lane pool
(`jaxbez.solver._pool.run_pool`), certifies every returned point
(`jaxbez.solver._certification.finish`) and assembles the
`Solution`.
"""

from __future__ import annotations

import functools
import zlib

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import feasibility, problem
from jaxbez._cache import StoredProgram
from jaxbez._chunks import map_padded, take
from jaxbez._threads import Executor
from jaxbez.scenarios import FIELDS, Scenario, check_batch, is_valid
from jaxbez.solver import _certification, _kernel, _pool, _slots, _tracked
from jaxbez.solver._config import SolverConfig
from jaxbez.solver._solution import _NOT_ATTEMPTED, Solution, Status

__all__ = ["initial_guesses", "solve"]

# Grid of the clearance-bound screen (clearance_bound's default is 97; 33 proves
# 99.7 % as many paper scenarios infeasible at a ninth of the cost).
SCREEN_TIMES = 33


def screen(scenarios: Scenario, config: SolverConfig) -> np.ndarray:
    """``(B,)`` bool: proven infeasible by the clearance bound, by a boundary velocity
    steeper than the climb limit (`jaxbez.feasibility.end_climb_margin`), by an end
    point inside a zone (`jaxbez.feasibility.zone_end_margin`) or by a zone that every
    path of bounded acceleration enters (`jaxbez.feasibility.zone_cut_margin`), with
    ``config.screen``."""
    if not config.screen:
        return np.zeros(scenarios.batch_shape, bool)
    steep = feasibility.end_climb_margin(scenarios) < 0.0  # NaN data: False, then invalid
    steep |= feasibility.zone_end_margin(scenarios) < 0.0
    steep |= feasibility.zone_cut_margin(scenarios) < 0.0
    if scenarios.num_vehicles < 2:
        return steep
    bound = feasibility.clearance_bound(scenarios, num_times=SCREEN_TIMES).bound
    return steep | (bound < np.asarray(scenarios.min_separation))


def _run_screened(
    x0: np.ndarray, scenario: Scenario, screened: np.ndarray, config, progress, executor: Executor
):
    """`run_pool` on the instances not ``screened``; the others
    are not attempted.

    A screened instance keeps its initial guess (``z = 0``), gets
    [`Status.INFEASIBLE`][jaxbez.solver.Status.INFEASIBLE], no iterations and an infinite
    stationarity.
    """
    run = np.flatnonzero(~screened)
    state = _kernel.initial_state(config.compiled(), x0[:1], take(scenario, np.arange(1)))
    state = jax.tree.map(lambda x: np.zeros((len(x0), *x.shape[1:]), x.dtype), state)
    lane = state.lane._replace(
        status=np.full(len(x0), int(Status.INFEASIBLE), state.lane.status.dtype),
        stationarity=np.full(len(x0), np.inf),
    )
    state = state._replace(lane=lane)
    starts = np.array(x0)
    if progress is not None:
        progress.update(int(screened.sum()))
    if len(run):
        solved, starts[run] = _pool.run_pool(
            x0[run], take(scenario, run), config, progress, executor
        )
        for full, part in zip(jax.tree.leaves(state), jax.tree.leaves(solved), strict=True):
            full[run] = part
    return state, starts


def scenario_keys(scenarios: Scenario) -> np.ndarray:
    """``(B,)`` uint32: one key of the random starts per scenario, from its data.

    ``crc32`` of the scenario's float64 bytes (the same on every machine), so that a
    scenario's random starts depend on the scenario and the seed only, not on the
    batch it comes in: `initial_guesses` folds it into ``jax.random.key(seed)``.
    """
    fields = [np.asarray(getattr(scenarios, name), np.float64) for name in FIELDS]
    data = np.concatenate([f.reshape(f.shape[0], -1) for f in fields], axis=1)
    return np.array([zlib.crc32(np.ascontiguousarray(row).tobytes()) for row in data], np.uint32)


@functools.lru_cache(maxsize=16)
def _compiled_guesses(num_starts: int, seed: int, spread: float):
    """jit(vmap): one scenario and its key -> ``(K, m, n-3, d)`` initial guesses."""

    def one(scenario, key_data):
        guesses = [problem.initial_guess(scenario, "45deg")]
        if num_starts >= 2:
            guesses.append(problem.initial_guess(scenario, "line"))
        key = jax.random.fold_in(jax.random.key(seed), key_data)
        for k in range(2, num_starts):
            guesses.append(
                problem.initial_guess(
                    scenario, "random", key=jax.random.fold_in(key, k), spread=spread
                )
            )
        return jnp.stack(guesses)

    return StoredProgram("guesses", jax.vmap(one), repr((num_starts, seed, spread)))


def initial_guesses(scenarios: Scenario, config: SolverConfig | None = None) -> np.ndarray:
    """The starts [`jaxbez.solve`][] uses: ``(B, K, m, n-3, d)`` free control points (m).

    Per scenario, the ``K = config.num_starts`` starts in the solver's order: the
    45-degree guess, the straight line, then random offsets (``config.seed``,
    ``config.random_spread``). A scenario's starts depend on the scenario and the config
    only, not on its batch (the random keys come from the scenario's data,
    `scenario_keys`). ``solve(scen, config=config, x0=initial_guesses(scen, config)[:,
    0])`` is the same solve as without ``x0``: a batch can warm-start some scenarios and
    start the others as the solver would.

    Args:
        scenarios: a [`Scenario`][jaxbez.scenarios.Scenario] with batch shape ``(B,)``.
        config: the [`SolverConfig`][jaxbez.solver.SolverConfig] of the solve.

    Returns:
        ``(B, K, m, n-3, d)`` float64 array.

    Raises:
        TypeError: ``scenarios`` is not a Scenario or ``config`` not a SolverConfig.
        ValueError: the batch shape is not ``(B,)``.

    Examples:
        >>> import jaxbez
        >>> scen = jaxbez.scenarios.generate(0, 4, "paper")
        >>> config = jaxbez.SolverConfig(num_starts=3)
        >>> jaxbez.solver.initial_guesses(scen, config).shape
        (4, 3, 3, 2, 3)
    """
    cfg = SolverConfig() if config is None else config
    if not isinstance(cfg, SolverConfig):
        raise TypeError(f"config must be a SolverConfig; got {type(cfg).__name__}.")
    check_batch(scenarios)
    if scenarios.batch_shape[0] == 0:
        m, n, d = scenarios.num_vehicles, scenarios.degree, scenarios.dim
        return np.zeros((0, cfg.num_starts, m, n - 3, d))
    with Executor(name="jaxbez-guesses") as executor:
        return _initial_guesses(scenarios, cfg, executor)


def _initial_guesses(scenarios: Scenario, config: SolverConfig, executor: Executor | None):
    """`initial_guesses` on the solve's threads.

    Computed per scenario in padded chunks of ``group_size`` (one compiled width), so
    that a scenario's guesses do not depend on its batch.
    """
    compiled = _compiled_guesses(config.num_starts, config.seed, config.random_spread)
    host = jax.tree.map(np.asarray, scenarios)
    return np.asarray(
        map_padded(
            compiled,
            scenarios.batch_shape[0],
            config.group_size,
            host,
            scenario_keys(host),
            executor=executor,
            kernel="guesses",
        )
    )


def _refuse_tracers(scenarios: Scenario, x0) -> None:
    """``solve`` is host-driven: a clear error under ``jit``, ``grad`` or ``vmap``."""
    leaves = [*jax.tree.leaves(scenarios), *([] if x0 is None else [x0])]
    if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
        raise TypeError(
            "jaxbez.solve runs a host-driven loop and cannot be traced by jax.jit, jax.grad "
            "or jax.vmap. Solve with concrete scenarios, then differentiate the optimum with "
            "jaxbez.optimal_cost, jaxbez.optimal_free, jaxbez.optimal_ctrl or "
            "jaxbez.sensitivity (docs/differentiation.md)."
        )


def _warm_start(x0, guesses: np.ndarray) -> np.ndarray:
    """The guesses with ``x0 (B, m, n-3, d)`` as every scenario's first start."""
    expected = guesses.shape[:1] + guesses.shape[2:]
    if np.iscomplexobj(x0) or np.shape(x0) != expected:
        kind = "complex values of shape" if np.iscomplexobj(x0) else "shape"
        raise ValueError(
            f"x0 must be real with shape (B, m, n-3, d) = {expected}; got {kind} {np.shape(x0)}."
        )
    guesses = guesses.copy()
    guesses[:, 0] = np.asarray(x0, dtype=np.float64)
    return guesses


def _empty_solution(scenarios: Scenario, config: SolverConfig) -> Solution:
    """The [`Solution`][jaxbez.solver.Solution] of an empty batch: every field with leading axis
    0."""
    m, d, n = scenarios.num_vehicles, scenarios.dim, scenarios.degree
    placeholder = jax.tree.map(lambda x: np.zeros((1, *x.shape[1:]), x.dtype), scenarios)
    lane = _kernel.initial_state(config.compiled(), np.zeros((1, m, n - 3, d)), placeholder).lane

    def empty(*shape, dtype=jnp.float64):
        return jnp.zeros((0, *shape), dtype)

    slots, per_slot = lane.trackers.shape[1:3]
    num_pairs = m * (m - 1) // 2
    kinematic_rows = lane.multipliers.shape[1] - slots * per_slot

    floats = ("cost", "energy", "length", "max_violation", "achieved_separation", "stationarity")
    ints = ("outer_iterations", "inner_iterations", "function_evaluations")
    scalars = {name: empty() for name in floats}
    counts = {name: empty(dtype=lane.steps.dtype) for name in ints}
    return Solution(
        ctrl=empty(m, n + 1, d),
        free=empty(m, n - 3, d),
        **scalars,
        **counts,
        status=empty(dtype=lane.status.dtype),
        success=empty(dtype=bool),
        multipliers=empty(kinematic_rows + num_pairs * per_slot),
        trackers=empty(num_pairs, per_slot, 2, dtype=lane.trackers.dtype),
        start_index=empty(dtype=jnp.int64),
    )


def solve(
    scenarios: Scenario, *, config: SolverConfig | None = None, x0=None, on_progress=None
) -> Solution:
    """Solves a batch of scenarios, each from ``config.num_starts`` initial guesses.

    Args:
        scenarios: a [`Scenario`][jaxbez.scenarios.Scenario] with batch shape ``(B,)``.
        config: a [`SolverConfig`][jaxbez.solver.SolverConfig]; the defaults solve the ``paper``
            preset.
        x0: optional warm start, ``(B, m, n-3, d)`` free control points (m): each
            scenario's first start (instead of the 45-degree guess; the others
            follow as usual). A start with non-finite values is
            ``INVALID_INPUT``. For a finite-difference check, a continuation or a
            polish of another solver's answer.
        on_progress: optional ``callable(runs)``, called (from the solve's threads) with
            the number of runs (scenario x start) that just finished, ``B *
            num_starts`` in all: for a progress display of the caller's own (the
            sweep's bar counts its scenarios with it).

    Returns:
        A [`Solution`][jaxbez.solver.Solution] with leading axis ``B`` (an empty batch gives an
        empty Solution, every field with leading axis 0). No exception is raised because some
        scenarios fail: see ``status`` and ``success``. The ``B * num_starts`` instances run on the
        ``batch_size`` lanes of one compiled, vmapped loop, in groups of ``group_size`` (continuous
        batching: finished lanes take pending instances between segments of ``segment_steps``
        iterations); one compilation per config, for every batch size. An instance's result depends
        on its scenario, its start and the config only, not on the batch.

    Raises:
        TypeError: ``scenarios`` is not a Scenario, or ``solve`` is traced
            (``jit``, ``grad``, ``vmap``: use [`jaxbez.optimal_cost`][] and its
            siblings to differentiate the optimum).
        ValueError: its batch shape is not ``(B,)``, or ``x0``'s shape is wrong.

    Examples:
        >>> import jaxbez
        >>> solution = jaxbez.solve(jaxbez.scenarios.generate(0, 4, "paper"))
        >>> solution.ctrl.shape
        (4, 3, 6, 3)
    """
    cfg = SolverConfig() if config is None else config
    if not isinstance(cfg, SolverConfig):
        raise TypeError(f"config must be a SolverConfig; got {type(cfg).__name__}.")
    if on_progress is not None and not callable(on_progress):
        raise TypeError(f"on_progress must be callable; got {type(on_progress).__name__}.")
    _refuse_tracers(scenarios, x0)
    check_batch(scenarios)
    total, starts = scenarios.batch_shape[0], cfg.num_starts
    if total == 0:
        if x0 is not None:
            _warm_start(x0, np.zeros((0, starts, *np.shape(x0)[1:])))  # checks its shape
        return _empty_solution(scenarios, cfg)
    with Executor(name="jaxbez-solve") as executor:
        guesses = _initial_guesses(scenarios, cfg, executor)  # (B, K, m, n-3, d)
        if x0 is not None:
            guesses = _warm_start(x0, guesses)
        x0 = guesses.reshape(total * starts, *guesses.shape[2:])
        host = jax.tree.map(np.asarray, scenarios)
        instances = jax.tree.map(lambda x: np.repeat(x, starts, axis=0), host)
        # A scenario built without validation is not attempted (INVALID_INPUT), not screened.
        valid = np.asarray(is_valid(scenarios))
        screened = np.repeat(screen(scenarios, cfg) & valid, starts)
        state, x0 = _run(x0, instances, screened, cfg, executor, on_progress)
        invalid = state.lane.status == int(Status.INVALID_INPUT)
        x0 = np.where(invalid[:, None, None, None], 0.0, x0)  # as the solver saw it
        free = x0 + cfg.length_scale * state.lane.z.reshape(x0.shape)
        checked = _certification.finish(free, x0, instances, invalid, cfg, executor)
    return _assemble(scenarios, cfg, state.lane, free, checked)


class _Callback:
    """A progress callable behind the bar's interface (``update``, ``close``)."""

    def __init__(self, fn):
        self.update, self.close = fn, lambda: None


def _run(x0, instances, screened, config: SolverConfig, executor: Executor, on_progress=None):
    """Every instance on the pool (the screened ones not attempted), with the progress
    bar; the kernels compile in the background, in the order they are used."""
    progress = None
    if on_progress is not None:
        progress = _Callback(on_progress)
    elif config.progress:
        from tqdm.auto import tqdm

        progress = tqdm(total=len(x0), desc="jaxbez.solve", unit="run")
    if not screened.all():
        _pool.prepare(x0, instances, config)
    _certification.prepare_finish(x0, instances, config)
    try:
        return _run_screened(x0, instances, screened, config, progress, executor)
    finally:
        if progress is not None:
            progress.close()


def _assemble(scenarios: Scenario, config: SolverConfig, lane, free, checked) -> Solution:
    """The [`Solution`][jaxbez.solver.Solution]: every scenario's best start, the cheapest that
    passed the check, else the least violating."""
    total, starts = scenarios.batch_shape[0], config.num_starts
    ctrl, energy, length, max_violation, min_sep, cost_unit = checked
    cost = energy if config.objective == "energy" else length
    success = (max_violation <= 0.0).reshape(total, starts)
    by_cost = np.where(success, cost.reshape(total, starts), np.inf)
    best = np.where(
        success.any(axis=1),
        np.argmin(by_cost, axis=1),
        np.argmin(max_violation.reshape(total, starts), axis=1),
    )
    index = np.arange(total) * starts + best

    def pick(x):
        return jnp.asarray(x[index])

    # A scenario not attempted has no objective of its own (its paths are the guess).
    attempted = ~np.isin(lane.status[index], _NOT_ATTEMPTED)

    def attempted_only(x):
        return jnp.asarray(np.where(attempted, x[index], np.nan))

    # Multipliers in Constraints.flat's block order (the solver keeps its rows
    # vehicle-major; the separation rows follow as they are), in the true cost's units.
    trackers, multipliers = _slots.every_pair(
        lane.pairs, lane.trackers, lane.multipliers, scenarios.num_vehicles
    )
    num_rows = multipliers.shape[1]
    order = _tracked.solution_order(
        scenarios.num_vehicles,
        scenarios.degree,
        config,
        num_rows,
        scenarios.limits,
        scenarios.num_zones,
    )
    multipliers = multipliers[:, order] * cost_unit[:, None]
    return Solution(
        ctrl=pick(ctrl),
        free=pick(free),
        cost=attempted_only(cost),
        energy=attempted_only(energy),
        length=attempted_only(length),
        max_violation=pick(max_violation),
        achieved_separation=pick(min_sep),
        stationarity=pick(lane.stationarity),
        status=pick(lane.status),
        success=pick(max_violation <= 0.0),
        outer_iterations=pick(lane.outer),
        inner_iterations=pick(lane.steps),
        function_evaluations=pick(lane.evaluations),
        multipliers=pick(multipliers),
        trackers=pick(trackers),
        start_index=jnp.asarray(best),
    )
