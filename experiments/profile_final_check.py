"""Where the certified final check spends its time, and what warm information would save.

On the points ``jaxbez.solve`` returns for ``generate(seed, B, "paper")`` (attempted
scenarios), in chunks of 64 scenarios as the solver's check runs (times: median of
three passes after compilation, per instance):

* the check's two parts: the kinematic Bernstein bounds and the three pairs' branch and
  bound (:func:`jaxbez.distance.branch_and_bound.search`, the solver's budgets);
* branch-and-bound iterations per pair, and per chunk (under ``vmap`` a chunk runs as
  long as its slowest pair), three ways: as the solver runs it; with the upper bound
  seeded by the solution's trackers (the distance at the tracked closest points);
  seeded and with a cutoff shared by the scenario's pairs
  (a piece pair whose lower bound is above the closest pair's upper bound cannot change
  ``min_separation``, so far pairs stop at once); and the largest change of
  ``min_separation`` the two variants make;
* one branch-and-bound iteration's parts (on 192 pairs of random curves 80 m apart):
  the splits, the children's bounds (chord-capsule and box), the candidate points.

Usage:
    python experiments/profile_final_check.py [--batch 512] [--seed 0]
"""

from __future__ import annotations

import argparse
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxbez
from jaxbez import bezier, distance, problem, scenarios
from jaxbez._chunks import take
from jaxbez._numerics import safe_norm
from jaxbez.distance import branch_and_bound, segments

CHUNK = 64
BUDGET = dict(capacity=64, batch=8, max_iterations=200, initial_depth=2)  # the solver's


def median_us(fn, args_list, count, repeats=3):
    """Median over ``repeats`` passes of ``fn`` over ``args_list``, us per item."""
    jax.block_until_ready(fn(*args_list[0]))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for args in args_list:
            jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times)) / count


def warm_search(a, b, tol, seed_upper, cutoff):
    """``search`` with its upper bound seeded and pruning against ``min(upper, cutoff)``."""
    scale = jnp.maximum(jnp.max(jnp.abs(a)), jnp.max(jnp.abs(b)))
    state = branch_and_bound._initial_state(a, b, scale, capacity=64, initial_depth=2)
    state = state._replace(upper=jnp.minimum(state.upper, seed_upper))

    def global_lower(st):
        return jnp.minimum(jnp.min(st.frontier.lower), st.retired_lower)

    def not_done(st):
        active = jnp.any(jnp.isfinite(st.frontier.lower))
        gap = jnp.minimum(st.upper, cutoff) - global_lower(st)
        return (gap > tol) & active & (st.iteration < BUDGET["max_iterations"])

    def step(st):
        pruned = st._replace(upper=jnp.minimum(st.upper, cutoff))
        new = branch_and_bound._branch(pruned, a, b, scale, tol, capacity=64, batch=8)
        return new._replace(upper=jnp.where(new.upper < pruned.upper, new.upper, st.upper))

    st = jax.lax.while_loop(not_done, step, state)
    return jnp.clip(global_lower(st), 0.0, st.upper), st.iteration


def tracked_upper(a, b, trackers):
    """The smallest distance at the tracked parameter pairs ``trackers (K, 2)``."""
    pa = bezier.evaluate(a, trackers[:, 0])
    pb = bezier.evaluate(b, trackers[:, 1])
    return jnp.min(safe_norm(pa - pb))


@functools.partial(jax.jit, static_argnames="mode")
def pair_searches(a, b, trackers, mode):
    """``(lower, iterations)``, each ``(S, P)``: mode 0 cold, 1 seeded, 2 seeded + cutoff."""

    def one(a, b, trackers):
        seed = jax.vmap(tracked_upper)(a, b, trackers)
        seed = seed if mode >= 1 else jnp.full_like(seed, jnp.inf)
        cutoff = jnp.full_like(seed, jnp.min(seed) if mode >= 2 else jnp.inf)
        return jax.vmap(warm_search, in_axes=(0, 0, None, 0, 0))(a, b, 1e-3, seed, cutoff)

    return jax.vmap(one)(a, b, trackers)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=512)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scen = scenarios.generate(args.seed, args.batch, "paper")
    solution = jaxbez.solve(scen)
    attempted = np.flatnonzero(np.asarray(solution.status) != int(jaxbez.Status.INFEASIBLE))
    count = len(attempted) // CHUNK * CHUNK
    attempted = attempted[:count]
    host = take(jax.tree.map(np.asarray, scen), attempted)
    free = np.asarray(solution.free)[attempted]
    ctrl = np.asarray(solution.ctrl)[attempted]
    trackers = np.asarray(solution.trackers)[attempted]
    i, j = distance.pair_indices(ctrl.shape[1])
    chunks = [slice(c, c + CHUNK) for c in range(0, count, CHUNK)]
    print(
        f"{count} attempted scenarios of generate({args.seed}, {args.batch}, 'paper'), "
        f"chunks of {CHUNK}"
    )

    def kinematic(x, s):
        blocks = problem.constraints(x, s, "certified", bound_depth=2, include_separation=False)
        return jnp.max(
            jnp.concatenate([blocks.speed_min, blocks.speed_max, blocks.accel, blocks.airspace])
        )

    def separation(x, s):
        c = problem.control_points(x, s)
        search = functools.partial(branch_and_bound.search, **BUDGET)
        return jax.vmap(search, in_axes=(0, 0, None))(c[i], c[j], 1e-3).lower

    for name, fn in (("kinematic bounds", kinematic), ("branch and bound, 3 pairs", separation)):
        compiled = jax.jit(jax.vmap(fn))
        inputs = [(free[c], take(host, np.arange(count)[c])) for c in chunks]
        print(f"  {name}: {median_us(compiled, inputs, count):.0f} us per instance")

    a, b = ctrl[:, i], ctrl[:, j]
    base = None
    for mode, name in enumerate(
        ("as the solver runs it", "seeded by the trackers", "seeded, cutoff shared by the pairs")
    ):
        runs = [pair_searches(a[c], b[c], trackers[c], mode) for c in chunks]
        lower = np.concatenate([np.asarray(r[0]) for r in runs])
        its = np.concatenate([np.asarray(r[1]) for r in runs])
        per_chunk = its.reshape(len(chunks), -1).max(1)
        min_sep = lower.min(1)
        base = min_sep if base is None else base
        inputs = [(a[c], b[c], trackers[c], mode) for c in chunks]
        time_us = median_us(pair_searches, inputs, count)
        print(
            f"  {name}: iterations per pair mean {its.mean():.1f} (max {its.max()}), per chunk "
            f"mean {per_chunk.mean():.1f}; {time_us:.0f} us per instance; min_separation "
            f"changed by at most {np.max(np.abs(min_sep - base)):.1e} m"
        )

    rng = np.random.default_rng(0)
    pa = jnp.asarray(rng.normal(size=(192, 6, 3)) * 1000.0)
    pb = pa + 80.0 + jnp.asarray(rng.normal(size=(192, 6, 3)))
    tol = jnp.asarray(1e-3)

    def initial(a, b):
        scale = jnp.maximum(jnp.max(jnp.abs(a)), jnp.max(jnp.abs(b)))
        return branch_and_bound._initial_state(a, b, scale, capacity=64, initial_depth=2)

    state = jax.jit(jax.vmap(initial))(pa, pb)

    def iteration(st, a, b):
        scale = jnp.maximum(jnp.max(jnp.abs(a)), jnp.max(jnp.abs(b)))
        return branch_and_bound._branch(st, a, b, scale, tol, capacity=64, batch=8)

    def splits(st, a, b):
        return branch_and_bound._children(st.frontier, jnp.arange(8))

    def with_bounds(st, a, b):
        ca, cb, s0, t0, depth = branch_and_bound._children(st.frontier, jnp.arange(8))
        return branch_and_bound._piece_bounds(a, b, 1000.0, ca, cb, s0, t0, depth)

    def with_pair_bounds(st, a, b):
        ca, cb, *_ = branch_and_bound._children(st.frontier, jnp.arange(8))
        return jax.vmap(segments.pair_bounds)(ca, cb)

    print("one branch-and-bound iteration (192 pairs of random curves 80 m apart):")
    for name, fn in (
        ("the whole iteration", iteration),
        ("splits", splits),
        ("splits + children's bounds and candidate points", with_bounds),
        ("splits + children's bounds only", with_pair_bounds),
    ):
        compiled = jax.jit(jax.vmap(fn))
        print(
            f"  {name}: {median_us(compiled, [(state, pa, pb)], 192, repeats=15):.1f} us per pair"
        )


if __name__ == "__main__":
    main()
