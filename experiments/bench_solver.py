"""Benchmark of jaxbez.solve: throughput, compile time, memory, success.

On the ``paper`` preset (``scenarios.generate(seed, B, "paper")``), for each batch
size B solved by one ``jaxbez.solve`` call with ``batch_size=B`` (B lanes), and for
the ``--pooled`` runs (more scenarios than lanes: continuous batching): the compile
time (a first call on NaN scenarios of the same shapes, which compiles everything
and stops at once, and the repair's check), scenarios
per second after compilation (median of ``--repeats`` runs; one run for B >= 4096),
the process's peak RSS so far, the certified success rate, median inner/outer
iterations and the status counts.

IPOPT (CasADi, exact Hessian: :func:`jaxbez.reference.solve_ipopt`), in the same
run on the first ``--ipopt`` scenarios: its throughput, verified success, median
iterations and objective against jaxbez's, beside SLSQP's.

Baseline, in the same run on the first ``--slsqp`` scenarios: a plain
per-scenario ``scipy.optimize.minimize(method="SLSQP")`` loop over the same
scaled objective and constraints (``jaxbez.solver.rows``, separation by
the cold local distance), with jit-compiled JAX gradients and Jacobians, and the
same certified check of its answers. Reported: its throughput, success rate, and
the median relative objective difference on the scenarios both solve.

Usage:
    python experiments/bench_solver.py [--batches 64,256,1024,4096] [--repeats 3]
        [--slsqp 64] [--json docs/solver_benchmark.json] [--plot docs/solver_benchmark.png]
    python experiments/bench_solver.py --batches "" --pooled 100000@256 --slsqp 0
        (throughput rows only: no baseline, no plot)
"""

from __future__ import annotations

import argparse
import collections
import itertools
import json
import platform
import resource
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxbez  # noqa: F401  (float64)
from jaxbez import problem, scenarios, solver
from jaxbez._threads import Executor
from jaxbez.reference import solve_reference
from jaxbez.solver import SolverConfig, Status
from jaxbez.solver import _pool as pool


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def invalid_batch(scen):
    """The same shapes with NaN data: every instance stops at once (INVALID_INPUT)."""
    leaves, treedef = jax.tree.flatten(scen)
    leaves[0] = jnp.full_like(leaves[0], jnp.nan)  # leaf 0 is `start`
    return jax.tree.unflatten(treedef, leaves)


def bench_batch(
    size: int, lanes: int, repeats: int, seed: int, method: str = "augmented-lagrangian"
):
    """One batch size (``lanes`` lanes) with one method: ``(row, solution)``."""
    config = SolverConfig(batch_size=lanes, method=method)
    scen = scenarios.generate(seed, size, "paper")
    # Compile time: a first call on NaN scenarios of the same shapes compiles every
    # function and then stops at once (all INVALID_INPUT).
    start = time.perf_counter()
    jax.block_until_ready(solver.solve(invalid_batch(scen), config=config))
    # The repair's cold check runs on lanes that stopped CONVERGED, which NaN instances
    # never do: compile it here too, on the chunk shape the pool uses.
    chunk = min(pool.CHECK_CHUNK, lanes, size)
    x0 = np.asarray(problem.initial_guess(scen[:chunk]))
    z = np.zeros((chunk, x0[0].size))
    with Executor() as executor:
        pool.check_lanes(z, x0, scen[:chunk], np.ones(chunk, bool), config, executor)
    compile_s = time.perf_counter() - start
    times = []
    for _ in range(1 if size >= 4096 else repeats):  # one run of the largest
        start = time.perf_counter()
        out = jax.block_until_ready(solver.solve(scen, config=config))
        times.append(time.perf_counter() - start)
    solution = dict(
        success=np.asarray(out.success),
        energy=np.asarray(out.energy),
        status=np.asarray(out.status),
        inner=np.asarray(out.inner_iterations),
        outer=np.asarray(out.outer_iterations),
        evaluations=np.asarray(out.function_evaluations),
        cost=np.asarray(out.cost),
    )
    median = statistics.median(times)
    status = collections.Counter(Status(int(s)).name for s in solution["status"])
    success = solution["success"]
    attempted = solution["status"] != int(Status.INFEASIBLE)
    iterations = solution["inner"][attempted]
    row = dict(
        method=method,
        mean_inner_attempted=float(iterations.mean()),
        inner_quartiles=[float(q) for q in np.percentile(iterations, [25, 50, 75])],
        us_per_instance_iteration=1e6 * median / max(int(solution["inner"].sum()), 1),
        batch=size,
        lanes=config.lanes,
        compile_s=compile_s,
        solve_s=median,
        runs=len(times),
        scenarios_per_s=size / median,
        solved_per_s=success.sum() / median,
        success_rate=float(success.mean()),
        peak_rss_mib=peak_rss_mib(),
        median_inner=float(np.median(solution["inner"])),
        median_outer=float(np.median(solution["outer"])),
        median_evaluations=float(np.median(solution["evaluations"])),
        status=dict(status),
    )
    return row, solution


def reference_loop(scen, config: SolverConfig, method: str = "SLSQP"):
    """One :func:`jaxbez.reference.solve_reference` per scenario, in this process.

    SLSQP with ``maxiter=500, ftol=1e-10``; IPOPT (CasADi, exact Hessian) with its
    defaults. The first call compiles (JAX, and IPOPT's CasADi problem): it runs
    once outside the timing.
    """
    solve_reference(scen[0], method=method, config=config, maxiter=1)
    results = [
        solve_reference(scen[k], method=method, config=config) for k in range(scen.batch_shape[0])
    ]
    return dict(
        energy=np.array([r.energy for r in results]),
        success=np.array([r.success for r in results]),
        iterations=np.array([r.iterations for r in results]),
        times=np.array([r.time_s for r in results]),
    )


def compare_ipopt(count: int, seed: int, ours: dict, slsqp: dict, slsqp_rate: float) -> dict:
    """The IPOPT loop on the first ``count`` scenarios, beside SLSQP and jaxbez (same run)."""
    scen = scenarios.generate(seed, count, "paper")
    ipopt = reference_loop(scen, SolverConfig(), "ipopt")
    rate = count / ipopt["times"].sum()
    jax_ok, slsqp_ok = ours["success"][:count], slsqp["success"][:count]
    both = ipopt["success"] & jax_ok
    rel = (ours["energy"][:count][both] - ipopt["energy"][both]) / ipopt["energy"][both]
    row = dict(
        scenarios=count,
        ipopt_s=float(ipopt["times"].sum()),
        ipopt_scenarios_per_s=rate,
        ipopt_solved_per_s=float(ipopt["success"].sum() / ipopt["times"].sum()),
        ipopt_success_rate=float(ipopt["success"].mean()),
        slsqp_success_rate_same=float(slsqp_ok.mean()),
        jax_success_rate_same=float(jax_ok.mean()),
        ipopt_median_iterations=float(np.median(ipopt["iterations"])),
        ipopt_over_slsqp_speed=rate / slsqp_rate,
        both_jax=int(both.sum()),
        median_rel_objective_jax=float(np.median(rel)) if both.any() else float("nan"),
        median_abs_rel_objective_jax=float(np.median(np.abs(rel))) if both.any() else float("nan"),
    )
    print(
        f"IPOPT loop on {count}: {row['ipopt_s']:.1f} s, {rate:.2f} scen/s "
        f"({row['ipopt_solved_per_s']:.2f} verified-solved/s), success "
        f"{row['ipopt_success_rate']:.3f} (SLSQP {row['slsqp_success_rate_same']:.3f}, jax "
        f"{row['jax_success_rate_same']:.3f}), median iterations "
        f"{row['ipopt_median_iterations']:.0f}, "
        f"speed vs SLSQP {row['ipopt_over_slsqp_speed']:.2f}x, "
        f"median |rel. objective| jax vs IPOPT {row['median_abs_rel_objective_jax']:.2e}",
        flush=True,
    )
    return row


def compare_methods(by_method: dict, methods: list[str]) -> list[dict]:
    """Each method against the first, batch by batch (the same scenarios)."""
    out = []
    for (size, lanes), results in by_method.items():
        base_row, base = results[methods[0]]
        for method in methods[1:]:
            row, new = results[method]
            both = base["success"] & new["success"]
            rel = (new["cost"][both] - base["cost"][both]) / base["cost"][both]
            item = dict(
                batch=size,
                lanes=lanes,
                method=method,
                baseline=methods[0],
                throughput_ratio=row["scenarios_per_s"] / base_row["scenarios_per_s"],
                solved_per_s_ratio=row["solved_per_s"] / base_row["solved_per_s"],
                successes=int(new["success"].sum()),
                baseline_successes=int(base["success"].sum()),
                common=int(both.sum()),
                median_rel_cost=float(np.median(rel)),
                p90_rel_cost=float(np.percentile(rel, 90)),
                median_abs_rel_cost=float(np.median(np.abs(rel))),
            )
            out.append(item)
            print(
                f"{method} vs {methods[0]} B={size} lanes={lanes}: throughput x"
                f"{item['throughput_ratio']:.2f}, verified-solved/s "
                f"x{item['solved_per_s_ratio']:.2f}, "
                f"successes {item['successes']} vs {item['baseline_successes']}, cost on "
                f"{item['common']} common: median rel {item['median_rel_cost']:.1e}, p90 "
                f"{item['p90_rel_cost']:.1e}, median |rel| {item['median_abs_rel_cost']:.1e}",
                flush=True,
            )
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batches", default="64,256,1024,4096")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--pooled",
        default="1024@256,4096@256,16384@256",
        help="SIZE@LANES runs: more scenarios than lanes",
    )
    parser.add_argument(
        "--slsqp", type=int, default=64, help="scenarios for the SLSQP loop (0: none)"
    )
    parser.add_argument(
        "--ipopt",
        type=int,
        default=64,
        help="scenarios for the IPOPT loop (CasADi; the first of the SLSQP ones; 0: none)",
    )
    parser.add_argument(
        "--method",
        default="augmented-lagrangian",
        help="methods, comma-separated: each runs every batch; the first is the "
        "baseline of the comparison (e.g. augmented-lagrangian,sqp)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    parser.add_argument("--plot", default=None)
    args = parser.parse_args()
    sizes = [int(b) for b in args.batches.split(",") if b]
    print(
        f"machine: {platform.processor() or platform.machine()}, "
        f"{jax.device_count()} x {jax.devices()[0].platform}, jax {jax.__version__}"
    )

    rows, by_size = [], {}
    runs = [(size, size) for size in sizes] + [
        (int(size), int(lanes))
        for size, lanes in (pair.split("@") for pair in args.pooled.split(",") if pair)
    ]
    methods = args.method.split(",")
    by_method = collections.defaultdict(dict)
    for (size, lanes), method in itertools.product(runs, methods):
        row, solution = bench_batch(size, lanes, args.repeats, args.seed, method)
        rows.append(row)
        by_method[size, lanes][method] = (row, solution)
        if lanes == size and method == methods[0]:
            by_size[size] = solution
        print(
            f"{method:12s} B={size:6d} lanes={row['lanes']:5d}  compile {row['compile_s']:6.1f} s  "
            f"solve {row['solve_s']:8.2f} s  "
            f"{row['scenarios_per_s']:7.1f} scen/s  {row['solved_per_s']:7.1f} solved/s  "
            f"success {row['success_rate']:.3f}  inner {row['median_inner']:.0f}  "
            f"outer {row['median_outer']:.0f}  peak RSS {row['peak_rss_mib']:.0f} MiB  "
            f"mean inner (attempted) {row['mean_inner_attempted']:.1f} "
            f"quartiles {row['inner_quartiles']}  "
            f"{row['us_per_instance_iteration']:.1f} us/instance-iteration  {row['status']}",
            flush=True,
        )
    comparisons = compare_methods(by_method, methods)

    if args.json and not args.slsqp:  # --slsqp 0: throughput rows only
        with open(args.json, "w") as handle:
            json.dump(dict(batches=rows, slsqp=None, methods=comparisons), handle, indent=1)
    if not args.slsqp:
        return
    # SLSQP baseline on the first --slsqp scenarios (the same scenarios as the
    # first rows of every batch: generate() is prefix-stable for a seed).
    count = args.slsqp
    if not any(size >= count for size in sizes):
        raise SystemExit(f"--slsqp {count} needs a --batches size of at least {count}.")
    scen = scenarios.generate(args.seed, count, "paper")
    reference = reference_loop(scen, SolverConfig())
    base = next(size for size in sizes if size >= count)
    ours = {name: value[:count] for name, value in by_size[base].items()}
    both = reference["success"] & ours["success"]
    rel = (ours["energy"][both] - reference["energy"][both]) / reference["energy"][both]
    slsqp_rate = count / reference["times"].sum()
    best = max(rows, key=lambda r: r["solved_per_s"])
    baseline = dict(
        scenarios=count,
        slsqp_s=float(reference["times"].sum()),
        slsqp_scenarios_per_s=slsqp_rate,
        slsqp_success_rate=float(reference["success"].mean()),
        jax_success_rate_same=float(ours["success"].mean()),
        both=int(both.sum()),
        only_jax=int((ours["success"] & ~reference["success"]).sum()),
        only_slsqp=int((reference["success"] & ~ours["success"]).sum()),
        median_rel_objective=float(np.median(rel)) if both.any() else float("nan"),
        median_abs_rel_objective=float(np.median(np.abs(rel))) if both.any() else float("nan"),
        slsqp_median_iterations=float(np.median(reference["iterations"])),
        speedup_best=best["scenarios_per_s"] / slsqp_rate,
        best_batch=best["batch"],
        best_lanes=best["lanes"],
    )
    print(
        f"SLSQP loop on {count}: {baseline['slsqp_s']:.1f} s, {slsqp_rate:.2f} scen/s, "
        f"success {baseline['slsqp_success_rate']:.3f} (jax {baseline['jax_success_rate_same']:.3f}"
        f" on the same), both {baseline['both']}, only jax {baseline['only_jax']}, only SLSQP "
        f"{baseline['only_slsqp']}, median rel. objective (jax - slsqp)/slsqp "
        f"{baseline['median_rel_objective']:.2e} (|.| {baseline['median_abs_rel_objective']:.2e}),"
        f" speed-up at B={best['batch']}: {baseline['speedup_best']:.1f}x",
        flush=True,
    )
    ipopt = None
    if args.ipopt:
        if args.ipopt > count:
            raise SystemExit(f"--ipopt {args.ipopt} must not exceed --slsqp {count}.")
        ipopt = compare_ipopt(args.ipopt, args.seed, ours, reference, slsqp_rate)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(
                dict(batches=rows, slsqp=baseline, ipopt=ipopt, methods=comparisons),
                handle,
                indent=1,
            )
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        one = [r for r in rows if r["lanes"] == r["batch"]]
        batch = [r["batch"] for r in one]
        ax.loglog(batch, [r["scenarios_per_s"] for r in one], "o-", label="jaxbez.solve")
        ax.loglog(batch, [r["solved_per_s"] for r in one], "s--", label="jaxbez.solve, solved")
        pooled = collections.defaultdict(list)
        for r in rows:
            if r["lanes"] != r["batch"]:
                pooled[r["lanes"]].append(r)
        for k, (lanes, group) in enumerate(sorted(pooled.items())):
            group.sort(key=lambda r: r["batch"])
            sizes_on = [r["batch"] for r in group]
            ax.loglog(
                sizes_on,
                [r["scenarios_per_s"] for r in group],
                "^-",
                color=f"C{k + 2}",
                label=f"on {lanes} lanes (continuous batching)",
            )
            ax.loglog(
                sizes_on,
                [r["solved_per_s"] for r in group],
                "v--",
                color=f"C{k + 2}",
                label=f"on {lanes} lanes, solved",
            )
        ax.axhline(slsqp_rate, color="k", ls=":", label="scipy SLSQP loop")
        if ipopt is not None:
            ax.axhline(
                ipopt["ipopt_scenarios_per_s"],
                color="k",
                ls="--",
                lw=0.8,
                label="CasADi IPOPT loop",
            )
        ax.axhline(1000.0, color="r", ls="-.", lw=0.8, label="target: 1000 solved/s")
        ax.set_xlabel("batch size (paper preset scenarios)")
        ax.set_ylabel("scenarios per second (2-core CPU)")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)


if __name__ == "__main__":
    main()
