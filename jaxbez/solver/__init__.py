"""The batched solver: many scenarios, several starts, one compiled solve.

``jaxbez.solve(scenarios, config=SolverConfig())`` solves the problem of
:mod:`jaxbez.problem` for every scenario of a batch ``(B,)``, with ``num_starts``
initial guesses each, on a pool of lanes of one ``jit``-compiled, ``vmap``-ped loop.
After the loop every result is re-checked with **certified** constraints: ``success``
is that check, never the optimiser's own view; ``status`` says why the optimiser
stopped.

Two solving methods (``SolverConfig(method=...)``; ``docs/solver.md`` says how to
choose):

* :class:`AugmentedLagrangian` (default): a safeguarded augmented Lagrangian whose
  inner minimiser (:class:`GaussNewton`) takes damped Gauss-Newton steps with an
  Armijo search that tries all its steps at once;
* :class:`SQP`: sequential quadratic programming with the Lagrangian's exact Hessian
  and an interior-point QP per step.

Public here: :func:`solve`, :class:`SolverConfig`, the methods, :class:`Solution`,
:class:`Status`, :func:`certify`, the derivatives of the optimum
(:func:`optimal_cost`, :func:`optimal_free`, :func:`optimal_ctrl`,
:func:`sensitivity`, :func:`derivative_status`, :class:`Derivative`), and
:mod:`jaxbez.solver.rows` (the scaled problem the reference solvers share). The
package's other modules are private; ``docs/architecture.md`` describes them.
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
from jaxbez.solver._driver import solve
from jaxbez.solver._gauss_newton import GaussNewton
from jaxbez.solver._solution import Solution, Status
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
    "derivative_status",
    "optimal_cost",
    "optimal_ctrl",
    "optimal_free",
    "rows",
    "sensitivity",
    "solve",
]
