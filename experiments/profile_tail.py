"""Where an instance's inner iterations go: per-step trajectories of the default solver.

Runs the augmented Lagrangian's step, vmapped, for ``max_steps`` iterations on the scenarios of
``generate(seed, B, "paper")`` that the screen does not prove infeasible (first start,
no pool, no repair: the same iteration the pool runs), records each step's scaled cost,
tracked infeasibility and complementarity, penalty and multiplier updates, then reports:

* the inner phases (iterations between two multiplier updates), by phase index: mean
  length and the share that hit ``inner_steps``;
* stopping: for lanes that stop ``CONVERGED``, how many
  iterations they run after their cost is within ``--settle`` (relative) of its final
  value with a feasible point; for lanes that stop at ``MAX_ITERATIONS``, how far their
  cost still is from its final value at given iterations; the rule "cost and
  multipliers settled between two updates at a feasible, complementary point", how
  many iterations it would save and what it would change in the cost;
* the share of iterations spent on lanes that the certified check rejects, and on
  lanes after their penalty passed a threshold.

Usage:
    python experiments/profile_tail.py [--batch 1024] [--seed 0] [--settle 1e-6]
        [--config "{'method': AugmentedLagrangian(inner_steps=20)}"]
"""

from __future__ import annotations

import argparse
import collections
import itertools

import jax
import jax.numpy as jnp
import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import scenarios
from jaxbez._chunks import take
from jaxbez.solver import (
    AugmentedLagrangian,
    SolverConfig,
    Status,
    _core,
    _driver,
    _tracked,
    certify,
    rows,
)
from jaxbez.solver._solution import RUNNING


def trajectories(x0, scenario, cfg: SolverConfig):
    """``vmap``-able: one instance's per-step records over ``cfg.max_steps`` steps."""
    state = _core.init(x0, scenario, cfg)
    scale = rows.scaling(x0, scenario, cfg)

    def body(st, k):
        search = (k % cfg.segment_steps) % cfg.separation_search_every == 0
        new = cfg.method.step(st, _core.evaluate(st.lane, x0, scenario, cfg, search), cfg)
        new = jax.tree.map(lambda a, b: jnp.where(st.lane.status == RUNNING, a, b), new, st)
        lane, old = new.lane, st.lane
        g = _tracked.tracked_rows(lane.z, scale, scenario, lane.trackers, cfg)
        record = dict(
            cost=rows.cost(lane.z, scale, scenario, cfg),
            infeasibility=jnp.max(jnp.maximum(g, 0.0)),
            complementarity=jnp.max(jnp.abs(jnp.minimum(-g, lane.multipliers))),
            multiplier_change=jnp.max(jnp.abs(lane.multipliers - old.multipliers))
            / jnp.maximum(1.0, jnp.max(lane.multipliers)),
            penalty=new.own.penalty,
            outer=lane.outer,
            status=lane.status,
        )
        return new, record

    final, record = jax.lax.scan(body, state, jnp.arange(cfg.max_steps))
    return final.lane.z, record


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--settle", type=float, default=1e-6, help="relative cost change")
    parser.add_argument(
        "--config",
        default="{}",
        help="dict of SolverConfig fields, "
        "e.g. \"{'method': AugmentedLagrangian(inner_steps=20)}\"",
    )
    args = parser.parse_args()
    cfg = SolverConfig(**eval(args.config, {"AugmentedLagrangian": AugmentedLagrangian}))
    scen = jax.tree.map(np.asarray, scenarios.generate(args.seed, args.batch, "paper"))
    run = np.flatnonzero(~_driver.screen(scen, cfg))
    scen = take(scen, run)
    x0 = np.asarray(_driver.initial_guesses(scen, cfg))[:, 0]
    z, rec = jax.jit(jax.vmap(lambda x, s: trajectories(x, s, cfg)))(x0, scen)
    rec = {k: np.asarray(v) for k, v in rec.items()}
    free = x0 + cfg.length_scale * np.asarray(z).reshape(x0.shape)
    success = np.asarray(certify(free, scen)[0]) <= 0.0
    cost, status, outer = rec["cost"], rec["status"], rec["outer"]
    lanes, steps = cost.shape
    stopped = status != RUNNING
    stop = np.where(stopped.any(1), np.argmax(stopped, 1) + 1, steps)  # iterations run
    final = status[:, -1]
    names = {int(s): Status(int(s)).name if s >= 0 else "RUNNING" for s in np.unique(final)}
    print(
        f"{lanes} attempted lanes of generate({args.seed}, {args.batch}, 'paper'); "
        f"mean iterations {stop.mean():.1f}, quartiles {np.percentile(stop, [25, 50, 75])}; "
        f"statuses { {names[int(s)]: int((final == s).sum()) for s in np.unique(final)} }; "
        f"certified successes {int(success.sum())}"
    )

    # Inner phases by index.
    phases = collections.defaultdict(list)
    for i in range(lanes):
        updates = np.flatnonzero(np.diff(np.concatenate([[0], outer[i]])) > 0)
        updates = updates[updates < stop[i]]
        for k, length in enumerate(np.diff(np.concatenate([[-1], updates]))):
            phases[k].append(length)
    print("inner phase k: lanes, mean iterations, share that hit inner_steps")
    for k in sorted(phases)[:12]:
        v = np.array(phases[k])
        print(f"  {k:2d}: {len(v):5d}  {v.mean():5.1f}  {(v >= cfg.inner_steps).mean():.2f}")

    # Converged lanes: iterations after the cost settled at a feasible point.
    ok = np.arange(lanes)
    end_cost = cost[ok, stop - 1]
    converged = np.flatnonzero(final == int(Status.CONVERGED))
    after = []
    for i in converged:
        moving = np.abs(cost[i, : stop[i]] - end_cost[i]) > args.settle * abs(end_cost[i])
        unsettled = np.flatnonzero(
            moving | (rec["infeasibility"][i, : stop[i]] > cfg.feasibility_tol)
        )
        after.append(stop[i] - (unsettled[-1] + 1 if len(unsettled) else 0))
    after = np.array(after)
    quartiles = np.percentile(after, [25, 50, 75, 90])
    print(
        f"CONVERGED lanes: iterations after the cost is within {args.settle:g} of its final "
        f"value at a feasible point: mean {after.mean():.1f}, quartiles {quartiles} "
        f"(of {stop[converged].mean():.1f} mean)"
    )
    budget = np.flatnonzero(final == int(Status.MAX_ITERATIONS))
    solved = budget[success[budget]]
    print(
        f"MAX_ITERATIONS lanes: {len(budget)}, {len(solved)} certified; their relative cost "
        "above the final one at iteration k (median / 90th percentile):"
    )
    for k in (50, 100, 150, 200, 250):
        if k < steps and len(solved):
            gap = (cost[solved, k] - cost[solved, -1]) / np.abs(cost[solved, -1])
            feasible = (rec["infeasibility"][solved, k] <= cfg.feasibility_tol).sum()
            print(
                f"  k = {k}: {np.median(gap):.1e} / {np.percentile(gap, 90):.1e}; "
                f"feasible {feasible}/{len(solved)}"
            )

    # The settled rule, at multiplier updates.
    fire = np.full(lanes, steps)
    for i in range(lanes):
        updates = np.flatnonzero(np.diff(np.concatenate([[0], outer[i]])) > 0)
        updates = updates[updates < stop[i]]
        for a, b in itertools.pairwise(updates):
            settled = (
                abs(cost[i, b] - cost[i, a]) <= args.settle * max(1.0, abs(cost[i, b]))
                and rec["multiplier_change"][i, b] <= 1e-3
                and rec["infeasibility"][i, b] <= cfg.feasibility_tol
                and rec["complementarity"][i, b] <= cfg.feasibility_tol
            )
            if settled:
                fire[i] = b + 1
                break
    new_stop = np.minimum(stop, fire)
    early = fire < stop
    change = np.abs(cost[ok, new_stop - 1] - end_cost) / np.abs(end_cost)
    print(
        f"settled rule (cost {args.settle:g}, multipliers 1e-3, feasible and complementary, "
        f"between two updates): fires early on {early.sum()} lanes "
        f"({(early & (final == int(Status.MAX_ITERATIONS))).sum()} of them MAX_ITERATIONS); "
        f"mean iterations {stop.mean():.1f} -> {new_stop.mean():.1f}; relative cost change "
        f"max {change.max():.1e}"
    )

    total = stop.sum()
    print(f"iterations on lanes the certified check rejects: {stop[~success].sum() / total:.1%}")
    for threshold in (1e5, 1e6, 1e7):
        reached = rec["penalty"] >= threshold
        first = np.where(reached.any(1), np.argmax(reached, 1), steps)
        hit = first < stop
        after_share = np.where(hit, stop - first, 0).sum() / total
        print(
            f"  penalty >= {threshold:.0e}: {hit.sum()} lanes ({(hit & success).sum()} "
            f"certified), {after_share:.1%} of all iterations after it"
        )


if __name__ == "__main__":
    main()
