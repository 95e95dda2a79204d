"""The solver's scaled variables ``z <-> free points`` and the unit of the scaled cost."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import jax.numpy as jnp

from jaxbez import problem
from jaxbez._types import Array
from jaxbez.scenarios import Scenario

if TYPE_CHECKING:
    from jaxbez.solver._config import SolverConfig

__all__ = ["Scaling", "scaling"]


class Scaling(NamedTuple):
    """``z <-> free points`` and the unit of the scaled cost, for one instance.

    Attributes:
        origin: ``(m, n-3, d)`` free points at ``z = 0`` (m): the instance's start.
        cost: ``()`` the objective at ``origin``, the unit of the scaled cost (1
            where that value is not finite and positive).
        length: metres per unit of ``z`` (``config.length_scale``).
    """

    origin: Array
    cost: Array
    length: float

    def free(self, z: Array) -> Array:
        """``(N,)`` scaled variables -> ``(m, n-3, d)`` free points (m)."""
        return self.origin + self.length * z.reshape(self.origin.shape)

    def variables(self, free: Array) -> Array:
        """``(m, n-3, d)`` free points (m) -> ``(N,)`` scaled variables."""
        return ((free - self.origin) / self.length).reshape(-1)


def scaling(x0: Array, scenario: Scenario, config: SolverConfig) -> Scaling:
    """The `Scaling` of an instance that starts at ``x0 (m, n-3, d)`` (m)."""
    cost0 = problem.objective(x0, scenario, config.objective)
    unit = jnp.where(jnp.isfinite(cost0) & (cost0 > 0), cost0, 1.0)
    return Scaling(x0, unit, config.length_scale)
