"""Reference solvers: one scenario at a time, as a practitioner would solve it.

Every reference minimises the same scaled objective under the same constraints as
[`jaxbez.solve`][] (`jaxbez.solver.rows`: same mode, same margin, same
initial guess; the separation from the cold local distance search,
`jaxbez.solver.rows.cold_separation`) and decides success by the same
certified check ([`jaxbez.solver.certify`][]), never by its own exit flag:

* [`solve_scipy`][jaxbez.reference.solve_scipy], ``method="SLSQP"`` (default): sequential
  least-squares quadratic programming (Kraft 1988), the stand-in for fmincon's SQP / "active-set"
  algorithm that the paper used; ``method="trust-constr"``: scipy's trust-region interior-point
  method (Byrd, Hribar & Nocedal 1999). Gradients and Jacobians are jit-compiled JAX; the separation
  is one row per vehicle pair.
* [`solve_ipopt`][jaxbez.reference.solve_ipopt], ``method="ipopt"``: CasADi with IPOPT and exact
  Hessians (optional: ``pip install 'jaxbez[ipopt]'``), the separation by an exchange loop over
  closest points.

[`solve_scipy_batch`][jaxbez.reference.solve_scipy_batch] runs any of them over a batch on all CPU
cores (a process pool, ``spawn`` start: JAX is not fork-safe) with a progress bar.
"""

from jaxbez.reference._batch import METHODS, solve_reference, solve_scipy_batch
from jaxbez.reference._common import ReferenceResult
from jaxbez.reference._ipopt import solve_ipopt
from jaxbez.reference._scipy import SCIPY_METHODS, last_point_rows, solve_scipy

__all__ = [
    "METHODS",
    "SCIPY_METHODS",
    "ReferenceResult",
    "last_point_rows",
    "solve_ipopt",
    "solve_reference",
    "solve_scipy",
    "solve_scipy_batch",
]
