"""The IPOPT reference: CasADi with IPOPT and exact Hessians, one scenario at a time.

What a practitioner would use instead of jaxbez (and what fmincon's default
interior-point algorithm resembles): an interior-point method (Waechter & Biegler,
*Math. Program.* 106, 2006) with the exact Hessian of the Lagrangian, on the same
problem as :func:`jaxbez.solve` and :func:`~jaxbez.reference.solve_scipy`: the scaled
energy and the kinematic rows of :mod:`jaxbez.solver.rows` (same mode, margin and
initial guess), and the separation of every vehicle pair.

The problem is a quadratically constrained one. The energy and every kinematic row
are exact quadratics of the scaled free points ``z (N,)`` (``|P'|^2``, ``|P''|^2`` and
``|x - centre|^2`` are quadratic forms): their values, gradients and Hessians at
``z = 0`` (by JAX) define them exactly, and enter one parametric CasADi problem as
parameters, so that IPOPT's problem is built once per shape, not per scenario. The
separation is semi-infinite (every pair of curve points); it is handled by an
*exchange loop* over closest points: each round solves with the rows
``|a(s_k) - b(t_k)|^2 >= ((1 + margin) E_min)^2`` at a finite set of parameter pairs
(start: each pair's closest points at the initial guess), then a fresh local distance
search (:func:`jaxbez.solver.rows.cold_separation`) at the answer adds the closest
points of every pair still closer than allowed, and IPOPT starts again from the
answer; the loop ends when no pair is violated.

Success is decided by the same certified check as every solver here, never by
IPOPT's return status (which is reported in ``message``).
"""

from __future__ import annotations

import functools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbez import distance, problem, scenarios
from jaxbez.distance import tracking
from jaxbez.reference._common import ReferenceResult, result_at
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
    ("warm_start_init_point", "yes"), ("mu_init", 1e-6), ("warm_start_bound_push", 1e-9),
    ("warm_start_mult_bound_push", 1e-9),
)  # fmt: skip

_IPOPT_STATUS = {
    "Solve_Succeeded": Status.CONVERGED,
    "Solved_To_Acceptable_Level": Status.CONVERGED,
    "Maximum_Iterations_Exceeded": Status.MAX_ITERATIONS,
}


def _casadi():
    try:
        import casadi
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError(
            "solve_ipopt needs CasADi (with its bundled IPOPT): pip install 'jaxbez[ipopt]'."
        ) from error
    return casadi


@functools.partial(jax.jit, static_argnums=2)
def exact_quadratics(x0, scenario, config):
    """The scaled cost and the kinematic rows as exact quadratics of ``z``.

    Returns:
        ``(c0 (), g (N,), H (N, N), k0 (R,), K1 (R, N), K2 (R, N, N))``: values,
        gradients and Hessians at ``z = 0``.
    """
    scale = solver_rows.scaling(x0, scenario, config)
    zero = jnp.zeros(x0.size)

    def cost(z):
        return solver_rows.cost(z, scale, scenario, config)

    def kinematic(z):
        return solver_rows.cold_kinematic_rows(z, scale, scenario, config)

    return (
        cost(zero), jax.grad(cost)(zero), jax.hessian(cost)(zero),
        kinematic(zero), jax.jacfwd(kinematic)(zero), jax.hessian(kinematic)(zero),
    )  # fmt: skip


@functools.partial(jax.jit, static_argnums=3)
def _refine(z, x0, scenario, config, params):
    """Every anchor ``params (P, S, 2)`` moved to its local minimum at ``z`` (Newton)."""
    scale = solver_rows.scaling(x0, scenario, config)
    pair_i, pair_j = distance.pair_indices(scenario.num_vehicles)
    ctrl = problem.control_points(scale.free(z), scenario)
    steps = 4 * config.separation_refine
    refine = jax.vmap(lambda a, b, st: tracking.refine_pairs(a, b, st, steps)[0])
    return refine(ctrl[pair_i], ctrl[pair_j], params)


@functools.partial(jax.jit, static_argnums=3)
def _closest(z, x0, scenario, config):
    """``(row (P,), s (P,), t (P,))``: each pair's cold separation row and its closest points."""
    scale = solver_rows.scaling(x0, scenario, config)
    dist, s, t = solver_rows.cold_separation(z, scale, scenario, config)
    return 1.0 - dist / scenario.min_separation + config.constraint_margin, s, t


# The Newton shift of a separation row's parameters is bounded smoothly by this.
MAX_SHIFT = 0.05


def _curve(ca, ctrl, s):
    """A Bezier curve's point and first two derivatives at a symbolic ``s``.

    Args:
        ca: the casadi module. ctrl: ``n+1`` control points (``(d, 1)`` each).
        s: a scalar expression.
    """
    n = len(ctrl) - 1

    def bernstein(points, s):
        k = len(points) - 1
        return sum(math.comb(k, i) * s**i * (1 - s) ** (k - i) * p for i, p in enumerate(points))

    first = [n * (ctrl[i + 1] - ctrl[i]) for i in range(n)]
    second = [(n - 1) * (first[i + 1] - first[i]) for i in range(n - 1)]
    return bernstein(ctrl, s), bernstein(first, s), bernstein(second, s)


def _separation_row(ca, a, b, anchor, bound):
    """One separation row at an anchored pair of parameters that follows the minimum.

    The row is ``(1 + margin)^2 - |a(s1) - b(t1)|^2`` (units of ``E_min^2``) at the
    parameters ``(s1, t1)`` one Newton step on ``|a(s) - b(t)|^2`` from the anchor
    ``(s0, t0)``, the step bounded smoothly by :data:`MAX_SHIFT`: as the curves move
    the row follows the pair's local minimum (to second order in the shift), where
    a row at fixed parameters lags behind it (an exchange loop on fixed points
    converged linearly, by a factor of ~4 per round, measured). The row stays the
    distance between two curve points, so it is never more demanding than the pair's
    true minimum. A parameter at an end of its curve (a boundary minimum) is held
    there.

    Args:
        anchor: ``(s0, t0, s_free, t_free, active)``; an inactive slot is the row
            ``-1``.
    """
    s0, t0, s_free, t_free, active = (anchor[k] for k in range(5))
    pa, da, dda = _curve(ca, a, s0)
    pb, db, ddb = _curve(ca, b, t0)
    diff = pa - pb
    gs, gt = 2 * ca.dot(diff, da), -2 * ca.dot(diff, db)
    hss = 2 * (ca.dot(da, da) + ca.dot(diff, dda))
    htt = 2 * (ca.dot(db, db) - ca.dot(diff, ddb))
    hst = -2 * ca.dot(da, db)
    # The free parameters only: a held one gets the unit curvature and no slope.
    gs, gt, hst = s_free * gs, t_free * gt, s_free * t_free * hst
    hss, htt = s_free * hss + (1 - s_free), t_free * htt + (1 - t_free)
    det = ca.fmax(hss * htt - hst**2, 1e-12 * (hss**2 + htt**2) + 1e-30)
    step_s, step_t = -(htt * gs - hst * gt) / det, -(hss * gt - hst * gs) / det
    shrink = MAX_SHIFT / ca.sqrt(MAX_SHIFT**2 + step_s**2 + step_t**2)
    point_a = _curve(ca, a, s0 + shrink * step_s)[0]
    point_b = _curve(ca, b, t0 + shrink * step_t)[0]
    gap = point_a - point_b
    return active * (bound - ca.dot(gap, gap)) - (1 - active)


def problem_expressions(vehicles: int, degree: int, dim: int, num_rows: int, slots: int):
    """The parametric CasADi problem for these sizes: ``{"x", "p", "f", "g"}`` (SX).

    Variables ``z (m F,)``, vehicle-major (``F = (n-3) d`` per vehicle). Parameters:
    the quadratics of :func:`vehicle_quadratics` (each kinematic row is a quadratic
    of its own vehicle's ``F`` variables), the fixed control points and the origin
    of the free ones (units of ``E_min``), metres per unit of ``z`` over ``E_min``,
    ``(1 + margin)^2`` and every pair's ``slots`` anchors (:func:`_separation_row`).
    Constraints ``g(z) <= 0``: ``R`` kinematic rows per vehicle, then ``slots``
    separation rows per pair.
    """
    ca = _casadi()
    f, r = (degree - 3) * dim, num_rows
    size = vehicles * f
    z = ca.SX.sym("z", size)
    c0, g, hess = ca.SX.sym("c0"), ca.SX.sym("g", size), ca.SX.sym("H", size, size)
    params, rows = [c0, g, ca.vec(hess)], []
    for v in range(vehicles):
        zv = z[v * f : (v + 1) * f]
        k0, k1, k2 = (
            ca.SX.sym(f"k0_{v}", r),
            ca.SX.sym(f"K1_{v}", r, f),
            ca.SX.sym(f"K2_{v}", r, f * f),
        )
        rows.append(k0 + ca.mtimes(k1, zv) + 0.5 * ca.mtimes(k2, ca.vec(ca.mtimes(zv, zv.T))))
        params += [k0, ca.vec(k1), ca.vec(k2)]
    fixed = ca.SX.sym("fixed", dim, 4 * vehicles)  # column 4 v + k: P0, P1, P(n-1), Pn
    origin = ca.SX.sym("origin", dim, (degree - 3) * vehicles)
    length, bound = ca.SX.sym("length"), ca.SX.sym("r2")
    pair_i, pair_j = distance.pair_indices(vehicles)
    anchors = ca.SX.sym("anchors", 5, slots * len(pair_i))
    params += [ca.vec(fixed), ca.vec(origin), length, bound, ca.vec(anchors)]
    ctrl = []
    for v in range(vehicles):
        inner = [
            origin[:, v * (degree - 3) + k] + length * z[v * f + k * dim : v * f + (k + 1) * dim]
            for k in range(degree - 3)
        ]
        ends = [fixed[:, 4 * v + k] for k in range(4)]
        ctrl.append([ends[0], ends[1], *inner, ends[2], ends[3]])
    for p, (i, j) in enumerate(zip(pair_i, pair_j, strict=True)):
        for k in range(slots):
            rows.append(_separation_row(ca, ctrl[i], ctrl[j], anchors[:, p * slots + k], bound))
    cost = c0 + ca.dot(g, z) + 0.5 * ca.dot(z, ca.mtimes(hess, z))
    return {"x": z, "p": ca.vertcat(*params), "f": cost, "g": ca.vertcat(*rows)}


@functools.lru_cache(maxsize=64)
def _nlp(vehicles: int, degree: int, dim: int, num_rows: int, slots: int, options: tuple):
    """IPOPT on :func:`problem_expressions` (built once per sizes and options)."""
    ca = _casadi()
    nlp = problem_expressions(vehicles, degree, dim, num_rows, slots)
    settings = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    settings.update({f"ipopt.{key}": value for key, value in options})
    return ca.nlpsol("jaxbez_reference", "ipopt", nlp, settings)


def vehicle_quadratics(quadratics, scenario: Scenario, config: SolverConfig):
    """:func:`exact_quadratics`' rows regrouped per vehicle, on that vehicle's variables.

    Returns:
        ``(c0, g, H, k0 (m, R), K1 (m, R, F), K2 (m, R, F, F))`` with ``F`` the
        variables of one vehicle, rows vehicle-major.
    """
    c0, g, hess, k0, k1, k2 = (np.asarray(q) for q in quadratics)
    vehicles = scenario.num_vehicles
    order = np.argsort(solver_rows.kinematic_order(vehicles, scenario.degree, config))
    f = g.size // vehicles
    blocks = np.arange(vehicles * f).reshape(vehicles, f)
    rows = order.reshape(vehicles, -1)  # (m, R) block-order indices of each vehicle's rows
    k1v = np.stack([k1[rows[v]][:, blocks[v]] for v in range(vehicles)])
    k2v = np.stack([k2[rows[v]][:, blocks[v]][:, :, blocks[v]] for v in range(vehicles)])
    return c0, g, hess, k0[rows], k1v, k2v


def parameters(quadratics, geometry, anchors: np.ndarray, margin: float) -> np.ndarray:
    """The parameter vector of :func:`problem_expressions` (CasADi's ``vec`` is column-major).

    Args:
        quadratics: :func:`vehicle_quadratics`.
        geometry: ``(fixed (m, 4, d), origin (m, n-3, d), length)`` in units of
            ``E_min``.
        anchors: ``(P, slots, 5)``, see :func:`_separation_row`.
        margin: ``config.constraint_margin``.
    """
    c0, g, hess, k0, k1, k2 = quadratics
    fixed, origin, length = geometry
    flat = [np.atleast_1d(c0), g, hess.ravel("F")]
    for v in range(len(k0)):
        flat += [k0[v], k1[v].ravel("F"), k2[v].reshape(len(k0[v]), -1).ravel("F")]
    flat += [
        fixed.reshape(-1, fixed.shape[-1]).T.ravel("F"),
        origin.reshape(-1, origin.shape[-1]).T.ravel("F"),
        np.array([length, (1.0 + margin) ** 2]),
        anchors.reshape(-1, 5).T.ravel("F"),
    ]  # fmt: skip
    return np.concatenate(flat)


def geometry(x0: np.ndarray, scenario: Scenario, config: SolverConfig):
    """``(fixed (m, 4, d), origin (m, n-3, d), length)``: the curves' data over ``E_min``."""
    scale = solver_rows.scaling(x0, scenario, config)
    e_min = float(scenario.min_separation)
    fixed = np.asarray(scenarios.fixed_control_points(scenario)) / e_min
    return fixed, np.asarray(scale.origin) / e_min, scale.length / e_min


def make_anchor(s: float, t: float) -> np.ndarray:
    """An active anchor at ``(s, t)``; a parameter at an end of its curve is held."""
    end = 1e-9
    return np.array([s, t, end < s < 1 - end, end < t < 1 - end, 1.0], float)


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

    The nearest active anchor within :data:`NEAR` moves there (the minimum it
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
        config: the modelling options shared with :func:`jaxbez.solve` (``mode``,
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
        :class:`~jaxbez.reference.ReferenceResult`. ``status``: ``CONVERGED`` when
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
    sizes = (scenario.num_vehicles, scenario.degree, scenario.dim, quadratics[3].shape[1], slots)
    options = (("max_iter", maxiter), ("tol", tol))
    cold, warm = _nlp(*sizes, options), _nlp(*sizes, options + WARM_START)
    iterations = evaluations = rounds = 0
    status, message, multipliers = Status.STALLED, "", {}
    while rounds < max_exchanges and iterations < maxiter:
        rounds += 1
        solver = warm if multipliers else cold
        answer = solver(
            x0=z, p=parameters(quadratics, shape, anchors, cfg.constraint_margin),
            lbg=-np.inf, ubg=0.0, **multipliers,
        )  # fmt: skip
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
        # Every anchor follows its local minimum; anchors that met are one.
        before = anchors.copy()
        anchors[..., :2] = np.asarray(_refine(z, x0, scenario, cfg, anchors[..., :2]))
        for p in range(pairs):
            _merge(anchors[p])
        row, s, t = map(np.asarray, _closest(z, x0, scenario, cfg))
        for p in range(pairs):
            _exchange(anchors[p], s[p], t[p], violated=row[p] > cfg.feasibility_tol)
        moved = np.any(np.abs(anchors - before) > SAME_POINT)
        violated = np.any(row > cfg.feasibility_tol)
        if not moved:  # the rows were at their minima: the answer is the problem's
            status = Status.STALLED if violated else Status.CONVERGED
            break
        status = Status.STALLED  # the rows moved: converged only after another round
        if rounds == max_exchanges or iterations >= maxiter:
            status = Status.MAX_ITERATIONS if iterations >= maxiter else Status.STALLED
            break
    elapsed = time.perf_counter() - start
    free = x0 + cfg.length_scale * np.where(np.isfinite(z), z, 0.0).reshape(x0.shape)
    return result_at(
        free, scenario, cfg, status=status, iterations=iterations,
        function_evaluations=evaluations, time_s=elapsed,
        solver_status=0 if message == "Solve_Succeeded" else 1,
        message=f"{message} after {rounds} exchange round(s)",
    )  # fmt: skip
