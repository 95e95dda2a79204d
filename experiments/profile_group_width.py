"""Cost of one solver iteration per lane against the width of the compiled group.

Starts 64 paper instances (their 45-degree guesses) on one group and runs two segments
(50 iterations), then times one more segment (``segment_steps`` iterations of
the vmapped step, the pool's kernel) for groups of each ``--widths`` lanes (the 64
lanes tiled; every width its own compilation, with the kernels' XLA options): the
median of ``--repeats`` calls, per group-iteration and per lane-iteration. If a fixed
cost per operation dominated (XLA dispatching ~300 fusions per iteration), the cost per
lane-iteration would fall as the group widens. Noisy on a shared machine: compare
figures of one run only.

Usage:
    python experiments/profile_group_width.py [--widths 16,32,64,128,256] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import scenarios
from jaxbez.solver import SolverConfig
from jaxbez.solver import _driver as driver
from jaxbez.solver import _kernel as kernel
from jaxbez.solver._solution import RUNNING


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--widths", default="16,32,64,128,256")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    base = SolverConfig(num_starts=1)
    scen = jax.tree.map(np.asarray, scenarios.generate(0, 64, "paper"))
    x0 = np.asarray(driver.initial_guesses(scen, base))[:, 0]
    key = base.compiled()
    state = kernel.initial_state(key, x0, scen)
    state = kernel.compiled_start(key)(state, x0, scen, np.ones(64, bool))
    for _ in range(2):
        state = kernel.compiled_segment(key)(state, x0, scen)
    state = jax.tree.map(np.asarray, state)
    running = float(np.mean(state.lane.status == RUNNING))
    print(f"after 2 segments: {running:.0%} of the 64 lanes running")
    for width in (int(w) for w in args.widths.split(",")):
        config = SolverConfig(num_starts=1, group_size=width, batch_size=max(256, width))
        segment = kernel.compiled_segment(config.compiled())
        lanes = np.arange(width) % 64
        inputs = jax.tree.map(lambda x, lanes=lanes: x[lanes], (state, x0, scen))
        out = jax.block_until_ready(segment(*inputs))
        iterations = int(np.max(np.asarray(out.lane.steps) - inputs[0].lane.steps))
        times = []
        for _ in range(args.repeats):
            begin = time.perf_counter()
            jax.block_until_ready(segment(*inputs))
            times.append(time.perf_counter() - begin)
        median = float(np.median(times))
        per_step = median / iterations
        print(
            f"width {width:4d}: segment {1e3 * median:7.1f} ms for {iterations} iterations, "
            f"{1e3 * per_step:6.2f} ms per group-iteration, "
            f"{1e6 * per_step / width:6.1f} us per lane-iteration",
            flush=True,
        )


if __name__ == "__main__":
    main()
