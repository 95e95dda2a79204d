"""Shared checks of solver results (imported by the solver tests)."""

from math import comb

import jax.numpy as jnp
import numpy as np

from jaxbez import bezier, distance
from jaxbez.scenarios import Scenario
from jaxbez.solver import Solution
from jaxbez.solver._linearization import Linearization

# Success rate of the default config on the paper preset, measured by
# experiments/bench_solver.py on 4096 scenarios (docs/benchmarks.md).
BENCHMARK_SUCCESS = 0.795


def energy_hessian(n: int) -> np.ndarray:
    """``(n+1, n+1)`` ``Q`` with ``integral_0^1 |P'(s)|^2 ds = sum_ij Q_ij P_i . P_j``
    (the hodograph's Bernstein Gram matrix; independent of jaxbez)."""
    diff = np.zeros((n, n + 1))
    diff[np.arange(n), np.arange(n)], diff[np.arange(n), np.arange(1, n + 1)] = -n, n
    gram = np.array(
        [
            [
                comb(n - 1, i) * comb(n - 1, j) / (comb(2 * n - 2, i + j) * (2 * n - 1))
                for j in range(n)
            ]
            for i in range(n)
        ]
    )
    return diff.T @ gram @ diff


def closed_form_minimum_energy(ctrl):
    """argmin of integral |P'|^2 over P2..P(n-2) with the other points fixed (linear algebra)."""
    n = ctrl.shape[0] - 1
    hessian = energy_hessian(n)
    free, fixed = np.arange(2, n - 1), np.array([0, 1, n - 1, n])
    return np.linalg.solve(hessian[np.ix_(free, free)], -hessian[np.ix_(free, fixed)] @ ctrl[fixed])


def dense_check(solution: Solution, scen: Scenario, samples=2001):
    """An independent check of the successes: dense samples and certified distances."""
    s = jnp.linspace(0.0, 1.0, samples)
    for k in np.flatnonzero(np.asarray(solution.success)):
        ctrl, one = solution.ctrl[k], scen[k]
        speed = jnp.linalg.norm(
            bezier.evaluate(bezier.derivative(ctrl, 1, one.duration), s), axis=-1
        )
        accel = jnp.linalg.norm(
            bezier.evaluate(bezier.derivative(ctrl, 2, one.duration), s), axis=-1
        )
        assert float(speed.min()) >= float(one.min_speed) * (1 - 1e-9)
        assert float(speed.max()) <= float(one.max_speed) * (1 + 1e-9)
        assert float(accel.max()) <= float(one.max_accel) * (1 + 1e-9)
        assert float(jnp.max(jnp.linalg.norm(ctrl - one.centre, axis=-1))) <= float(one.radius)
        if one.num_vehicles >= 2 and one.separation == "temporal":  # the same instant
            i, j = distance.pair_indices(one.num_vehicles)
            points = bezier.evaluate(ctrl, s)  # (m, S, d)
            closest = jnp.min(jnp.linalg.norm(points[i] - points[j], axis=-1))
            assert float(closest) >= float(one.min_separation) * (1 - 1e-9)
        elif one.num_vehicles >= 2:
            i, j = distance.pair_indices(one.num_vehicles)
            lower = distance.min_distance(ctrl[i], ctrl[j], tol=1e-6).lower
            assert float(lower.min()) >= float(one.min_separation) * (1 - 1e-9)


def random_block_qp(rng, *, offset, num_vehicles=2, rows_per_vehicle=6, local=3, separation=3):
    """A random strictly convex QP in blocks, with two duplicate rows (as the paper's are)."""
    size = num_vehicles * local
    a = rng.normal(size=(size, size))
    hess = a @ a.T / size + 0.3 * np.eye(size)
    kinematic = rng.normal(size=(num_vehicles, rows_per_vehicle, local))
    kinematic[0, 1] = kinematic[0, 0]  # an exact duplicate
    values = rng.normal(size=num_vehicles * rows_per_vehicle + separation) * 0.5 + offset
    values[1] = values[0]
    partner = 1 + np.arange(separation) % (num_vehicles - 1)
    pairs = np.stack([np.zeros(separation, int), partner], -1)
    lin = Linearization(
        jnp.asarray(values),
        jnp.asarray(kinematic),
        jnp.asarray(rng.normal(size=(separation, 1, 2, local))),  # one row per pair slot
        jnp.asarray(pairs),
    )
    return jnp.asarray(hess), jnp.asarray(rng.normal(size=size)), lin
