"""Cost of one solver iteration per lane, and of one interior-point iteration of the SQP's QP.

The figures of ``docs/benchmarks.md``, "The SQP method": one ``vmap``-ped ``step`` over 64
lanes of ``generate(0, 64, "paper")`` (states five iterations in, median of 7 calls) for
each config, then ``qp.elastic_qp`` alone on random problems of the paper's shapes
(3 vehicles, 6 local variables, 9 separation rows) with ``--rows`` kinematic rows per
vehicle, per lane and interior-point iteration; then the candidate rows' selection by
``lax.top_k`` against ``sqp.candidate_rows``.

Usage:
    python experiments/profile_sqp_step.py [--rows 102,48,24,12]
        "{}" "{'method': 'sqp'}"
"""

from __future__ import annotations

import argparse
import ast
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import scenarios
from jaxbez.solver import SolverConfig, _core, _driver
from jaxbez.solver import _qp as qp
from jaxbez.solver import _sqp_rows as sqp
from jaxbez.solver._linearization import Linearization

LANES = 64


def median_seconds(fn, *args, calls=7):
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def step_cost(config: SolverConfig) -> float:
    """Microseconds per lane of one step of ``config.method``."""
    scen = scenarios.generate(0, LANES, "paper")
    x0 = jnp.asarray(_driver.initial_guesses(scen, config)[:, 0])
    state = jax.jit(jax.vmap(lambda x, s: _core.init(x, s, config)))(x0, scen)

    def one(st, x, s):
        return config.method.step(st, _core.evaluate(st.lane, x, s, config, False), config)

    step = jax.jit(jax.vmap(one))
    for _ in range(5):
        state = step(state, x0, scen)
    lane = state.lane._replace(status=jnp.full_like(state.lane.status, -1))  # all running
    state = state._replace(lane=lane)
    return 1e6 * median_seconds(step, state, x0, scen) / LANES


def qp_iteration_cost(rows_per_vehicle: int, iterations: int = 15) -> float:
    """Microseconds per lane and interior-point iteration of ``qp.elastic_qp``."""
    rng = np.random.default_rng(0)
    vehicles, size = 3, 18
    a = rng.normal(size=(LANES, size, size))
    hess = jnp.asarray(a @ a.transpose(0, 2, 1) / size + 0.1 * np.eye(size))
    grad = jnp.asarray(rng.normal(size=(LANES, size)))
    lin = Linearization(
        jnp.asarray(rng.normal(size=(LANES, vehicles * rows_per_vehicle + 9)) * 0.5 - 0.3),
        jnp.asarray(rng.normal(size=(LANES, vehicles, rows_per_vehicle, 6))),
        jnp.asarray(rng.normal(size=(LANES, 9, size))),
    )
    solve = jax.jit(
        jax.vmap(
            lambda h, c, lin: qp.elastic_qp(h, c, lin, jnp.asarray(10.0), iterations=iterations)
        )
    )
    return 1e6 * median_seconds(solve, hess, grad, lin) / LANES / iterations


def selection_cost(rows_per_vehicle: int = 102, count: int = 32) -> tuple[float, float]:
    """Microseconds per lane: ``lax.top_k`` and ``sqp.candidate_rows`` (a counting sort)
    choosing ``count`` of each vehicle's rows, on random rows of the paper's shapes."""
    rng = np.random.default_rng(1)
    vehicles = 3
    lin = Linearization(
        jnp.asarray(rng.normal(size=(LANES, vehicles * rows_per_vehicle + 9))),
        jnp.asarray(rng.normal(size=(LANES, vehicles, rows_per_vehicle, 6))),
        jnp.asarray(rng.normal(size=(LANES, 9, 18))),
    )
    band = jnp.asarray(rng.integers(0, sqp.NUM_BANDS, size=lin.values.shape))

    def by_top_k(lin, score):
        best = jax.lax.top_k(score[: vehicles * rows_per_vehicle].reshape(vehicles, -1), count)[1]
        return jnp.take_along_axis(lin.kinematic, best[..., None], axis=1)

    top_k = jax.jit(jax.vmap(by_top_k))
    counting = jax.jit(jax.vmap(lambda lin, band: sqp.candidate_rows(lin, band, count)[1]))
    return (
        1e6 * median_seconds(top_k, lin, lin.values) / LANES,
        1e6 * median_seconds(counting, lin, band) / LANES,
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "configs",
        nargs="*",
        default=["{}", "{'method': 'sqp'}"],
        help="dicts of SolverConfig fields",
    )
    parser.add_argument("--rows", default="102,48,24,12", help="kinematic rows per vehicle")
    args = parser.parse_args()
    for text in args.configs:
        config = SolverConfig(**ast.literal_eval(text))
        print(f"{text}: {step_cost(config):.1f} us per lane-iteration", flush=True)
    for rows in (int(r) for r in args.rows.split(",") if r):
        print(
            f"elastic QP, {rows} kinematic rows per vehicle: "
            f"{qp_iteration_cost(rows):.1f} us per lane and interior-point iteration",
            flush=True,
        )
    top_k, counting = selection_cost()
    print(
        f"candidate rows, 32 of 102 per vehicle: top_k {top_k:.1f} us, counting sort "
        f"{counting:.1f} us per lane",
        flush=True,
    )


if __name__ == "__main__":
    main()
