"""Batched augmented-Lagrangian solver: many scenarios, several starts, one compiled solve.

``jaxbez.solve(scenarios, config=SolverConfig())`` solves the problem of
:mod:`jaxbez.problem` for every scenario of a batch ``(B,)``, with ``num_starts``
initial guesses each, on a pool of lanes of one ``jit``-compiled, ``vmap``-ped loop.

The algorithm (``docs/solver.md`` has the details and references):

* a safeguarded Powell-Hestenes-Rockafellar augmented Lagrangian for ``g(x) <= 0``
  (ALGENCAN's multiplier and penalty rules, KKT-based stopping);
* the inner minimiser is a damped Gauss-Newton direction on the augmented Lagrangian
  with Armijo backtracking, all trial steps at once in closed form
  (:func:`jaxbez.linesearch.scale_by_parallel_backtracking`, an optax transform) by
  default; ``inner="newton"`` adds the rows' curvature and the rows the step makes
  active (:mod:`~jaxbez.solver.newton`, :mod:`~jaxbez.solver.curvature`; fewer
  iterations, slower per iteration); or ``optax.lbfgs`` (``inner="lbfgs"``);
  ``inner="sqp"`` replaces the augmented Lagrangian by an SQP method on the same lanes
  (:mod:`~jaxbez.solver.sqp`: an elastic QP per step, :mod:`~jaxbez.solver.qp`, by an
  interior point; under a third of the iterations, ~5x dearer each);
* the inner and outer iterations are one flat loop: every iteration takes one inner
  step, and an instance whose inner problem is solved updates its multipliers and
  penalty in the same iteration.

Variables are scaled internally (kilometres around the initial guess; the cost by
its initial value); every public quantity is in metres and seconds. After the loop
every result is re-checked with **certified** constraints; ``success`` is that
check, never the optimiser's own view; ``status`` says why the optimiser stopped.

The package's layers, from the bottom (``docs/architecture.md``):

* :mod:`~jaxbez.solver.solution` (:class:`Status`, :class:`Solution`) and
  :mod:`~jaxbez.solver.config` (:class:`SolverConfig`);
* :mod:`~jaxbez.solver.rows`: the scaled problem of one scenario, its rows and their
  closed-form Jacobians, pure functions;
* :mod:`~jaxbez.solver.inner` (one step on the merit function) and
  :mod:`~jaxbez.solver.al` (one instance's ``init``/``step``/``terminate``);
* :mod:`~jaxbez.solver.kernel` (the compiled, vmapped kernels) and
  :mod:`~jaxbez.solver.pool` (the only host loop: lanes, refill, repair);
* :mod:`~jaxbez.solver.certification` (the certified check) and
  :mod:`~jaxbez.solver.driver` (:func:`solve`).
"""

from jaxbez.solver.adjoint import (
    Derivative,
    derivative_status,
    optimal_cost,
    optimal_ctrl,
    optimal_free,
    sensitivity,
)
from jaxbez.solver.certification import certify
from jaxbez.solver.config import SolverConfig
from jaxbez.solver.driver import solve
from jaxbez.solver.solution import Solution, Status

__all__ = [
    "Derivative",
    "Solution",
    "SolverConfig",
    "Status",
    "certify",
    "derivative_status",
    "optimal_cost",
    "optimal_ctrl",
    "optimal_free",
    "sensitivity",
    "solve",
]
