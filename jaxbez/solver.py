"""Batched augmented-Lagrangian solver: many scenarios, several starts, one compiled solve.

``jaxbez.solve(scenarios, config=SolverConfig())`` (this module's :func:`solve`,
re-exported at the package level; the module is ``solver`` so that the function
does not shadow it) solves the problem of :mod:`jaxbez.problem`
for every scenario of a batch ``(B,)``, with ``num_starts`` initial guesses each, in
one ``jit``-compiled, ``vmap``-ped computation per chunk of ``batch_size`` scenarios.

The algorithm (``docs/solver.md`` has the details and references):

* a safeguarded Powell-Hestenes-Rockafellar augmented Lagrangian for ``g(x) <= 0``
  (ALGENCAN's multiplier and penalty rules, KKT-based stopping);
* the inner minimiser is a damped Gauss-Newton direction on the augmented Lagrangian
  with Armijo backtracking, all trial steps at once in closed form
  (:func:`jaxbez.linesearch.scale_by_parallel_backtracking`, an optax transform that
  takes the step ``optax.scale_by_backtracking_linesearch`` takes) (default), or
  ``optax.lbfgs`` with its zoom line search (``inner="lbfgs"``, measured slower; kept
  for comparison);
* the inner and outer iterations are **one flat loop**: every iteration takes one
  inner step, and an instance whose inner problem is solved (or has had
  ``inner_steps`` steps) updates its multipliers and penalty in the same iteration.
  Under ``vmap`` a loop runs as long as its slowest instance; one flat loop pays
  that maximum once instead of at every nesting level.

Variables are scaled internally (kilometres around the initial guess; the cost by
its initial value); every public quantity is in metres and seconds.

After the loop every result is re-checked with **certified** constraints: Bernstein
bounds of speed and acceleration on every piece, the airspace, and a branch-and-bound
lower bound of every pair's path distance (:func:`jaxbez.distance.min_distance`'s
search). ``success`` is that check, never the optimiser's own view; ``status`` says
why the optimiser stopped.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxbez import analysis, bezier, distance, problem
from jaxbez._chunks import padded_chunks
from jaxbez._types import Array
from jaxbez.linesearch import scale_by_parallel_backtracking
from jaxbez.scenarios import Scenario

__all__ = ["Solution", "SolverConfig", "Status", "certify", "solve"]


class Status(enum.IntEnum):
    """Why the optimiser stopped (per scenario and start)."""

    CONVERGED = 0  # KKT conditions met within the tolerances
    MAX_ITERATIONS = 1  # step or outer-iteration budget spent
    STALLED = 2  # penalty at its cap and infeasibility no longer falling
    NON_FINITE = 3  # a NaN/inf appeared; the last finite iterate is returned
    INVALID_INPUT = 4  # non-finite scenario data or initial guess: not attempted
    INFEASIBLE = 5  # proven infeasible before the solve (clearance bound): not attempted


_RUNNING = -1
# Grid of the clearance-bound screen (analysis.clearance_bound's default is 97; 33
# proves 99.7 % as many paper scenarios infeasible at a ninth of the cost).
_SCREEN_TIMES = 33
# Lanes per call of the repair's cold check (it runs on the few lanes that just
# converged, gathered and padded to this size: one compilation).
_CHECK_CHUNK = 32
# Lanes started per step of the segment's restart loop: a segment starts only its
# fresh lanes (a few dozen of 256 in a pool's steady state), in chunks of this size.
_RESTART_CHUNK = 32
# Levenberg-Marquardt damping of the inner model, in units of the scaled cost's
# curvature (the cost is divided by its initial value, lengths are in km).
_DAMPING_START, _DAMPING_MIN, _DAMPING_MAX = 1e-2, 1e-8, 1e12


@dataclasses.dataclass(frozen=True, kw_only=True)
class SolverConfig:
    """Budgets, tolerances and modelling options of :func:`solve` (keyword-only).

    The defaults solve the ``paper`` preset; ``docs/solver.md`` explains each
    constant.

    Attributes:
        mode: constraints enforced during the solve: ``"certified"`` (default;
            speed and acceleration through Bernstein coefficients, which bound them
            for every ``tau``) or ``"sampled"`` (the paper's). Success is always
            checked certified.
        objective: ``"energy"`` (default) or ``"length"``.
        inner: inner minimiser, ``"gauss-newton"`` (default) or ``"lbfgs"``.
        linesearch: the Gauss-Newton step's Armijo backtracking: ``"parallel"``
            (default; every trial step at once, in closed form,
            :func:`jaxbez.linesearch.scale_by_parallel_backtracking`) or
            ``"sequential"`` (``optax.scale_by_backtracking_linesearch``); both
            choose the same step (up to round-off in the trial values).
        num_starts: initial guesses per scenario: the 45-degree guess, then the line
            guess, then random perturbations of the line.
        random_spread: standard deviation of the random starts' offsets (m).
        seed: seed of the random starts.
        max_steps: inner iterations in all (the flat loop's budget).
        max_outer: multiplier updates at most.
        inner_steps: inner iterations at most between two multiplier updates.
        max_backtracking: line-search steps per inner iteration.
        segment_steps: iterations between two host visits of the lane pool (finished
            lanes take new instances then; see ``batch_size``).
        lbfgs_memory: L-BFGS memory (``inner="lbfgs"``).
        feasibility_tol: KKT tolerance on ``max(g, 0)`` and on complementarity
            ``|min(-g, lambda)|`` (dimensionless; ``g`` includes the margin).
        stationarity_tol: KKT tolerance on the inf-norm of the Lagrangian's gradient
            in the scaled variables.
        constraint_margin: the solver enforces ``g <= -constraint_margin`` so that
            the returned point is strictly feasible (dimensionless).
        penalty_growth: factor on the penalty when the infeasibility measure does
            not fall by ``decrease_ratio``.
        decrease_ratio: required fall of the infeasibility/complementarity measure.
        penalty_max: cap on the penalty.
        multiplier_max: multipliers are clipped to ``[0, multiplier_max]``.
        bound_depth: subdivision depth of the certified Bernstein bounds.
        num_samples: samples per path in ``"sampled"`` mode.
        separation_samples: grid samples per path of the in-loop tracker search
            (the start uses twice as many).
        separation_starts: the start's grid is cut into ``separation_starts**2``
            blocks, each refined once.
        separation_trackers: closest-point candidates tracked per vehicle pair
            from one evaluation to the next (warm starts).
        separation_refine: Newton steps per tracker and iteration.
        separation_search_every: the trackers' grid search (a new basin may take a
            slot) runs every this many iterations of a segment, from its first; in
            the others the trackers are only refined. The search is the largest part
            of an iteration (``docs/solver.md``).
        certify_tol: absolute tolerance (m) of the branch-and-bound distance in the
            final check (the bound stays certified; a looser one only costs margin).
        batch_size: lanes of the compiled solve: at most this many instances
            (scenario x start) run at once; a lane that finishes takes the next
            pending instance every ``segment_steps`` iterations. Bounds memory; one
            compilation per lane count.
        tail_lanes: once no instance is pending and at most this many are running
            (the pool's tail: the slowest instances, on a mostly idle pool), they
            continue on a pool of this many lanes, which costs less per iteration
            (one more compilation, for this lane count). 0, or not fewer than the
            pool's lanes: never.
        length_scale: metres per internal unit of the free variables.
        repair: an instance that stops ``CONVERGED`` while a cold dense distance
            search finds a violated separation (its trackers followed the wrong
            local minima of the distance) starts over once, on its lane, from its
            current point with fresh trackers and zero multipliers, within what is
            left of its budgets (``docs/solver.md`` has the measured effect).
        screen: before solving, prove scenarios infeasible where
            :func:`jaxbez.analysis.clearance_bound` (the end positions, velocities
            and the acceleration bound leave two vehicles closer than ``E_min``
            whatever the paths) shows it; those get :attr:`Status.INFEASIBLE` and
            are not attempted (their returned point is the initial guess, checked
            like any other).
        progress: show a progress bar over finished instances.
    """

    mode: str = "certified"
    objective: str = "energy"
    inner: str = "gauss-newton"
    linesearch: str = "parallel"
    num_starts: int = 1
    random_spread: float = 1000.0
    seed: int = 0
    max_steps: int = 300
    max_outer: int = 40
    inner_steps: int = 20
    max_backtracking: int = 10
    segment_steps: int = 25
    lbfgs_memory: int = 10
    feasibility_tol: float = 1e-6
    stationarity_tol: float = 1e-4
    constraint_margin: float = 1e-4
    penalty_growth: float = 10.0
    decrease_ratio: float = 0.5
    penalty_max: float = 1e8
    multiplier_max: float = 1e8
    bound_depth: int = 2
    num_samples: int = 32
    separation_samples: int = 16
    separation_starts: int = 4
    separation_trackers: int = 3
    separation_refine: int = 2
    separation_search_every: int = 4
    certify_tol: float = 1e-3
    batch_size: int = 256
    tail_lanes: int = 64
    length_scale: float = 1000.0
    repair: bool = True
    screen: bool = True
    progress: bool = False

    def __post_init__(self):
        choices = dict(
            mode=("certified", "sampled"),
            objective=("energy", "length"),
            inner=("gauss-newton", "lbfgs"),
            linesearch=("parallel", "sequential"),
        )
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}; got {getattr(self, name)!r}.")
        counts = dict(
            num_starts=1, max_steps=1, max_outer=1, inner_steps=1, max_backtracking=0,
            segment_steps=1,
            lbfgs_memory=1, bound_depth=0, num_samples=2, separation_samples=2,
            separation_starts=1, separation_trackers=1, separation_refine=0,
            separation_search_every=1, batch_size=1, tail_lanes=0,
        )  # fmt: skip
        for name, least in counts.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"{name} must be an int >= {least}; got {value!r}.")
        if self.separation_starts > 2 * self.separation_samples:
            raise ValueError("separation_starts must be <= 2 * separation_samples.")
        if self.separation_trackers > self.separation_starts**2:
            raise ValueError("separation_trackers must be <= separation_starts**2.")
        positive = ("feasibility_tol", "stationarity_tol", "penalty_max", "multiplier_max",
                    "certify_tol", "length_scale", "random_spread")  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0; got {value!r}.")
        if not self.penalty_growth > 1 or not 0 < self.decrease_ratio < 1:
            raise ValueError("penalty_growth must be > 1 and decrease_ratio in (0, 1).")
        if not (math.isfinite(self.constraint_margin) and 0 <= self.constraint_margin < 1):
            raise ValueError(f"constraint_margin must be in [0, 1); got {self.constraint_margin}.")


class Solution(NamedTuple):
    """Per-scenario result of :func:`solve`; every field has leading axis ``B``.

    Attributes:
        ctrl: ``(B, m, n+1, d)`` control points of the returned paths (m).
        free: ``(B, m, n-3, d)`` their free control points (m).
        cost: ``(B,)`` the objective that was minimised (``energy`` or ``length``).
        energy: ``(B,)`` total ``sum_k integral |P_k'(tau)|^2 dtau`` (m^2/s).
        length: ``(B,)`` total arc length (m).
        max_violation: ``(B,)`` largest certified constraint residual ``max(0, g)``
            (dimensionless, no margin; 0 means every constraint holds for every
            ``tau``).
        min_separation: ``(B,)`` certified lower bound of the smallest path-to-path
            distance (m; ``inf`` for one vehicle).
        stationarity: ``(B,)`` inf-norm of the Lagrangian's gradient (scaled
            variables) at the last multiplier estimate.
        status: ``(B,)`` :class:`Status` codes.
        success: ``(B,)`` bool, the certified re-check passed.
        outer_iterations: ``(B,)`` multiplier updates.
        inner_iterations: ``(B,)`` inner (Gauss-Newton or L-BFGS) iterations.
        function_evaluations: ``(B,)`` evaluations of the constraints (with or
            without derivatives), line-search trials included.
        multipliers: ``(B, G)`` constraint multipliers, rows in the order of
            :meth:`jaxbez.problem.Constraints.flat` (the separation block holds the
            in-loop distance's rows).
        start_index: ``(B,)`` the winning start (0: 45-degree, 1: line, 2+: random).
    """

    ctrl: Array
    free: Array
    cost: Array
    energy: Array
    length: Array
    max_violation: Array
    min_separation: Array
    stationarity: Array
    status: Array
    success: Array
    outer_iterations: Array
    inner_iterations: Array
    function_evaluations: Array
    multipliers: Array
    start_index: Array


# ------------------------------------------------------------ one instance


class Linearization(NamedTuple):
    """The solver's rows at a point and their Jacobian, kept in the problem's blocks.

    Every kinematic row (speed, acceleration, airspace) depends on one vehicle's
    free points only, so its Jacobian is stored per vehicle, ``(m, R, L)`` with
    ``L = (n-3) d`` local variables, instead of a dense ``(m R, N)`` matrix that
    is mostly zeros; the separation rows (few) are dense.

    Attributes:
        values: ``(G,)`` rows ``g + margin``: the ``m R`` kinematic rows
            vehicle-major (row ``v R + r``), then the ``P K`` separation rows.
        kinematic: ``(m, R, L)`` derivatives of vehicle ``v``'s rows with respect
            to its own scaled variables ``z[v L:(v+1) L]``.
        separation: ``(P K, N)`` derivatives of the separation rows.
    """

    values: Array
    kinematic: Array
    separation: Array

    def transpose_times(self, weights: Array) -> Array:
        """``J^T weights``: ``(G,)`` -> ``(N,)``."""
        m, rows, _ = self.kinematic.shape
        kin = jnp.einsum("vrl,vr->vl", self.kinematic, weights[: m * rows].reshape(m, rows))
        return kin.reshape(-1) + self.separation.T @ weights[m * rows :]

    def gram(self, weights: Array) -> Array:
        """``J^T diag(weights) J``: ``(G,)`` -> ``(N, N)``, block-diagonal plus separation."""
        m, rows, local = self.kinematic.shape
        w = weights[: m * rows].reshape(m, rows)
        blocks = jnp.einsum("vrl,vr,vrk->vlk", self.kinematic, w, self.kinematic)
        eye = jnp.eye(m, dtype=blocks.dtype)
        kin = (eye[:, None, :, None] * blocks[:, :, None, :]).reshape(m * local, m * local)
        sep = self.separation
        return kin + sep.T @ (weights[m * rows :, None] * sep)

    def dense(self) -> Array:
        """The whole ``(G, N)`` Jacobian (tests and diagnostics)."""
        m, rows, _ = self.kinematic.shape
        eye = jnp.eye(m, dtype=self.kinematic.dtype)
        kin = (eye[:, None, :, None] * self.kinematic[:, :, None, :]).reshape(m * rows, -1)
        return jnp.concatenate([kin, self.separation])


class ScaledProblem(NamedTuple):
    """The problem of one scenario in the solver's scaled variables ``z (N,)``.

    ``free(z) = x0 + length_scale * z`` are the free points (m); ``cost(z)`` is the
    objective divided by its value at ``x0``; ``residuals(z)`` are the constraint
    rows ``g + margin`` in :meth:`jaxbez.problem.Constraints.flat`'s order, with
    one separation row per vehicle pair, a cold
    :func:`jaxbez.distance.local_min_distance` (what the scipy baseline uses).

    The solver's rows are ``tracked_residuals(z, trackers) (G,)``: the same
    kinematic rows, vehicle-major (``kinematic_order`` maps them to ``residuals``'
    block order), and ``K`` separation rows per pair, the distances at the
    parameters ``trackers (P, K, 2)`` of tracked local minima;
    ``tracked_jacobian(z, trackers)`` returns them with their Jacobian as a
    :class:`Linearization`, in closed form (the squared speed and acceleration are
    quadratic forms of the control points, :func:`jaxbez.bezier.squared_derivative_forms`;
    a distance between two fixed curve points is linear in them up to the norm);
    ``initial_trackers(z)`` finds the trackers and ``update_trackers(z, trackers,
    search)`` moves them with the curves (between iterations, not differentiated;
    with ``search`` false, Newton refinement only, without the grid search).
    """

    cost: object
    residuals: object
    tracked_residuals: object
    tracked_residuals_along: object
    tracked_jacobian: object
    initial_trackers: object
    update_trackers: object
    free: object
    size: int
    kinematic_order: np.ndarray


def _kinematic_forms(n: int, cfg: SolverConfig) -> tuple[np.ndarray, np.ndarray]:
    """The speed and acceleration forms of ``cfg.mode`` (``s`` derivatives)."""
    if cfg.mode == "certified":
        kwargs = dict(depth=cfg.bound_depth)
    else:
        kwargs = dict(depth=None, num_samples=cfg.num_samples)
    speed = bezier.squared_derivative_forms(n, 1, **kwargs)
    accel = bezier.squared_derivative_forms(n, 2, **kwargs)
    return speed, accel


def _kinematic_sizes(n: int, cfg: SolverConfig) -> list[int]:
    """Rows per vehicle of the blocks speed_min, speed_max, accel and airspace."""
    speed, accel = _kinematic_forms(n, cfg)
    return [len(speed), len(speed), len(accel), n - 3]


# Below this fraction of E_min two curve points count as touching (the distance's
# gradient is then undefined; see _separating_normal). Far above round-off (1e-13 m
# at kilometre coordinates), far below any distance that matters.
_TOUCHING = 1e-6


def _separating_normal(tangent_a: Array, tangent_b: Array) -> Array:
    """Unit vectors ``(..., d)`` normal to both tangents (to ``tangent_a`` in 2-D).

    The direction in which two paths that cross at a point can be pushed apart;
    for parallel tangents (or in 2-D) a normal of ``tangent_a``, for a zero
    tangent the first axis.
    """
    norm_a2 = jnp.sum(tangent_a**2, -1, keepdims=True)
    if tangent_a.shape[-1] == 3:
        candidates = [  # (vector, its squared norm for unit-angle tangents)
            (jnp.cross(tangent_a, tangent_b), norm_a2 * jnp.sum(tangent_b**2, -1, keepdims=True)),
            (jnp.cross(tangent_a, jnp.array([0.0, 0.0, 1.0])), norm_a2),
            (jnp.cross(tangent_a, jnp.array([1.0, 0.0, 0.0])), norm_a2),
        ]
    else:
        candidates = [(jnp.stack([-tangent_a[..., 1], tangent_a[..., 0]], -1), norm_a2)]
    out = jnp.zeros_like(tangent_a).at[..., 0].set(1.0)
    for vector, scale in candidates[::-1]:  # the first usable candidate wins
        norm2 = jnp.sum(vector**2, -1, keepdims=True)
        usable = norm2 > 1e-12 * scale
        out = jnp.where(usable, vector / jnp.sqrt(jnp.where(usable, norm2, 1.0)), out)
    return out


def scaled_problem(x0: Array, scenario: Scenario, config: SolverConfig) -> ScaledProblem:
    """Builds :class:`ScaledProblem` for one scenario (no batch axes).

    Args:
        x0: ``(m, n-3, d)`` initial free points (m).
        scenario: one scenario (batch shape ``()``).
        config: the modelling options (``mode``, ``objective``, depths, margin).
    """
    cfg = config
    scale = cfg.length_scale
    shape = x0.shape
    num_vehicles, num_free, dim = shape
    n = scenario.degree
    pair_i, pair_j = distance.pair_indices(scenario.num_vehicles)

    def free(z):
        return x0 + scale * z.reshape(shape)

    cost0 = problem.objective(x0, scenario, cfg.objective)
    cost_scale = jnp.where(jnp.isfinite(cost0) & (cost0 > 0), cost0, 1.0)

    def cost(z):
        return problem.objective(free(z), scenario, cfg.objective) / cost_scale

    def kinematic_rows(x):
        blocks = problem.constraints(
            x, scenario, cfg.mode, num_samples=cfg.num_samples, bound_depth=cfg.bound_depth,
            include_separation=False,
        )  # fmt: skip
        return [blocks.speed_min, blocks.speed_max, blocks.accel, blocks.airspace]

    def pairs(z):
        ctrl = problem.control_points(free(z), scenario)
        return ctrl[pair_i], ctrl[pair_j]

    def residuals(z):
        rows = kinematic_rows(free(z))
        if len(pair_i):
            local = functools.partial(
                distance._local_min_distance, num_samples=2 * cfg.separation_samples,
                num_starts=cfg.separation_starts, refine_steps=2 * cfg.separation_refine,
            )  # fmt: skip
            sep, _, _ = jax.vmap(local)(*pairs(z))
            rows.append(1.0 - sep / scenario.min_separation)
        return jnp.concatenate(rows) + cfg.constraint_margin

    def initial_trackers(z):
        if not len(pair_i):
            return jnp.zeros((0, cfg.separation_trackers, 2))
        start = functools.partial(
            distance._initial_trackers, num_samples=2 * cfg.separation_samples,
            num_starts=cfg.separation_starts, num_trackers=cfg.separation_trackers,
        )  # fmt: skip
        return jax.vmap(start)(*pairs(z))

    def update_trackers(z, trackers, search=True):
        if not len(pair_i):
            return trackers
        update = functools.partial(
            distance._update_trackers, num_samples=cfg.separation_samples,
            refine_steps=cfg.separation_refine,
        )  # fmt: skip
        refine = functools.partial(distance._refine_trackers, refine_steps=cfg.separation_refine)
        a, b = pairs(z)
        return jax.lax.cond(
            search,
            lambda: jax.vmap(update)(a, b, trackers),
            lambda: jax.vmap(refine)(a, b, trackers),
        )

    # Kinematic rows in closed form: |P'|^2 and |P''|^2 (s derivatives) are quadratic
    # forms of the control points; rows = weight * form + offset, per vehicle
    # [speed_min, speed_max, accel, airspace] (problem.constraints' rows).
    speed_forms, accel_forms = _kinematic_forms(n, cfg)
    duration2 = scenario.duration**2
    speed_weight = 1.0 / duration2
    min_weight = -speed_weight / scenario.min_speed**2
    max_weight = speed_weight / scenario.max_speed**2
    accel_weight = 1.0 / (duration2**2 * scenario.max_accel**2)
    radius2 = scenario.radius**2
    sizes = _kinematic_sizes(n, cfg)
    num_rows = sum(sizes)  # per vehicle
    # rows = linear(Gram matrix of the control points, |offset|^2) + constant, per
    # vehicle; the constants are per row of [speed_min, speed_max, accel, airspace].
    constant = np.concatenate(
        [np.full(size, value) for size, value in zip(sizes, [1.0, -1.0, -1.0, -1.0], strict=True)]
    ) + cfg.constraint_margin  # fmt: skip

    def linear(gram, offset2):  # (..., m, n+1, n+1), (..., m, n-3) -> (..., m, R)
        speed2 = jnp.einsum("qij,...vij->...vq", speed_forms, gram)
        accel2 = jnp.einsum("qij,...vij->...vq", accel_forms, gram)
        return jnp.concatenate(
            [min_weight * speed2, max_weight * speed2, accel_weight * accel2, offset2 / radius2],
            axis=-1,
        )

    def kinematic(z, with_jacobian):
        x = free(z)
        ctrl = problem.control_points(x, scenario)  # (m, n+1, d)
        gram = jnp.einsum("vid,vjd->vij", ctrl, ctrl)
        offset = x - scenario.centre
        values = linear(gram, jnp.sum(offset**2, -1)) + constant
        if not with_jacobian:
            return values.reshape(-1), None
        inner = slice(2, n - 1)  # the free points' columns
        d_speed = 2.0 * scale * jnp.einsum("qfj,vjd->vqfd", speed_forms[:, inner], ctrl)
        d_accel = (
            2.0 * scale * accel_weight * jnp.einsum("qfj,vjd->vqfd", accel_forms[:, inner], ctrl)
        )
        eye = jnp.eye(num_free, dtype=x.dtype)
        d_air = (2.0 * scale / radius2) * eye[None, :, :, None] * offset[:, None, :, :]
        jac = jnp.concatenate(
            [min_weight * d_speed, max_weight * d_speed, d_accel, d_air], axis=1
        ).reshape(num_vehicles, num_rows, num_free * dim)
        return values.reshape(-1), jac

    # Separation rows: distances between the curve points at the trackers' parameters.
    one_hot = np.eye(num_vehicles)
    pair_map = one_hot[pair_i], one_hot[pair_j]  # (P, m) each

    def at(ctrl, params):  # (P, k+1, d) curves at (P, K) parameters -> (P, K, d)
        basis = bezier._bernstein(ctrl.shape[-2] - 1, params)
        return jnp.einsum("pki,pid->pkd", basis, ctrl), basis

    def tracked_difference(ctrl, trackers):  # (m, n+1, d) -> (P, K, d): a's point - b's
        return at(ctrl[pair_i], trackers[..., 0])[0] - at(ctrl[pair_j], trackers[..., 1])[0]

    def separation(z, trackers, with_jacobian):
        a, b = pairs(z)
        (point_a, basis_a), (point_b, basis_b) = at(a, trackers[..., 0]), at(b, trackers[..., 1])
        diff = point_a - point_b
        dist = bezier._safe_norm(diff)
        values = (1.0 - dist / scenario.min_separation + cfg.constraint_margin).reshape(-1)
        if not with_jacobian:
            return values, None
        # Where the paths touch (distance ~0, e.g. two exactly crossing paths) the
        # norm has no gradient; any unit u gives the lower bound |a-b| >= u.(a-b),
        # and the one that separates crossing paths is normal to both tangents.
        touching = dist <= _TOUCHING * scenario.min_separation
        tangent_a, _ = at(bezier._hodograph(a), trackers[..., 0])
        tangent_b, _ = at(bezier._hodograph(b), trackers[..., 1])
        normal = _separating_normal(tangent_a, tangent_b)
        unit = jnp.where(
            touching[..., None], normal, diff / jnp.where(touching, 1.0, dist)[..., None]
        )
        factor = scale / scenario.min_separation
        d_a = -factor * basis_a[..., 2 : n - 1, None] * unit[..., None, :]  # (P, K, n-3, d)
        d_b = factor * basis_b[..., 2 : n - 1, None] * unit[..., None, :]
        jac = jnp.einsum("pv,pkl->pkvl", pair_map[0], d_a.reshape(*d_a.shape[:2], -1))
        jac += jnp.einsum("pv,pkl->pkvl", pair_map[1], d_b.reshape(*d_b.shape[:2], -1))
        return values, jac.reshape(values.shape[0], -1)

    def tracked_residuals(z, trackers):
        kin, _ = kinematic(z, False)
        if not len(pair_i):
            return kin
        return jnp.concatenate([kin, separation(z, trackers, False)[0]])

    def tracked_residuals_along(z, trackers, direction, rates):
        # Closed form along a line: the kinematic rows are linear in the control
        # points' Gram matrix, which is quadratic in the step; a distance between
        # curve points at fixed parameters is the norm of a difference affine in it.
        x = free(z)
        ctrl = problem.control_points(x, scenario)
        step = scale * direction.reshape(shape)
        dctrl = jnp.zeros_like(ctrl).at[:, 2 : n - 1].set(step)
        cross = jnp.einsum("vid,vjd->vij", ctrl, dctrl)
        grams = jnp.stack(
            [jnp.einsum("vid,vjd->vij", ctrl, ctrl), cross + jnp.swapaxes(cross, -1, -2),
             jnp.einsum("vid,vjd->vij", dctrl, dctrl)]
        )  # fmt: skip
        offset = x - scenario.centre
        offset2 = jnp.stack(
            [jnp.sum(offset**2, -1), 2.0 * jnp.sum(offset * step, -1), jnp.sum(step**2, -1)]
        )
        c0, c1, c2 = linear(grams, offset2).reshape(3, -1)
        c0 = c0 + np.tile(constant, num_vehicles)
        kin = c0 + rates[:, None] * (c1 + rates[:, None] * c2)  # (T, m R)
        if not len(pair_i):
            return kin
        diff = tracked_difference(ctrl, trackers) + rates[:, None, None, None] * (
            tracked_difference(dctrl, trackers)
        )  # (T, P, K, d)
        dist = bezier._safe_norm(diff).reshape(len(rates), -1)
        return jnp.concatenate(
            [kin, 1.0 - dist / scenario.min_separation + cfg.constraint_margin], axis=1
        )

    def tracked_jacobian(z, trackers):
        kin, jac = kinematic(z, True)
        if not len(pair_i):
            return Linearization(kin, jac, jnp.zeros((0, z.shape[0]), z.dtype))
        sep, jac_sep = separation(z, trackers, True)
        return Linearization(jnp.concatenate([kin, sep]), jac, jac_sep)

    return ScaledProblem(
        cost, residuals, tracked_residuals, tracked_residuals_along, tracked_jacobian,
        initial_trackers,
        update_trackers, free, int(np.prod(shape)), _kinematic_order(num_vehicles, n, cfg),
    )  # fmt: skip


def _kinematic_order(num_vehicles: int, n: int, cfg: SolverConfig) -> np.ndarray:
    """``order[k]``: the tracked (vehicle-major) row of block-order kinematic row ``k``.

    Block order is :meth:`jaxbez.problem.Constraints.flat`'s: speed_min, speed_max,
    accel, airspace, each vehicle-major.
    """
    sizes = _kinematic_sizes(n, cfg)
    starts = np.cumsum([0, *sizes[:-1]])
    return np.concatenate([
        (np.arange(num_vehicles)[:, None] * sum(sizes) + start + np.arange(size)).reshape(-1)
        for start, size in zip(starts, sizes, strict=True)
    ])  # fmt: skip


class _State(NamedTuple):
    z: Array  # (N,) scaled free variables
    multipliers: Array  # (G,)
    penalty: Array
    measure: Array  # infeasibility/complementarity measure at the last update
    stationarity: Array
    since_update: Array  # inner iterations since the last multiplier update
    outer: Array
    steps: Array
    evaluations: Array
    status: Array
    trackers: Array  # (P, K, 2) closest-point parameters per vehicle pair
    opt_state: object  # optax L-BFGS state (inner="lbfgs"); None otherwise
    hess_f0: Array  # (N, N) the cost's Hessian at the start (exact for the energy)
    damping: Array  # Levenberg-Marquardt damping of the (Gauss-)Newton model


def _damped_newton_direction(hess: Array, grad: Array, damping: Array, objective: str) -> Array:
    """``-(|H| + damping I)^-1 grad`` for the symmetric ``(N, N)`` model ``H``.

    ``|H|`` takes absolute eigenvalues (the arc-length cost is not convex); the
    Levenberg-Marquardt damping keeps steps short where the model, which ignores
    inactive rows, would send them into new constraints. For the energy the model
    is positive semi-definite (a convex quadratic cost plus a Gauss-Newton term), so
    ``|H| = H`` and a Cholesky solve gives the same direction at a tenth of the
    eigendecomposition's cost; a round-off relative to ``H``'s diagonal keeps the
    factorisation defined when the penalty makes ``H`` huge.
    """
    if objective == "energy":
        size = hess.shape[0]
        shift = damping + 1e-13 * jnp.max(jnp.abs(jnp.diag(hess)))
        factor = jnp.linalg.cholesky(hess + shift * jnp.eye(size, dtype=hess.dtype))
        return -jax.scipy.linalg.cho_solve((factor, True), grad)
    eigenvalues, vectors = jnp.linalg.eigh(hess)
    return -vectors @ ((vectors.T @ grad) / (jnp.abs(eigenvalues) + damping))


def _instance_solver(cfg: SolverConfig):
    """``(init, step)`` for one instance (optimistix-style split), to be vmapped.

    ``init(x0, scenario) -> state`` and ``step(state, x0, scenario) -> state``; an
    instance is done when ``state.status != _RUNNING``.
    """
    if cfg.linesearch == "parallel":
        linesearch = scale_by_parallel_backtracking(
            cfg.max_backtracking, decrease_factor=0.5, slope_rtol=1e-4
        )
    else:
        linesearch = optax.scale_by_backtracking_linesearch(
            max_backtracking_steps=cfg.max_backtracking, decrease_factor=0.5, slope_rtol=1e-4
        )
    lbfgs = optax.lbfgs(
        memory_size=cfg.lbfgs_memory,
        linesearch=optax.scale_by_zoom_linesearch(
            max_linesearch_steps=cfg.max_backtracking, initial_guess_strategy="one"
        ),
    )

    def sanitize(x0: Array, scenario: Scenario):
        leaves_ok = jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(scenario)])
        input_ok = jnp.all(leaves_ok) & jnp.all(jnp.isfinite(x0))
        # Invalid instances run on a harmless stand-in and are marked, not attempted.
        return jnp.where(input_ok, x0, 0.0), input_ok

    def init(x0: Array, scenario: Scenario) -> _State:
        x0, input_ok = sanitize(x0, scenario)
        prob = scaled_problem(x0, scenario, cfg)
        z0 = jnp.zeros(prob.size)
        trackers0 = prob.initial_trackers(z0)
        g0 = prob.tracked_residuals(z0, trackers0)
        g0 = jnp.where(jnp.isfinite(g0), g0, 0.0)
        f0 = prob.cost(z0)
        hess_f0 = jax.hessian(prob.cost)(z0)  # exact for the (quadratic) energy
        # ALGENCAN's initial penalty: balance the cost against the infeasibility.
        penalty0 = jnp.clip(
            10.0 * jnp.maximum(1.0, jnp.abs(f0))
            / jnp.maximum(1.0, 0.5 * jnp.sum(jnp.maximum(g0, 0.0) ** 2)),
            1e-8, cfg.penalty_max,
        )  # fmt: skip
        state = _State(
            z=z0,
            multipliers=jnp.zeros_like(g0),
            penalty=penalty0,
            measure=jnp.array(jnp.inf),
            stationarity=jnp.array(jnp.inf),
            since_update=jnp.array(0),
            outer=jnp.array(0),
            steps=jnp.array(0),
            evaluations=jnp.array(0),
            status=jnp.where(input_ok, _RUNNING, int(Status.INVALID_INPUT)),
            trackers=trackers0,
            opt_state=lbfgs.init(z0) if cfg.inner == "lbfgs" else None,
            hess_f0=hess_f0,
            damping=jnp.array(_DAMPING_START),
        )
        return state

    def step(st: _State, x0: Array, scenario: Scenario, search=True) -> _State:
        x0, _ = sanitize(x0, scenario)
        prob = scaled_problem(x0, scenario, cfg)
        hess_f0 = st.hess_f0

        def augmented(z, multipliers, penalty, trackers):
            shifted = jnp.maximum(0.0, prob.tracked_residuals(z, trackers) + multipliers / penalty)
            return (
                prob.cost(z)
                + 0.5 * penalty * jnp.sum(shifted**2)
                - 0.5 * jnp.sum(multipliers**2) / penalty
            )

        # Between iterations the trackers follow the moving curves (and may take a
        # newly found closest pair); within the iteration they are fixed, so the
        # line search sees the same smooth rows as the Jacobian.
        trackers = prob.update_trackers(st.z, st.trackers, search)
        lin = prob.tracked_jacobian(st.z, trackers)  # rows (G,), Jacobian by blocks
        g = lin.values
        f, grad_f = jax.value_and_grad(prob.cost)(st.z)
        hess_f = hess_f0 if cfg.objective == "energy" else jax.hessian(prob.cost)(st.z)

        # Multiplier estimate and KKT test at the current point.
        estimate = jnp.clip(st.multipliers + st.penalty * g, 0.0, cfg.multiplier_max)
        stationarity = jnp.max(jnp.abs(grad_f + lin.transpose_times(estimate)))
        infeasibility = jnp.max(jnp.maximum(g, 0.0))
        complementarity = jnp.max(jnp.abs(jnp.minimum(-g, estimate)))
        converged = (
            (infeasibility <= cfg.feasibility_tol)
            & (complementarity <= cfg.feasibility_tol)
            & (stationarity <= cfg.stationarity_tol)
        )
        # Outer update (ALGENCAN) once the inner problem is solved or has had its steps.
        grad_l = grad_f + lin.transpose_times(
            st.penalty * jnp.maximum(0.0, g + st.multipliers / st.penalty)
        )
        inner_done = (jnp.max(jnp.abs(grad_l)) <= cfg.stationarity_tol) | (
            st.since_update >= cfg.inner_steps
        )
        measure = jnp.max(jnp.abs(jnp.maximum(g, -st.multipliers / st.penalty)))
        # Raise the penalty when the measure did not fall enough, unless the point
        # is already feasible and complementary to tolerance (then the remaining
        # work is stationarity, which a larger penalty only makes harder).
        grow = (measure > cfg.decrease_ratio * st.measure) & (measure > cfg.feasibility_tol)
        stalled = inner_done & (st.penalty >= cfg.penalty_max) & (measure >= st.measure)
        multipliers = jnp.where(inner_done, estimate, st.multipliers)
        penalty = jnp.where(
            inner_done & grow, jnp.minimum(cfg.penalty_growth * st.penalty, cfg.penalty_max),
            st.penalty,
        )  # fmt: skip
        outer = st.outer + inner_done
        since_update = jnp.where(inner_done, 0, st.since_update)

        def value_fn(z):
            # The trackers the gradient was taken with: value and slope agree.
            return augmented(z, multipliers, penalty, trackers)

        shifted = jnp.maximum(0.0, g + multipliers / penalty)
        value = f + 0.5 * penalty * jnp.sum(shifted**2) - 0.5 * jnp.sum(multipliers**2) / penalty
        grad = grad_f + lin.transpose_times(penalty * shifted)
        opt_state = st.opt_state
        if cfg.inner == "gauss-newton":
            # Gauss-Newton model of the augmented Lagrangian: the cost's Hessian plus
            # penalty * J_A^T J_A over the rows that are active in it.
            hess = hess_f + penalty * lin.gram((shifted > 0).astype(g.dtype))
            hess = 0.5 * (hess + hess.T)
            direction = _damped_newton_direction(hess, grad, st.damping, cfg.objective)
            # Not a descent direction (numerically): fall back to steepest descent.
            direction = jnp.where(
                jnp.all(jnp.isfinite(direction)) & (direction @ grad < 0), direction, -grad
            )
            extra = {}
            if cfg.linesearch == "parallel":
                slope_f = grad_f @ direction
                curvature_f = direction @ hess_f @ direction

                def line_value_fn(rates):
                    # The augmented Lagrangian at z + rate * direction for all rates:
                    # the rows in closed form, the energy is quadratic (exactly), the
                    # arc length is evaluated at each rate.
                    rows = prob.tracked_residuals_along(st.z, trackers, direction, rates)
                    if cfg.objective == "energy":
                        costs = f + rates * (slope_f + 0.5 * rates * curvature_f)
                    else:
                        costs = jax.vmap(lambda r: prob.cost(st.z + r * direction))(rates)
                    shifted_t = jnp.maximum(0.0, rows + multipliers / penalty)
                    return (
                        costs + 0.5 * penalty * jnp.sum(shifted_t**2, -1)
                        - 0.5 * jnp.sum(multipliers**2) / penalty
                    )  # fmt: skip

                extra = dict(line_value_fn=line_value_fn)
            updates, ls_state = linesearch.update(
                direction, linesearch.init(st.z), st.z, value=value, grad=grad,
                value_fn=value_fn, **extra,
            )  # fmt: skip
            if cfg.linesearch == "parallel":  # every trial is evaluated
                trials = jnp.array(cfg.max_backtracking + 1)
            else:
                trials = ls_state.info.num_linesearch_steps
            accepted = ls_state.value < value
            z = jnp.where(accepted, st.z + updates, st.z)
            full_step = accepted & (ls_state.learning_rate >= 1.0)
            damping = jnp.clip(
                jnp.where(full_step, st.damping / 3.0, st.damping * jnp.where(accepted, 2.0, 10.0)),
                _DAMPING_MIN, _DAMPING_MAX,
            )  # fmt: skip
        else:
            reset = jax.tree.map(lambda fresh, old: jnp.where(inner_done, fresh, old),
                                 lbfgs.init(st.z), opt_state)  # fmt: skip
            updates, opt_state = lbfgs.update(
                grad, reset, st.z, value=value, grad=grad, value_fn=value_fn
            )
            trials = optax.tree_utils.tree_get(opt_state, "num_linesearch_steps")
            z = st.z + updates
            damping = st.damping

        finite = jnp.all(jnp.isfinite(z)) & jnp.isfinite(value) & jnp.all(jnp.isfinite(g))
        steps = st.steps + 1
        status = jnp.select(
            [~finite, converged, stalled, (outer >= cfg.max_outer) | (steps >= cfg.max_steps)],
            [int(Status.NON_FINITE), int(Status.CONVERGED), int(Status.STALLED),
             int(Status.MAX_ITERATIONS)],
            _RUNNING,
        )  # fmt: skip
        # A converged, stalled or broken instance keeps the point it was judged at.
        keep = status != _RUNNING
        return _State(
            z=jnp.where(keep, st.z, z),
            multipliers=jnp.where(converged, estimate, multipliers),
            penalty=penalty,
            measure=jnp.where(inner_done, measure, st.measure),
            stationarity=stationarity,
            since_update=since_update + 1,
            outer=outer,
            steps=steps,
            evaluations=st.evaluations + 1 + trials,
            status=status,
            trackers=trackers,
            opt_state=opt_state,
            hess_f0=st.hess_f0,
            damping=damping,
        )

    return init, step


def _certify_one(free, scenario: Scenario, bound_depth: int, tol: float):
    """``(max_violation, min_separation)`` of one scenario's free points."""
    blocks = problem.constraints(
        free, scenario, "certified", bound_depth=bound_depth, include_separation=False
    )
    worst = jnp.max(jnp.concatenate([blocks.speed_min, blocks.speed_max, blocks.accel,
                                     blocks.airspace]))  # fmt: skip
    pair_i, pair_j = distance.pair_indices(scenario.num_vehicles)
    if len(pair_i):
        ctrl = problem.control_points(free, scenario)
        search = functools.partial(
            distance._search, capacity=64, batch=8, max_iterations=200, initial_depth=2
        )
        found = jax.vmap(search, in_axes=(0, 0, None))(ctrl[pair_i], ctrl[pair_j], tol)
        min_separation = jnp.min(found.lower)
        worst = jnp.maximum(worst, 1.0 - min_separation / scenario.min_separation)
    else:
        min_separation = jnp.array(jnp.inf)
    max_violation = jnp.maximum(worst, 0.0)
    return jnp.where(jnp.isfinite(max_violation), max_violation, jnp.inf), min_separation


@functools.partial(jax.jit, static_argnames=("bound_depth",))
def _certify_batch(free, scenarios, tol, bound_depth):
    return jax.vmap(lambda x, s: _certify_one(x, s, bound_depth, tol))(free, scenarios)


def certify(
    free: Array, scenarios: Scenario, *, bound_depth: int = 2, tol: float = 1e-3
) -> tuple[Array, Array]:
    """The solver's certified check of free points, for a batch ``(B,)``.

    Speed and acceleration through Bernstein coefficients on ``2**bound_depth``
    pieces, the airspace on the control points, and every vehicle pair's
    branch-and-bound distance lower bound (tolerance ``tol`` metres).

    Args:
        free: ``(B, m, n-3, d)`` free control points (m).
        scenarios: batch shape ``(B,)``.
        bound_depth: subdivision depth of the Bernstein bounds.
        tol: distance tolerance (m).

    Returns:
        ``(max_violation, min_separation)``, each ``(B,)``: the largest residual
        ``max(0, g)`` (dimensionless; 0 passes) and the certified smallest distance
        (m).
    """
    free = problem._check_free(free, scenarios)
    return _certify_batch(free, scenarios, jnp.asarray(tol, jnp.float64), bound_depth)


# ------------------------------------------------------------------ batches


def _compile_key(cfg: SolverConfig) -> SolverConfig:
    """The config with the fields that do not change the compiled code normalised."""
    return dataclasses.replace(
        cfg,
        progress=False,
        batch_size=1,
        tail_lanes=0,
        seed=0,
        random_spread=1.0,
        num_starts=1,
        repair=True,
        screen=True,
    )


@functools.lru_cache(maxsize=16)
def _compiled_segment(cfg: SolverConfig):
    """jit: up to ``segment_steps`` iterations of every running lane (a loop of vmap(step)).

    A lane flagged ``fresh`` first starts over on its (new) instance, with the
    counts ``spent`` of an earlier pass; lanes that are not running (finished or
    idle) do nothing.
    """
    init, step = _instance_solver(cfg)

    def strict(state):  # no weak types: every call sees the same signature
        return jax.tree.map(lambda x: jnp.asarray(x, x.dtype), state)

    def start(x0, scenario, spent):
        # ``spent`` (outer, steps, evaluations) of an earlier pass on the same instance:
        # a repair pass continues the counts and shares the budgets.
        new = init(x0, scenario)
        return strict(new._replace(outer=new.outer + spent[0], steps=new.steps + spent[1],
                                   evaluations=new.evaluations + spent[2]))  # fmt: skip

    def restart(state, x0, scenario, fresh, spent):
        # Only the fresh lanes are started (initial trackers and the cost's Hessian
        # cost about an iteration), gathered in chunks of _RESTART_CHUNK.
        lanes = fresh.shape[0]
        chunk = min(_RESTART_CHUNK, lanes)
        index = jnp.nonzero(fresh, size=lanes + chunk, fill_value=lanes)[0]

        def body(carry):
            k, state = carry
            lane = jax.lax.dynamic_slice(index, (k * chunk,), (chunk,))  # `lanes`: none
            safe = jnp.minimum(lane, lanes - 1)
            new = jax.vmap(start)(x0[safe], _take(scenario, safe), spent[safe])
            state = jax.tree.map(lambda s, n: s.at[lane].set(n, mode="drop"), state, new)
            return k + 1, state

        count = jnp.sum(fresh)
        _, state = jax.lax.while_loop(
            lambda carry: carry[0] * chunk < count, body, (jnp.array(0), state)
        )
        return state

    def advance(state, x0, scenario, search):
        new = strict(step(state, x0, scenario, search))
        running = state.status == _RUNNING
        return jax.tree.map(lambda a, b: jnp.where(running, a, b), new, state)

    def segment(state, x0, scenario, fresh, spent):
        # The loop runs outside the vmap: its counter is one scalar for all lanes, so
        # the tracker search every ``separation_search_every`` iterations is a real
        # branch. Every instance starts at a segment's start, so its own iterations
        # meet the same schedule whatever lane or batch it runs in.
        state = restart(state, x0, scenario, fresh, spent)
        lanes = jax.vmap(advance, in_axes=(0, 0, 0, None))

        def body(carry):
            k, st = carry
            return k + 1, lanes(st, x0, scenario, k % cfg.separation_search_every == 0)

        _, state = jax.lax.while_loop(
            lambda carry: (carry[0] < cfg.segment_steps) & jnp.any(carry[1].status == _RUNNING),
            body,
            (jnp.array(0), state),
        )
        return state

    return jax.jit(segment), jax.vmap(init)


@functools.lru_cache(maxsize=16)
def _compiled_check(cfg: SolverConfig):
    """jit(vmap): does the cold dense check see a violated row at ``z``?

    The rows are :class:`ScaledProblem`'s ``residuals`` (the kinematic rows and one
    separation row per pair from a fresh ``local_min_distance`` search, what the
    scipy reference uses), against ``feasibility_tol``.
    """

    def violated(z, x0, scenario):
        rows = scaled_problem(x0, scenario, cfg).residuals(z)
        return jnp.max(rows) > cfg.feasibility_tol

    return jax.jit(jax.vmap(violated))


def _check_lanes(z, lane_x0, lane_scenario, selected: np.ndarray, cfg: SolverConfig) -> np.ndarray:
    """:func:`_compiled_check` on the ``selected`` lanes only, ``(lanes,)`` bool.

    The selected lanes (a few per segment) are gathered into padded chunks of
    ``_CHECK_CHUNK``, so that the check costs what they need, not a full pool.
    """
    check = _compiled_check(_compile_key(cfg))
    index = np.flatnonzero(selected)
    size = min(_CHECK_CHUNK, len(selected))
    out = np.zeros(len(selected), bool)
    z = np.asarray(z)
    for _, position in padded_chunks(len(index), size):
        chunk = index[position]
        violated = np.asarray(check(z[chunk], lane_x0[chunk], _take(lane_scenario, chunk)))
        out[chunk] = violated
    return out


@functools.lru_cache(maxsize=16)
def _compiled_finish(cfg: SolverConfig):
    """jit(vmap(certified check + costs)) of final points."""

    def finish(free, scenario, invalid):
        max_violation, min_sep = jax.vmap(
            lambda x, s: _certify_one(x, s, cfg.bound_depth, cfg.certify_tol)
        )(free, scenario)
        max_violation = jnp.where(invalid, jnp.inf, max_violation)
        ctrl = problem.control_points(free, scenario)
        energy = jnp.sum(bezier.energy(ctrl, scenario.duration[:, None]), axis=-1)
        length = jnp.sum(bezier.arc_length(ctrl), axis=-1)
        return ctrl, energy, length, max_violation, min_sep

    return jax.jit(finish)


def _take(tree, index):
    return jax.tree.map(lambda x: x[index], tree)


def _run_pool(x0: np.ndarray, scenario: Scenario, cfg: SolverConfig, progress, lanes: int):
    """Solves ``S`` instances on ``lanes`` lanes (some idle if ``S < lanes``).

    The lanes run in segments of ``segment_steps`` iterations; between segments (on
    the host, not per iteration) every finished lane hands its result back and takes
    the next pending instance, so that a batch does not wait for its slowest
    instance before new work starts (continuous batching). One compilation per
    lane count and config.

    Repair (``cfg.repair``): a lane that stops ``CONVERGED`` although the cold
    dense separation (:func:`_compiled_check`) says a constraint is violated (its
    trackers missed a basin of the distance) starts over once, in place, from its
    current point: fresh trackers, zero multipliers. Its counts carry over and the
    budgets (``max_steps``, ``max_outer``) are shared by both passes, so a repair
    never makes the loop longer than ``max_steps``.

    Returns:
        ``(states, starts)``: the final state of every instance and ``(S, ...)``
        the point its last pass started from (``x0``, or the repair's start).
    """
    total = x0.shape[0]
    segment, init = _compiled_segment(_compile_key(cfg))
    starts = np.array(x0)
    repaired = np.zeros(total, bool)
    item = np.where(np.arange(lanes) < total, np.arange(lanes), -1)  # instance per lane; -1: idle
    pending = min(lanes, total)
    lane_x0, lane_scenario = starts[item], _take(scenario, item)  # idle lanes: a copy
    fresh = item >= 0
    spent = np.zeros((lanes, 3), np.int32)  # counts a fresh lane starts from
    shapes = jax.eval_shape(init, lane_x0, lane_scenario)
    state = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)
    leaves, treedef = jax.tree.flatten(shapes)
    final = [np.empty((total, *x.shape[1:]), x.dtype) for x in leaves]
    while True:
        state = segment(state, lane_x0, lane_scenario, fresh, spent)
        done = (np.asarray(state.status) != _RUNNING) & (item >= 0)
        again = np.zeros(lanes, bool)
        if cfg.repair:
            candidate = done & (np.asarray(state.status) == int(Status.CONVERGED))
            candidate &= ~repaired[np.maximum(item, 0)]
            if candidate.any():
                again = candidate & _check_lanes(state.z, lane_x0, lane_scenario, candidate, cfg)
        if again.any():
            k = item[again]
            repaired[k] = True
            z = np.asarray(state.z)[again].reshape(starts[k].shape)
            starts[k] = lane_x0[again] + cfg.length_scale * z
            done &= ~again
        if done.any():
            for out, leaf in zip(final, jax.tree.leaves(state), strict=True):
                out[item[done]] = np.asarray(leaf)[done]
            if progress is not None:
                progress.update(int(done.sum()))
        free_lanes = np.flatnonzero(done)
        new = free_lanes[: max(0, min(len(free_lanes), total - pending))]
        item[free_lanes] = -1
        item[new] = np.arange(pending, pending + len(new))
        pending += len(new)
        if np.all(item < 0):
            break
        if pending >= total and 0 < cfg.tail_lanes < lanes and np.sum(item >= 0) <= cfg.tail_lanes:
            # The tail: the running lanes (and idle ones to fill up) move to a pool of
            # tail_lanes lanes. Idle lanes are not running (finished, or never used).
            keep = np.concatenate([np.flatnonzero(item >= 0), np.flatnonzero(item < 0)])
            keep = keep[: cfg.tail_lanes]
            taken = np.zeros(lanes, bool)
            taken[new] = True  # lanes that just took the last pending instances
            state = _take(state, keep)
            lane_x0, lane_scenario = lane_x0[keep], _take(lane_scenario, keep)
            item, again, new = item[keep], again[keep], np.flatnonzero(taken[keep])
            lanes = cfg.tail_lanes
        fresh = np.zeros(lanes, bool)
        fresh[new] = True
        fresh |= again
        spent = np.zeros((lanes, 3), np.int32)
        counts = (state.outer, state.steps, state.evaluations)
        spent[again] = np.stack([np.asarray(x)[again] for x in counts], -1)
        if fresh.any():
            lane_x0 = np.array(lane_x0)
            lane_x0[fresh] = starts[item[fresh]]
            if len(new):

                def refill(lane, full, new=new, item=item):
                    lane = np.array(lane)
                    lane[new] = full[item[new]]
                    return lane

                lane_scenario = jax.tree.map(refill, lane_scenario, scenario)
    return jax.tree.unflatten(treedef, final), starts


def _screen(scenarios: Scenario, cfg: SolverConfig) -> np.ndarray:
    """``(B,)`` bool: proven infeasible by the clearance bound (``cfg.screen``)."""
    if not cfg.screen or scenarios.num_vehicles < 2:
        return np.zeros(scenarios.batch_shape, bool)
    bound = analysis.clearance_bound(scenarios, num_times=_SCREEN_TIMES).bound
    return bound < np.asarray(scenarios.min_separation)  # NaN data: False, then invalid


def _run_screened(x0: np.ndarray, scenario: Scenario, screened: np.ndarray, cfg, progress):
    """:func:`_run_pool` on the instances not ``screened``; the others are not attempted.

    A screened instance keeps its initial guess (``z = 0``), gets
    :attr:`Status.INFEASIBLE`, no iterations and an infinite stationarity.
    """
    run = np.flatnonzero(~screened)
    _, init = _compiled_segment(_compile_key(cfg))
    shapes = jax.eval_shape(init, x0[:1], _take(scenario, np.arange(1)))
    state = jax.tree.map(lambda x: np.zeros((len(x0), *x.shape[1:]), x.dtype), shapes)
    state = state._replace(
        status=np.full(len(x0), int(Status.INFEASIBLE), state.status.dtype),
        stationarity=np.full(len(x0), np.inf),
    )
    starts = np.array(x0)
    if progress is not None:
        progress.update(int(screened.sum()))
    if len(run):
        # The lane count depends on the batch, not on how many were screened: one
        # compilation per batch size, whatever the data.
        lanes = min(cfg.batch_size, len(x0))
        solved, starts[run] = _run_pool(x0[run], _take(scenario, run), cfg, progress, lanes)
        for full, part in zip(jax.tree.leaves(state), jax.tree.leaves(solved), strict=True):
            full[run] = part
    return state, starts


def _initial_guesses(scenarios: Scenario, cfg: SolverConfig) -> Array:
    """``(B, K, m, n-3, d)``: the 45-degree guess, the line, then random offsets."""
    guesses = [problem.initial_guess(scenarios, "45deg")]
    if cfg.num_starts >= 2:
        guesses.append(problem.initial_guess(scenarios, "line"))
    key = jax.random.key(cfg.seed)
    for k in range(2, cfg.num_starts):
        guesses.append(
            problem.initial_guess(
                scenarios, "random", key=jax.random.fold_in(key, k), spread=cfg.random_spread
            )
        )
    return jnp.stack(guesses, axis=1)


def _finish(free, scenario: Scenario, invalid, cfg: SolverConfig):
    """The certified check and costs of all instances, in padded chunks of ``batch_size``."""
    total = free.shape[0]
    size = min(cfg.batch_size, total)
    finish = _compiled_finish(_compile_key(cfg))
    parts = []
    for begin, index in padded_chunks(total, size):
        out = finish(free[index], _take(scenario, index), invalid[index])
        parts.append([np.asarray(x)[: total - begin] for x in out])
    return [np.concatenate(column) for column in zip(*parts, strict=True)]


def solve(scenarios: Scenario, *, config: SolverConfig | None = None) -> Solution:
    """Solves a batch of scenarios, each from ``config.num_starts`` initial guesses.

    Args:
        scenarios: a :class:`~jaxbez.scenarios.Scenario` with batch shape ``(B,)``.
        config: a :class:`SolverConfig`; the defaults solve the ``paper`` preset.

    Returns:
        A :class:`Solution` with leading axis ``B``. No exception is raised because
        some scenarios fail: see ``status`` and ``success``. The ``B * num_starts``
        instances run on ``min(batch_size, B * num_starts)`` lanes of one compiled,
        vmapped loop (continuous batching: finished lanes take pending instances
        between segments of ``segment_steps`` iterations); one compilation per lane
        count and config.

    Raises:
        TypeError: ``scenarios`` is not a Scenario.
        ValueError: its batch shape is not ``(B,)``.

    Examples:
        >>> import jaxbez
        >>> solution = jaxbez.solve(jaxbez.scenarios.generate(0, 4, "paper"))
        >>> solution.ctrl.shape
        (4, 3, 6, 3)
    """
    cfg = SolverConfig() if config is None else config
    if not isinstance(cfg, SolverConfig):
        raise TypeError(f"config must be a SolverConfig; got {type(cfg).__name__}.")
    if not isinstance(scenarios, Scenario):
        raise TypeError(f"scenarios must be a jaxbez Scenario; got {type(scenarios).__name__}.")
    if len(scenarios.batch_shape) != 1:
        raise ValueError(
            f"scenarios must have batch shape (B,); got {scenarios.batch_shape}. "
            "Index or reshape the batch first."
        )
    total, starts = scenarios.batch_shape[0], cfg.num_starts
    host = jax.tree.map(np.asarray, scenarios)
    guesses = np.asarray(_initial_guesses(scenarios, cfg))  # (B, K, m, n-3, d)
    x0 = guesses.reshape(total * starts, *guesses.shape[2:])
    instances = jax.tree.map(lambda x: np.repeat(x, starts, axis=0), host)
    progress = None
    if cfg.progress:
        from tqdm.auto import tqdm

        progress = tqdm(total=total * starts, desc="jaxbez.solve", unit="run")
    screened = np.repeat(_screen(scenarios, cfg), starts)
    try:
        state, x0 = _run_screened(x0, instances, screened, cfg, progress)
    finally:
        if progress is not None:
            progress.close()
    invalid = state.status == int(Status.INVALID_INPUT)
    x0 = np.where(invalid[:, None, None, None], 0.0, x0)  # as the solver saw it
    free = x0 + cfg.length_scale * state.z.reshape(x0.shape)
    ctrl, energy, length, max_violation, min_sep = _finish(free, instances, invalid, cfg)
    cost = energy if cfg.objective == "energy" else length
    # The best start: the cheapest that passed the check, else the least violating.
    success = (max_violation <= 0.0).reshape(total, starts)
    by_cost = np.where(success, cost.reshape(total, starts), np.inf)
    best = np.where(
        success.any(axis=1),
        np.argmin(by_cost, axis=1),
        np.argmin(max_violation.reshape(total, starts), axis=1),
    )
    index = np.arange(total) * starts + best

    def take(x):
        return jnp.asarray(x[index])

    # Multipliers in Constraints.flat's block order (the solver keeps its rows
    # vehicle-major); the separation rows follow as they are.
    kinematic = _kinematic_order(scenarios.num_vehicles, scenarios.degree, cfg)
    row_order = np.concatenate([kinematic, np.arange(len(kinematic), state.multipliers.shape[1])])

    return Solution(
        ctrl=take(ctrl),
        free=take(free),
        cost=take(cost),
        energy=take(energy),
        length=take(length),
        max_violation=take(max_violation),
        min_separation=take(min_sep),
        stationarity=take(state.stationarity),
        status=take(state.status),
        success=take(max_violation <= 0.0),
        outer_iterations=take(state.outer),
        inner_iterations=take(state.steps),
        function_evaluations=take(state.evaluations),
        multipliers=take(state.multipliers[:, row_order]),
        start_index=jnp.asarray(best),
    )
