"""Would the paper's own separation estimate accept provably infeasible scenarios?

The paper (Section III-B) estimates the separation of two paths by subdividing both
until every piece's chord is shorter than ``E_min`` and taking the smallest distance
between piece end points (:func:`jaxbez.distance.paper_min_distance`). That sample
distance is never below the true minimum and can exceed it by up to about
``E_min / 2``. With sampled speed and acceleration constraints (also the paper's),
fmincon then "converges" whenever those samples are satisfied.

This script runs SLSQP (the stand-in for fmincon's SQP) on that formulation. The
separation row per pair is ``1 - D_paper / E_min``, with the subdivision depth fixed
per scenario by the paper's rule at the initial guess. It runs on the scenarios of
``generate(seed, runs, "paper")`` that :func:`jaxbez.feasibility.clearance_bound` proves
infeasible, and for contrast on as many that it does not. For each run it records
whether SLSQP reported convergence, the paper's estimate at the answer, and the
certified minimum distance (:func:`jaxbez.verify.verify`). It also records whether the
independent verifier accepts the paths. A proven-infeasible run that "converges" here
is a run the paper would have counted as a success.

Run: ``python experiments/paper_separation.py [--runs 252] [--processes 2]
[--json docs/paper_separation.json]``
"""

from __future__ import annotations

import argparse
import functools
import json
import multiprocessing
import time

import numpy as np


def _problem(scenario, x0, depth, num_samples):
    import jax.numpy as jnp

    from jaxbez import distance, problem

    shape = x0.shape
    i, j = distance.pair_indices(scenario.num_vehicles)
    cost0 = problem.objective(x0, scenario, "energy")

    def free(z):
        return x0 + 1000.0 * z.reshape(shape)

    def cost(z):
        return problem.objective(free(z), scenario, "energy") / cost0

    def kinematic(z):
        return problem.constraints(
            free(z), scenario, "sampled", num_samples=num_samples, include_separation=False
        ).flat()

    def separation(z):
        ctrl = problem.control_points(free(z), scenario)
        paper = distance.paper_procedure.paper_search(ctrl[i], ctrl[j], depth)[0]
        return 1.0 - paper / scenario.min_separation

    def rows(z):
        return jnp.concatenate([kinematic(z), separation(z)])

    return free, cost, rows, kinematic, separation


@functools.cache
def _compiled(depth, num_samples):
    import jax

    def cost_grad(z, x0, scenario):
        return jax.value_and_grad(_problem(scenario, x0, depth, num_samples)[1])(z)

    def rows_jac(z, x0, scenario):
        _, _, rows, kinematic, separation = _problem(scenario, x0, depth, num_samples)
        # Few separation rows over many sample pairs: reverse mode for them.
        jac = jax.numpy.concatenate([jax.jacfwd(kinematic)(z), jax.jacrev(separation)(z)])
        return rows(z), jac

    def rows_only(z, x0, scenario):
        return _problem(scenario, x0, depth, num_samples)[2](z)

    return jax.jit(cost_grad), jax.jit(rows_jac), jax.jit(rows_only)


def solve_one(args):
    """SLSQP on the paper's formulation for one scenario; returns a dict."""
    fields, index, maxiter, num_samples = args
    import jax
    import scipy.optimize

    import jaxbez  # noqa: F401  (float64)
    from jaxbez import bezier, problem, verify
    from jaxbez.reference import last_point_rows
    from jaxbez.scenarios import Scenario

    batch = Scenario(**fields)
    scenario = jax.tree.map(lambda x: x[index], batch)
    x0 = np.asarray(problem.initial_guess(scenario, "45deg"))
    ctrl0 = problem.control_points(x0, scenario)
    e_min = float(scenario.min_separation)
    depth = 0  # the paper's rule (every chord < E_min), at the initial guess
    while depth < 11:
        pieces = np.asarray(bezier.subdivide(ctrl0, depth))
        if np.max(np.linalg.norm(pieces[..., -1, :] - pieces[..., 0, :], axis=-1)) < e_min:
            break
        depth += 1
    cost_grad, rows_jac, rows_only = _compiled(depth, num_samples)
    rows = last_point_rows(
        lambda z: rows_only(z, x0, scenario), lambda z: rows_jac(z, x0, scenario)
    )

    def fun(z):
        value, grad = cost_grad(z, x0, scenario)
        return float(value), np.asarray(grad)

    start = time.perf_counter()
    result = scipy.optimize.minimize(
        fun,
        np.zeros(x0.size),
        jac=True,
        method="SLSQP",
        constraints=[dict(type="ineq", fun=lambda z: -rows(z), jac=lambda z: -rows(z, True)[1])],
        options=dict(maxiter=maxiter, ftol=1e-10),
    )
    elapsed = time.perf_counter() - start
    free = _problem(scenario, x0, depth, num_samples)[0](result.x)
    ctrl = np.asarray(problem.control_points(free, scenario))
    final_rows = rows(result.x)
    num_pairs = scenario.num_vehicles * (scenario.num_vehicles - 1) // 2
    paper_sep = (1.0 - final_rows[-num_pairs:]) * e_min
    one = jax.tree.map(lambda x: np.asarray(x)[None], scenario)
    check = verify.verify(one, ctrl[None])
    return dict(
        index=int(index),
        depth=depth,
        converged=bool(result.status == 0),
        message=str(result.message),
        iterations=int(result.nit),
        max_row=float(np.max(final_rows)),
        paper_separation=float(np.min(paper_sep)),
        certified_separation=float(check.min_separation[0]),
        verified=bool(check.passed[0]),
        time_s=elapsed,
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=252)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--maxiter", type=int, default=400, help="fmincon's default for SQP")
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--limit", type=int, default=None, help="runs per group (default: all)")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)

    import jaxbez  # noqa: F401
    from jaxbez import feasibility, scenarios

    scen = scenarios.generate(args.seed, args.runs, "paper")
    bound = feasibility.clearance_bound(scen).bound
    infeasible = np.flatnonzero(bound < 60.0)[: args.limit]
    others = np.flatnonzero(bound >= 60.0)[: len(infeasible)]
    fields = {k: np.asarray(v) for k, v in scen.as_numpy().items()}
    fields["degree"] = int(fields["degree"])
    tasks = [(fields, int(k), args.maxiter, args.samples) for k in [*infeasible, *others]]
    begin = time.perf_counter()
    from jaxbez.reference._batch import _worker_environment

    with (
        _worker_environment(),
        multiprocessing.get_context("spawn").Pool(args.processes) as pool,
    ):
        results = pool.map(solve_one, tasks, chunksize=1)
    wall = time.perf_counter() - begin
    for r in results:
        r["clearance_bound"] = float(bound[r["index"]])
        r["proven_infeasible"] = bool(bound[r["index"]] < 60.0)

    def summary(group):
        rows = [r for r in results if r["proven_infeasible"] == group]
        conv = [r for r in rows if r["converged"]]
        accepted = [r for r in conv if r["max_row"] <= 1e-6]
        return dict(
            runs=len(rows),
            converged=len(conv),
            converged_and_paper_feasible=len(accepted),
            verified=sum(r["verified"] for r in rows),
            certified_separation_of_accepted=sorted(
                round(r["certified_separation"], 1) for r in accepted
            ),
        )

    out = dict(
        seed=args.seed,
        runs=args.runs,
        maxiter=args.maxiter,
        samples=args.samples,
        wall_s=wall,
        proven_infeasible=summary(True),
        others=summary(False),
        results=results,
    )
    print(json.dumps({k: v for k, v in out.items() if k != "results"}, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
