"""A 10^5-scenario sweep over the final heading and ``max_accel`` of the paper preset.

12 final headings (0, 30, ..., 330 degrees) x 4 acceleration bounds (0.4, 0.6, 0.8,
1.0 m/s^2) x 2084 scenarios = 100,032 scenarios, common random numbers (every cell
has the same start points and lead positions), the default solver, in-process. The
same as::

    jaxbez sweep --grid final_heading=0,30,60,90,120,150,180,210,240,270,300,330 \\
        --grid max_accel=0.4,0.6,0.8,1.0 --per-cell 2084 --seed 1 --out out/sweep_heading_accel

Writes ``--out`` (resumable: run it again after a stop) and, with ``--docs``, the
figures and the per-cell table into ``docs/`` (``docs/sweeps.md`` discusses them).
Prints the throughput, the peak resident memory and the success against the heading
per acceleration bound.

    python experiments/sweep_heading_accel.py [--out out/sweep_heading_accel] [--docs]
"""

from __future__ import annotations

import argparse
import pathlib
import resource
import shutil
import time

import numpy as np

from jaxbez import analysis, sweep

HEADINGS = [float(h) for h in range(0, 360, 30)]
ACCELS = [0.4, 0.6, 0.8, 1.0]
SPEC = sweep.SweepSpec(grid={"final_heading": HEADINGS, "max_accel": ACCELS}, per_cell=2084, seed=1)


def figure(summary, path: pathlib.Path) -> None:
    """Success (Wilson bars) and the not-proven-infeasible share against the heading."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, accel in enumerate(ACCELS):
        rows = summary[summary["max_accel"] == accel].sort_values("final_heading")
        x, rate = rows["final_heading"].to_numpy(), 100 * rows["success_rate"].to_numpy()
        low = rows["success_rate"] - rows["success_low"]
        high = rows["success_high"] - rows["success_rate"]
        error = 100 * np.maximum(0.0, np.stack([low, high]))
        line = ax.errorbar(
            x + (k - 1.5) * 1.5,
            rate,
            yerr=error,
            fmt="o-",
            ms=3,
            capsize=2,
            label=f"max_accel {accel:g} m/s^2: verified success",
        )
        ax.plot(
            x,
            100 * (1 - rows["proven_infeasible"].to_numpy()),
            ":",
            color=line[0].get_color(),
            lw=1,
        )
    ax.axhline(
        100 * (1 - analysis.PAPER_FAILURE_RATE),
        color="k",
        lw=0.8,
        ls="--",
        label="the paper: 87.6 % (heading uniform, 0.8 m/s^2)",
    )
    ax.set_xlabel("final heading (deg; the formation offsets are +x: 0 and 180 = in trail)")
    ax.set_ylabel("scenarios (%)")
    ax.set_xticks(HEADINGS)
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower center", ncol=2)
    ax.set_title(
        f"{SPEC.total} paper scenarios: success against the final heading "
        "(dotted: not proven infeasible)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="out/sweep_heading_accel")
    parser.add_argument("--docs", action="store_true", help="copy figures and table to docs/")
    args = parser.parse_args()
    begin = time.perf_counter()
    result = sweep.run(SPEC, args.out)
    seconds = time.perf_counter() - begin
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    summary = result.summary
    solved = int(summary["successes"].sum())
    print(
        f"{SPEC.total} scenarios, {solved} verified solved; this call ran "
        f"{result.chunks_run} chunks in {seconds:.0f} s ({solved / seconds:.1f} solved/s "
        f"if it ran them all); peak RSS {peak:.0f} MiB"
    )
    for accel in ACCELS:
        rows = summary[summary["max_accel"] == accel].sort_values("final_heading")
        pooled = rows["successes"].sum() / rows["scenarios"].sum()
        infeasible = rows["proven_infeasible"].mean()
        cells = " ".join(f"{100 * r:5.1f}" for r in rows["success_rate"])
        print(
            f"max_accel {accel:.1f}: pooled {100 * pooled:5.1f} %, proven infeasible "
            f"{100 * infeasible:5.1f} %; by heading {cells}"
        )
    out = pathlib.Path(args.out)
    figure(summary, out / "success_vs_heading_by_accel.png")
    if args.docs:
        docs = pathlib.Path(__file__).resolve().parents[1] / "docs"
        shutil.copy(out / "success_vs_heading_by_accel.png", docs / "sweep_heading_by_accel.png")
        shutil.copy(out / "success_heatmap.png", docs / "sweep_heading_accel_heatmap.png")
        summary.to_csv(docs / "sweep_heading_accel_summary.csv", index=False)


if __name__ == "__main__":
    main()
