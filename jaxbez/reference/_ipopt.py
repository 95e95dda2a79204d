"""The IPOPT reference: CasADi with IPOPT and exact Hessians, one scenario at a time.

What a practitioner would use instead of jaxbez (and what fmincon's default
interior-point algorithm resembles): an interior-point method (Waechter & Biegler,
*Math. Program.* 106, 2006) with the exact Hessian of the Lagrangian, on the same
problem as [`jaxbez.solve`][] and [`solve_scipy`][jaxbez.reference.solve_scipy]: the scaled
energy and the kinematic rows of `jaxbez.solver.rows` (same mode, margin and
initial guess), and the separation of every vehicle pair
(`jaxbez.reference._ipopt_problem` builds it).

The separation is semi-infinite (every pair of curve points); it is handled by an
*exchange loop*: each round solves with ``slots`` rows per pair, each anchored at a
pair of curve parameters and following that local minimum of the distance (start:
each pair's closest points at the initial guess). After a round every anchor moves to
its local minimum at the answer (Newton), a fresh local distance search
(`jaxbez.solver.rows.cold_separation`) adds the closest points of every pair
still closer than allowed, and IPOPT starts again from its answer and multipliers;
the loop ends when the anchors no longer move.

Success is decided by the same certified check as every solver here, never by
IPOPT's return status (which is reported in ``message``).
"""

from __future__ import annotations

import functools
import time

import jax
import numpy as np

from jaxbez import distance, problem
from jaxbez.reference._common import ReferenceResult, result_at
from jaxbez.reference._ipopt_problem import (
    _casadi,
    exact_quadratics,
    geometry,
    make_anchor,
    parameters,
    problem_expressions,
    vehicle_quadratics,
)
from jaxbez.scenarios import Scenario
from jaxbez.solver import SolverConfig, Status
from jaxbez.solver import rows as solver_rows

__all__ = ["solve_ipopt"]

# Closest points of a pair closer than this (in s and t) to one already in its set
# are the same point: adding it again would not change the problem.
SAME_POINT = 1e-6

# Rounds after the first start from the last answer and its multipliers, with a small
# barrier parameter (IPOPT's warm start), not from the start of the central path.
WARM_START = (
    ("warm_start_init_point", "yes"),
    ("mu_init", 1e-6),
    ("warm_start_bound_push", 1e-9),
    ("warm_start_mult_bound_push", 1e-9),
)

_IPOPT_STATUS = {
    "Solve_Succeeded": Status.CONVERGED,
    "Solved_To_Acceptable_Level": Status.CONVERGED,
    "Maximum_Iterations_Exceeded": Status.MAX_ITERATIONS,
}


@functools.partial(jax.jit, static_argnums=3)
def _refine(z, x0, scenario, config, params):
    """Every anchor ``params (P, S, 2)`` moved to its local minimum at ``z`` (Newton)."""
    scale = solver_rows.scaling(x0, scenario, config)
    pair_i, pair_j = distance.pair_indices(scenario.num_vehicles)
    ctrl = problem.control_points(scale.free(z), scenario)
    steps = 4 * config.separation_refine
    kind, _ = solver_rows.tracker_kind(scenario)
    refine = jax.vmap(lambda a, b, st: kind.refine_trackers(a, b, st, steps))
    return refine(ctrl[pair_i], ctrl[pair_j], params)


@functools.partial(jax.jit, static_argnums=3)
def _closest(z, x0, scenario, config):
    """``(row (P,), s (P,), t (P,))``: each pair's cold separation row and its closest points."""
    scale = solver_rows.scaling(x0, scenario, config)
    dist, s, t = solver_rows.cold_separation(z, scale, scenario, config)
    return 1.0 - dist / scenario.min_separation + config.constraint_margin, s, t


@functools.lru_cache(maxsize=64)
def _nlp(
    vehicles: int, degree: int, dim: int, num_rows: int, slots: int, temporal: bool, options: tuple
):
    """IPOPT on `problem_expressions` (built once per sizes, kind and options)."""
    ca = _casadi()
    nlp = problem_expressions(vehicles, degree, dim, num_rows, slots, temporal)
    settings = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    settings.update({f"ipopt.{key}": value for key, value in options})
    return ca.nlpsol("jaxbez_reference", "ipopt", nlp, settings)


# A new closest point this close (in s or t) to one of its pair's anchors moves that
# anchor (the minimum moved with the curves); farther away it takes a free slot.
NEAR = 0.1


def _merge(anchors: np.ndarray) -> None:
    """Re-derives the held ends of a pair's anchors ``(slots, 5)`` and drops duplicates."""
    for k in range(len(anchors)):
        if anchors[k, 4] > 0:
            anchors[k] = make_anchor(*anchors[k, :2])
            same = np.max(np.abs(anchors[:k, :2] - anchors[k, :2]), axis=1) < SAME_POINT
            if np.any(same & (anchors[:k, 4] > 0)):
                anchors[k] = 0.0


def _exchange(anchors: np.ndarray, s: float, t: float, *, violated: bool) -> None:
    """Moves a pair's anchors ``(slots, 5)`` to its closest points ``(s, t)``, in place.

    The nearest active anchor within `NEAR` moves there (the minimum it
    follows moved); otherwise, if the pair is ``violated``, a new basin takes a free
    slot (or the nearest one when none is free).
    """
    active = anchors[:, 4] > 0
    gap = np.max(np.abs(anchors[:, :2] - [s, t]), axis=1)
    gap = np.where(active, gap, np.inf)
    nearest = int(np.argmin(gap))
    if gap[nearest] <= NEAR or (violated and active.all()):
        anchors[nearest] = make_anchor(s, t)
    elif violated:
        anchors[int(np.argmin(active))] = make_anchor(s, t)


def solve_ipopt(
    scenario: Scenario,
    *,
    config: SolverConfig | None = None,
    x0: np.ndarray | None = None,
    maxiter: int = 3000,
    tol: float = 1e-8,
    max_exchanges: int = 10,
    slots: int = 4,
) -> ReferenceResult:
    """Solves one scenario (batch shape ``()``) with IPOPT (CasADi, exact Hessian).

    Needs CasADi (``pip install 'jaxbez[ipopt]'``), which bundles IPOPT and MUMPS.

    Args:
        scenario: one scenario, e.g. ``scenarios[k]``.
        config: the modelling options shared with [`jaxbez.solve`][] (``mode``,
            margin, depths, ``feasibility_tol`` for the exchange loop); the
            objective must be ``"energy"`` (its rows and cost are then exact
            quadratics). Default ``SolverConfig()``.
        x0: ``(m, n-3, d)`` initial free points (m); default the 45-degree guess.
        maxiter: IPOPT's iteration limit; also the limit of all rounds together
            (checked between rounds).
        tol: IPOPT's convergence tolerance (``tol``).
        max_exchanges: rounds of the exchange loop at most.
        slots: separation rows per vehicle pair (tracked local minima).

    Returns:
        [`ReferenceResult`][jaxbez.reference.ReferenceResult]. ``status``: ``CONVERGED`` when
        IPOPT's last round succeeded and no pair is closer than allowed;
        ``MAX_ITERATIONS`` when the iterations ran out; ``NON_FINITE`` for a
        non-finite answer; else ``STALLED`` (IPOPT failed, e.g. a local
        infeasibility, or the exchange loop found no new point or ran out of
        rounds). ``iterations`` and ``function_evaluations`` are summed over the
        rounds; ``message`` is IPOPT's last ``return_status`` and the round count.

    Raises:
        ImportError: CasADi is not installed.
        ValueError: a batch, or the ``length`` objective.

    Examples:
        >>> import jaxbez
        >>> from jaxbez.reference import solve_ipopt
        >>> result = solve_ipopt(jaxbez.scenarios.generate(0, 1, "paper")[0])
        >>> result.success, result.status == jaxbez.Status.CONVERGED
        (True, True)
    """
    cfg = SolverConfig() if config is None else config
    _check_arguments(scenario, cfg, maxiter, max_exchanges, slots)
    x0 = np.asarray(problem.initial_guess(scenario, "45deg") if x0 is None else x0, np.float64)
    start = time.perf_counter()
    quadratics = vehicle_quadratics(exact_quadratics(x0, scenario, cfg), scenario, cfg)
    shape = geometry(x0, scenario, cfg)
    pairs = len(distance.pair_indices(scenario.num_vehicles)[0])
    anchors = np.zeros((pairs, slots, 5))
    z = np.zeros(x0.size)
    if pairs:
        _, s, t = map(np.asarray, _closest(z, x0, scenario, cfg))
        anchors[:, 0] = [make_anchor(*st) for st in zip(s, t, strict=True)]
    sizes = (
        scenario.num_vehicles,
        scenario.degree,
        scenario.dim,
        quadratics[3].shape[1],
        slots,
        scenario.separation == "temporal",
    )
    options = (("max_iter", maxiter), ("tol", tol))
    cold, warm = _nlp(*sizes, options), _nlp(*sizes, options + WARM_START)
    iterations = evaluations = rounds = 0
    status, message, multipliers = Status.STALLED, "", {}
    while rounds < max_exchanges and iterations < maxiter:
        rounds += 1
        solver = warm if multipliers else cold
        answer = solver(
            x0=z,
            p=parameters(quadratics, shape, anchors, cfg.constraint_margin),
            lbg=-np.inf,
            ubg=0.0,
            **multipliers,
        )
        multipliers = dict(lam_g0=answer["lam_g"], lam_x0=answer["lam_x"])
        stats = solver.stats()
        iterations += int(stats["iter_count"])
        evaluations += int(stats.get("n_call_nlp_f", 0))
        message = str(stats["return_status"])
        z = np.asarray(answer["x"]).reshape(-1)
        if not np.all(np.isfinite(z)):
            status = Status.NON_FINITE
            break
        status = _IPOPT_STATUS.get(message, Status.STALLED)
        if status != Status.CONVERGED or not pairs:
            break
        moved, violated = _exchange_round(z, x0, scenario, cfg, anchors)
        if not moved:  # the rows were at their minima: the answer is the problem's
            status = Status.STALLED if violated else Status.CONVERGED
            break
        status = Status.STALLED  # the rows moved: converged only after another round
        if iterations >= maxiter:
            status = Status.MAX_ITERATIONS
    elapsed = time.perf_counter() - start
    free = x0 + cfg.length_scale * np.where(np.isfinite(z), z, 0.0).reshape(x0.shape)
    return result_at(
        free,
        scenario,
        cfg,
        status=status,
        iterations=iterations,
        function_evaluations=evaluations,
        time_s=elapsed,
        solver_status=0 if message == "Solve_Succeeded" else 1,
        message=f"{message} after {rounds} exchange round(s)",
    )


def _check_arguments(scenario, cfg: SolverConfig, maxiter, max_exchanges, slots) -> None:
    if not isinstance(scenario, Scenario) or scenario.batch_shape != ():
        raise ValueError("scenario must be one Scenario with batch shape (); index a batch.")
    if cfg.objective != "energy":
        raise ValueError(
            "solve_ipopt needs objective='energy' (cost and rows are then exact quadratics); "
            f"got {cfg.objective!r}: use solve_scipy for it."
        )
    if min(maxiter, max_exchanges, slots) < 1:
        raise ValueError(
            f"maxiter, max_exchanges and slots must be >= 1; got {maxiter}, {max_exchanges}, "
            f"{slots}."
        )


def _exchange_round(z, x0, scenario, cfg: SolverConfig, anchors: np.ndarray) -> tuple:
    """One exchange after a converged round, in place on ``anchors (P, slots, 5)``: every
    anchor follows its local minimum, anchors that met become one, and each pair's closest
    point takes a slot. Returns ``(moved, violated)``: an anchor moved; a pair is closer
    than allowed."""
    before = anchors.copy()
    anchors[..., :2] = np.asarray(_refine(z, x0, scenario, cfg, anchors[..., :2]))
    for p in range(anchors.shape[0]):
        _merge(anchors[p])
    row, s, t = map(np.asarray, _closest(z, x0, scenario, cfg))
    for p in range(anchors.shape[0]):
        _exchange(anchors[p], s[p], t[p], violated=row[p] > cfg.feasibility_tol)
    moved = np.any(np.abs(anchors - before) > SAME_POINT)
    return moved, np.any(row > cfg.feasibility_tol)
