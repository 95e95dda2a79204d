"""The batched solver: many scenarios, several starts, one compiled solve.

``jaxbez.solve(scenarios, config=SolverConfig())`` solves the problem of
[`jaxbez.problem`][] for every scenario of a batch ``(B,)``, with ``num_starts``
initial guesses each, on a pool of lanes of one ``jit``-compiled, ``vmap``-ped loop.
After the loop every result is re-checked with **certified** constraints: ``success``
is that check, never the optimiser's own view; ``status`` says why the optimiser
stopped.

Two solving methods (``SolverConfig(method=...)``; ``docs/solver.md`` says how to
choose):

* [`AugmentedLagrangian`][jaxbez.solver.AugmentedLagrangian] (default): a safeguarded augmented
  Lagrangian whose inner minimiser ([`GaussNewton`][jaxbez.solver.GaussNewton]) takes damped
  Gauss-Newton steps with an Armijo search that tries all its steps at once;
* [`SQP`][jaxbez.solver.SQP]: sequential quadratic programming with the Lagrangian's exact Hessian
  and an interior-point QP per step.

Public here: [`solve`][jaxbez.solver.solve] and its starts
([`initial_guesses`][jaxbez.solver.initial_guesses]), [`SolverConfig`][jaxbez.solver.SolverConfig],
the methods, [`Solution`][jaxbez.solver.Solution], [`Status`][jaxbez.solver.Status],
[`certify`][jaxbez.solver.certify], the derivatives of the optimum
([`optimal_cost`][jaxbez.solver.optimal_cost], [`optimal_free`][jaxbez.solver.optimal_free],
[`optimal_ctrl`][jaxbez.solver.optimal_ctrl], [`sensitivity`][jaxbez.solver.sensitivity],
[`derivative_status`][jaxbez.solver.derivative_status], [`Derivative`][jaxbez.solver.Derivative]),
and `jaxbez.solver.rows` (the scaled problem the reference solvers share). The package's other
modules are private; ``docs/architecture.md`` describes them.
"""

from jaxbez.solver import rows
from jaxbez.solver._adjoint import (
    Derivative,
    derivative_status,
    optimal_cost,
    optimal_ctrl,
    optimal_free,
    sensitivity,
)
from jaxbez.solver._al import AugmentedLagrangian
from jaxbez.solver._certification import certify
from jaxbez.solver._config import METHODS, SolverConfig
from jaxbez.solver._core import Method
from jaxbez.solver._driver import initial_guesses, solve
from jaxbez.solver._gauss_newton import GaussNewton
from jaxbez.solver._solution import Solution, Status, check_solution_of
from jaxbez.solver._sqp import SQP

__all__ = [
    "METHODS",
    "SQP",
    "AugmentedLagrangian",
    "Derivative",
    "GaussNewton",
    "Method",
    "Solution",
    "SolverConfig",
    "Status",
    "certify",
    "check_solution_of",
    "derivative_status",
    "initial_guesses",
    "optimal_cost",
    "optimal_ctrl",
    "optimal_free",
    "rows",
    "sensitivity",
    "solve",
]
