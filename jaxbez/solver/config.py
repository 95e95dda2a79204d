"""The solver's options: :class:`SolverConfig`."""

from __future__ import annotations

import dataclasses
import math

__all__ = ["SolverConfig"]


def _host(default):
    """A field that only the host side reads (the pool, the screen, the starts)."""
    return dataclasses.field(default=default, metadata={"host": True})


_CHOICES = dict(
    mode=("certified", "sampled"),
    objective=("energy", "length"),
    inner=("gauss-newton", "newton", "lbfgs", "sqp"),
    linesearch=("parallel", "sequential"),
)

# int fields: (least, most, why the upper bound).
_INTS = dict(
    num_starts=(1, 1024, "each start is one more solve of every scenario"),
    seed=(0, 2**63 - 1, "a jax.random seed"),
    max_steps=(1, 10**6, "an instance's whole budget"),
    max_outer=(1, 10**4, "multiplier updates"),
    inner_steps=(1, 10**5, "inner iterations per multiplier update"),
    max_backtracking=(0, 60, "the last trial step would be 2**-60"),
    segment_steps=(1, 10**5, "iterations between host visits"),
    lbfgs_memory=(1, 1000, "stored pairs per lane"),
    active_set_passes=(0, 50, "linear solves per Newton direction, after the first"),
    qp_iterations=(1, 1000, "interior-point iterations per SQP step"),
    candidate_rows=(1, 10**6, "kinematic rows per vehicle in the SQP step's QP"),
    bound_depth=(0, 10, "2**depth pieces per curve in every bound"),
    num_samples=(2, 10**4, "samples per path and iteration"),
    separation_samples=(2, 4096, "grid samples per path and pair"),
    separation_starts=(1, 64, "the grid's blocks per axis"),
    separation_trackers=(1, 256, "tracked minima per pair"),
    separation_refine=(0, 100, "Newton steps per tracker and iteration"),
    separation_search_every=(1, 10**5, "iterations between grid searches"),
    batch_size=(1, 2**20, "lanes held in memory at once"),
    group_size=(1, 2**16, "the compiled vmap's width"),
)

# float fields: (low, high, why), the value in (low, high].
_FLOATS = dict(
    random_spread=(0.0, 1e8, "metres of the random starts' offsets"),
    feasibility_tol=(0.0, 1.0, "the rows are dimensionless, g <= 0 is feasible"),
    stationarity_tol=(0.0, 1e6, "on the scaled Lagrangian's gradient"),
    penalty_growth=(1.0, 1e6, "a factor > 1 on the penalty"),
    decrease_ratio=(0.0, 0.999999, "a required fall of the infeasibility, < 1"),
    penalty_max=(0.0, 1e300, "a cap on the penalty"),
    multiplier_max=(0.0, 1e300, "a cap on the multipliers"),
    certify_tol=(0.0, 10.0, "metres of the check's distance: a looser one only rejects paths"),
    length_scale=(1e-3, 1e9, "metres per internal unit: outside, the scaled problem rounds away"),
)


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
        inner: inner minimiser, ``"gauss-newton"`` (default), ``"newton"`` (the
            merit's model with the rows' curvature and the rows the step makes
            active, :mod:`jaxbez.solver.newton`), ``"lbfgs"``, or ``"sqp"``: not
            an augmented Lagrangian but an SQP method with exact Hessians and an
            interior-point QP per iteration (:mod:`jaxbez.solver.sqp`; about half
            the iterations, each several times dearer; energy only).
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
        active_set_passes: ``inner="newton"``: active-set passes on the merit's
            model after the first linear solve (:mod:`jaxbez.solver.newton`).
        qp_iterations: ``inner="sqp"``: interior-point iterations per QP (10 or
            fewer leave it too inexact: measured, ``docs/solver.md``).
        candidate_rows: ``inner="sqp"``: kinematic rows per vehicle in the QP (those
            that matter most, re-chosen from all rows at every iteration; every
            separation row is in); at least the rows per vehicle: all of them.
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
            slot) runs at the iterations ``j`` of an instance's pass with ``(j mod
            segment_steps) mod separation_search_every == 0`` (every 4th and the first
            of each segment, by default); in the others the trackers are only
            refined. The search is the largest part of an iteration
            (``docs/solver.md``).
        certify_tol: absolute tolerance (m) of the branch-and-bound distance in the
            final check (the bound stays certified; a looser one only costs margin).
        batch_size: lanes of the pool (rounded up to a multiple of ``group_size``):
            at most this many instances (scenario x start) run at once; a lane that
            finishes takes the next pending instance every ``segment_steps``
            iterations. Bounds memory; one compilation for every batch of scenarios.
        group_size: lanes computed together (the width of the compiled ``vmap``).
            The running lanes are packed into the first groups and idle groups are
            skipped, so the pool's tail costs what its groups cost. Every instance
            is computed by the same group code, so its result does not depend on
            the batch, the lanes or ``batch_size``; it may depend on
            ``group_size`` (round-off).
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
    num_starts: int = _host(1)
    random_spread: float = _host(1000.0)
    seed: int = _host(0)
    max_steps: int = 300
    max_outer: int = 40
    inner_steps: int = 30
    max_backtracking: int = 10
    segment_steps: int = 25
    lbfgs_memory: int = 10
    active_set_passes: int = 3
    qp_iterations: int = 12
    candidate_rows: int = 32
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
    batch_size: int = _host(256)
    group_size: int = 64
    length_scale: float = 1000.0
    repair: bool = _host(True)
    screen: bool = _host(True)
    progress: bool = _host(False)

    def __post_init__(self):
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}; got {getattr(self, name)!r}.")
        for name, (least, most, why) in _INTS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"{name} must be an int >= {least}; got {value!r}.")
            if value > most:
                raise ValueError(f"{name} must be <= {most} ({why}); got {value}.")
        for name, (low, high, why) in _FLOATS.items():
            value = getattr(self, name)
            number = isinstance(value, int | float) and not isinstance(value, bool)
            if not (number and math.isfinite(value) and low < value <= high):
                raise ValueError(f"{name} must be a number in ({low:g}, {high:g}] ({why}); "
                                 f"got {value!r}.")  # fmt: skip
        for name in ("repair", "screen", "progress"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False; got {getattr(self, name)!r}.")
        if self.inner == "sqp" and self.objective != "energy":
            raise ValueError("inner='sqp' needs objective='energy' (its QP and line search "
                             "use the energy's exact quadratic form).")  # fmt: skip
        if self.separation_starts > 2 * self.separation_samples:
            raise ValueError("separation_starts must be <= 2 * separation_samples.")
        if self.separation_trackers > self.separation_starts**2:
            raise ValueError("separation_trackers must be <= separation_starts**2.")
        margin = self.constraint_margin
        if not (isinstance(margin, int | float) and not isinstance(margin, bool)
                and math.isfinite(margin) and 0 <= margin < 1):  # fmt: skip
            raise ValueError(f"constraint_margin must be in [0, 1); got {margin!r}.")

    @property
    def lanes(self) -> int:
        """The pool's lane count: ``batch_size`` rounded up to a multiple of ``group_size``."""
        return -(-self.batch_size // self.group_size) * self.group_size

    def compiled(self) -> SolverConfig:
        """This config with every host-side field at its default.

        The compiled kernels (the AL iteration, the repair's check, the final check)
        read only the other fields, so two configs that differ in host-side fields
        only (``num_starts``, ``seed``, ``batch_size``, ``repair``, ...; marked
        ``host`` in the dataclass fields' metadata) share every compilation: this
        is the key of the compilation caches, and the config the kernels are built
        from.
        """
        defaults = {f.name: f.default for f in dataclasses.fields(self) if f.metadata.get("host")}
        return dataclasses.replace(self, **defaults)
