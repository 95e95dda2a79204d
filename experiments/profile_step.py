"""Where one solver iteration spends its time: each part jitted alone under vmap.

On ``generate(0, B, preset)`` (the ``paper`` preset unless ``--preset``; ``--vehicles``
and ``--separation`` as `jaxbez.scenarios.generate`'s overrides) after 20 iterations of
the default solver, times (median of 7 calls, after compilation) per scenario of: the
whole iteration (``step``), the iteration without the trackers' grid search (the solver
runs it on every ``separation_search_every``-th iteration only), the iteration with
fewer line-search trials, and its parts: the tracker update (with and without the grid
search), the rows with their closed-form Jacobian, the rows alone (one line-search
trial), the Gauss-Newton matrix (Jacobian included), a Cholesky solve and an
eigendecomposition of an ``N x N`` model, and the cost with its gradient. Noisy on a
shared machine: compare figures of one run only.

Usage:
    python experiments/profile_step.py [--batch 1024] [--preset paper]
        [--vehicles M] [--separation spatial|temporal]
"""

from __future__ import annotations

import argparse
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import problem, scenarios
from jaxbez.solver import (
    AugmentedLagrangian,
    GaussNewton,
    SolverConfig,
    _core,
    _slots,
    _tracked,
    rows,
)


def median_us(fn, args, batch: int, repeats: int = 7) -> float:
    fn = jax.jit(fn)
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times)) / batch


def part(name: str, cfg: SolverConfig):
    """One part of an iteration, for one instance (vmapped by the caller)."""

    def run(state, x0, scenario):
        scale = rows.scaling(x0, scenario, cfg)
        z, trackers = state.lane.z, state.lane.trackers
        pairs = state.lane.pairs if _slots.culls(scenario, cfg) else None
        model = state.own.hess_cost + jnp.outer(z, z) + jnp.eye(z.size)
        if name == "trackers":
            return _tracked.update_trackers(z, scale, scenario, trackers, cfg, True, pairs)
        if name == "trackers, refinement only":
            return _tracked.update_trackers(z, scale, scenario, trackers, cfg, False, pairs)
        if name == "rows + Jacobian":
            return _tracked.tracked_jacobian(z, scale, scenario, trackers, cfg, pairs)
        if name == "rows":
            return _tracked.tracked_rows(z, scale, scenario, trackers, cfg, pairs)
        if name == "Gauss-Newton matrix":
            lin = _tracked.tracked_jacobian(z, scale, scenario, trackers, cfg, pairs)
            return lin.gram((lin.values > -0.5).astype(lin.values.dtype))
        if name == "Cholesky solve":
            return jax.scipy.linalg.cho_solve((jnp.linalg.cholesky(model), True), z)
        if name == "eigendecomposition":
            return jnp.linalg.eigh(model)
        if name == "re-cull":
            return _core.recull(state, x0, scenario, cfg)
        if name == "cost + gradient":
            return jax.value_and_grad(lambda z: rows.cost(z, scale, scenario, cfg))(z)
        raise ValueError(name)

    return run


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--vehicles", type=int, default=None)
    parser.add_argument("--separation", default=None)
    args = parser.parse_args()
    batch, cfg = args.batch, SolverConfig()
    overrides = {"num_vehicles": args.vehicles, "separation": args.separation}
    overrides = {k: v for k, v in overrides.items() if v is not None}
    scen = scenarios.generate(0, batch, args.preset, **overrides)
    x0 = problem.initial_guess(scen, "45deg")

    def init(x, sc):
        return _core.init(x, sc, cfg)

    def step(st, x, sc, search=True, config=cfg):
        st = _core.recull(st, x, sc, config, search)
        here = _core.evaluate(st.lane, x, sc, config, search)
        return config.method.step(st, here, config)

    state = jax.jit(jax.vmap(init))(x0, scen)
    warm = jax.jit(
        jax.vmap(lambda s, x, sc: jax.lax.fori_loop(0, 20, lambda i, t: step(t, x, sc), s))
    )
    state = jax.block_until_ready(warm(state, x0, scen))
    args_ = (state, x0, scen)
    print(
        f"{args.preset}, m = {scen.num_vehicles}, {scen.separation}, B = {batch}, after 20 "
        "iterations; us per scenario (median of 7 calls)"
    )
    print(f"{'step':32s} {median_us(jax.vmap(step), args_, batch):8.1f}")
    refine_only = jax.vmap(lambda st, x, sc: step(st, x, sc, search=False))
    print(f"{'step, no grid search':32s} {median_us(refine_only, args_, batch):8.1f}")
    for trials in (0, 2):
        method = AugmentedLagrangian(inner=GaussNewton(max_backtracking=trials))
        fewer = functools.partial(step, config=SolverConfig(method=method))
        label = f"step, max_backtracking={trials}"
        print(f"{label:32s} {median_us(jax.vmap(fewer), args_, batch):8.1f}")
    for name in (
        "trackers",
        "trackers, refinement only",
        "rows + Jacobian",
        "rows",
        "Gauss-Newton matrix",
        "Cholesky solve",
        "eigendecomposition",
        "re-cull",
        "cost + gradient",
    ):
        print(f"{name:32s} {median_us(jax.vmap(part(name, cfg)), args_, batch):8.1f}")


if __name__ == "__main__":
    main()
