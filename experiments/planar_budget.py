"""Planar (d = 2) successes against the augmented Lagrangian's inner step budget.

    python experiments/planar_budget.py --batch 64 --seed 1

The ``abreast`` preset projected on x-y (as in ``bench_shapes.py``), solved with
``inner_steps`` 20 and 30 (the default): the number of certified successes (also
accepted by ``jaxbez.verify``) and which of the first eight scenarios succeed.
"""

import argparse
import dataclasses

import numpy as np

import jaxbez
from jaxbez import scenarios
from jaxbez.solver import SolverConfig

SHAPES = [("m=2, n=4", dict(num_vehicles=2, degree=4)), ("m=3, n=5", {})]


def _bench_shapes():
    """``bench_shapes.py`` beside this script, by path (it makes the planar shapes)."""
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).with_name("bench_shapes.py")
    spec = importlib.util.spec_from_file_location("bench_shapes", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--steps", type=int, nargs="+", default=[20, 30])
    args = parser.parse_args()
    planar = _bench_shapes().planar
    print("| shape | inner_steps | successes | verified | successes among the first 8 |")
    print("|---|---|---|---|---|")
    for label, overrides in SHAPES:
        batch = planar(scenarios.generate(args.seed, args.batch, "abreast", **overrides))
        for steps in args.steps:
            config = SolverConfig()
            method = dataclasses.replace(config.method, inner_steps=steps)
            solution = jaxbez.solve(batch, config=dataclasses.replace(config, method=method))
            success = np.asarray(solution.success)
            verified = success & np.asarray(jaxbez.verify.verify(batch, solution.ctrl).passed)
            first = np.flatnonzero(success[:8]).tolist()
            row = [label, steps, f"{success.sum()}/{args.batch}", verified.sum(), first]
            print("| " + " | ".join(map(str, row)) + " |", flush=True)


if __name__ == "__main__":
    main()
