"""jaxbez: spatially deconflicted Bézier paths for many UAVs, batched in JAX.

Importing [`jaxbez`][] turns on JAX's 64-bit mode (``jax_enable_x64``): every
quantity in the library is float64, and the accuracy guarantees in the docs hold
only in that mode. If you need float32 elsewhere in the same process, pass
explicit ``dtype=jnp.float32`` there.

The first call of [`solve`][jaxbez.solve] in a process compiles the solver (tens of seconds
on a laptop CPU); `enable_compilation_cache` (or the environment variable
``JAXBEZ_COMPILATION_CACHE``) keeps the compiled programs on disk for later
processes.
"""

import jax

jax.config.update("jax_enable_x64", True)

from jaxbez._cache import enable_compilation_cache, enable_from_environment  # noqa: E402

enable_from_environment()

from jaxbez import (  # noqa: E402
    airframe,
    arrival,
    bezier,
    distance,
    dynamics,
    problem,
    scenarios,
    solver,
    sweep,
    tables,
    verify,
)
from jaxbez._threads import HangError  # noqa: E402
from jaxbez.arrival import solve_free_time  # noqa: E402
from jaxbez.solver import (  # noqa: E402
    Derivative,
    Solution,
    SolverConfig,
    Status,
    derivative_status,
    optimal_cost,
    optimal_ctrl,
    optimal_free,
    sensitivity,
    solve,
)
from jaxbez.tables import to_arrow, to_dataframe  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "Derivative",
    "HangError",
    "Solution",
    "SolverConfig",
    "Status",
    "__version__",
    "airframe",
    "arrival",
    "bezier",
    "derivative_status",
    "distance",
    "dynamics",
    "enable_compilation_cache",
    "optimal_cost",
    "optimal_ctrl",
    "optimal_free",
    "problem",
    "scenarios",
    "sensitivity",
    "solve",
    "solve_free_time",
    "solver",
    "sweep",
    "tables",
    "to_arrow",
    "to_dataframe",
    "verify",
]
