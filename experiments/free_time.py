"""Free arrival time on the paper preset: each scenario chooses its duration.

For each time weight ``w`` (m^2/s^2; ``inf`` = the shortest duration),
`jaxbez.arrival.solve_free_time` chooses ``T`` in ``[200, 800] s`` (half and twice the
preset's 400 s) for ``--scenarios`` paper scenarios; the table gives the share found,
the chosen durations, the saving in ``J = E + w T`` against the preset's fixed 400 s,
the fixed-duration solves spent per scenario and the wall time against one fixed
solve of the same batch (measured in the same run).

A reference: for the first ``--reference`` scenarios, scipy's bounded Brent search
(``minimize_scalar``, ``xatol`` 1 s) over the whole range on ``J*(T)`` computed by the
SLSQP reference solver at each ``T`` (an uncertified answer counts as ``J = 1e12``),
against jaxbez's answer for ``w = --reference-weight``. A figure
(``--figure``): ``J*(T)`` of four scenarios on a 41-point grid of cold solves, with the
chosen ``T``; the chosen durations per weight.

    python experiments/free_time.py --figure docs/free_time.png  # seed 0, 64 scenarios
    python experiments/free_time.py --scenarios 256 --bench-repeats 3  # timings only
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import jaxbez
from jaxbez import arrival


def _weights(text: str) -> list[float]:
    return [float(w) for w in text.split(",")]


def _weighted_table(scen, weights, fixed):
    rows, results = [], {}
    durations = np.asarray(scen.duration)
    for w in weights:
        start = time.perf_counter()
        result = arrival.solve_free_time(scen, time_weight=w)
        seconds = time.perf_counter() - start
        verified = np.asarray(jaxbez.verify.verify(result.scenarios, result.solution.ctrl).passed)
        ok = result.found & verified
        if np.isinf(w):
            baseline = np.where(np.asarray(fixed.success), durations, np.inf)
        else:
            baseline = np.where(
                np.asarray(fixed.success), np.asarray(fixed.cost) + w * durations, np.inf
            )
        both = ok & np.isfinite(baseline)
        saving = (baseline[both] - result.objective[both]) / baseline[both]
        t = result.duration[ok]
        rows.append(
            (
                "inf (shortest)" if np.isinf(w) else f"{w:g}",
                f"{ok.sum()}/{len(ok)}",
                f"{np.percentile(t, 10):.0f} / {np.median(t):.0f} / {np.percentile(t, 90):.0f}",
                f"{100 * np.median(saving):.1f} %",
                f"{int((result.found & ~verified).sum())}",
                f"{np.median(result.solves):.0f}",
                f"{seconds:.1f}",
            )
        )
        results[w] = result
    return rows, results


def _brent_reference(scen, weight, count):
    from scipy.optimize import minimize_scalar

    from jaxbez.reference import solve_reference

    out = []
    for k in range(count):
        one = scen[k : k + 1]
        low, high = 0.5 * float(one.duration[0]), 2.0 * float(one.duration[0])
        calls = []

        def objective(t, one=one, calls=calls):
            answer = solve_reference(one.replace(duration=np.array([t]))[0])
            calls.append(t)
            return answer.cost + weight * t if answer.success else 1e12

        found = minimize_scalar(
            objective, bounds=(low, high), method="bounded", options={"xatol": 1.0}
        )
        out.append((float(found.x), float(found.fun), len(calls)))
    return out


def _figure(path, scen, results, weight):
    import matplotlib.pyplot as plt

    grid = np.linspace(200.0, 800.0, 41)
    shown = range(min(4, len(scen)))
    index = np.repeat(np.array(list(shown)), len(grid))
    fixed = jaxbez.solve(scen[index].replace(duration=np.tile(grid, len(shown))))
    j = np.where(
        np.asarray(fixed.success),
        np.asarray(fixed.cost) + weight * np.tile(grid, len(shown)),
        np.nan,
    )
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    chosen = results[weight]
    for row, k in enumerate(shown):
        (line,) = left.plot(
            grid, j[row * len(grid) : (row + 1) * len(grid)] / 1e3, label=f"scenario {k}"
        )
        left.plot(chosen.duration[k], chosen.objective[k] / 1e3, "o", color=line.get_color())
    left.set_xlabel("duration T (s)")
    left.set_ylabel(f"J*(T) = E*(T) + {weight:g} T  (1e3 m²/s)")
    left.set_title("cold solves at fixed T; dots: solve_free_time")
    left.legend(loc="upper right", fontsize=8)
    bins = np.linspace(200.0, 800.0, 31)
    for w, result in results.items():
        label = "shortest" if np.isinf(w) else f"w = {w:g} m²/s²"
        right.hist(
            result.duration[result.found], bins=bins, histtype="step", linewidth=1.6, label=label
        )
    right.axvline(400.0, color="0.5", linestyle=":", label="the preset's T")
    right.set_xlabel("chosen duration T* (s)")
    right.set_ylabel("scenarios")
    right.set_title(f"chosen durations ({len(scen)} paper scenarios)")
    right.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")


def _bench(scen, repeats):
    """Medians of ``repeats`` alternating runs: the fixed-duration solve, the weighted
    search (w = 300) and the shortest duration, each against the fixed solve of its
    repeat."""
    times = {"fixed": [], "w = 300": [], "shortest": []}
    for _ in range(repeats):
        for name, run in (
            ("fixed", lambda: jaxbez.solve(scen)),
            ("w = 300", lambda: arrival.solve_free_time(scen, time_weight=300.0)),
            ("shortest", lambda: arrival.solve_free_time(scen, time_weight=np.inf)),
        ):
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    fixed = np.asarray(times["fixed"])
    print(f"\n| run ({len(scen)} scenarios) | median wall (s) | median ratio to the fixed solve |")
    print("|---|---:|---:|")
    for name, values in times.items():
        ratio = np.median(np.asarray(values) / fixed)
        print(f"| {name} | {np.median(values):.2f} | {ratio:.1f} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--weights", type=_weights, default=[100.0, 300.0, 1000.0, np.inf])
    parser.add_argument("--reference", type=int, default=8)
    parser.add_argument("--reference-weight", type=float, default=300.0)
    parser.add_argument("--figure")
    parser.add_argument(
        "--bench-repeats",
        type=int,
        default=0,
        help="only time the fixed solve and the two searches, alternating, this many times",
    )
    args = parser.parse_args(argv)

    scen = jaxbez.scenarios.generate(args.seed, args.scenarios, "paper")
    jaxbez.solve(scen[:1])  # compiled outside the timings
    if args.bench_repeats:
        _bench(scen, args.bench_repeats)
        return
    start = time.perf_counter()
    fixed = jaxbez.solve(scen)
    fixed_seconds = time.perf_counter() - start
    print(
        f"one fixed-duration solve of the {len(scen)} scenarios: {fixed_seconds:.1f} s, "
        f"{int(np.asarray(fixed.success).sum())} certified"
    )
    rows, results = _weighted_table(scen, args.weights, fixed)
    print(
        "\n| w (m^2/s^2) | found and verified | T* 10 / 50 / 90 % (s) "
        "| median saving in J vs T = 400 s | found, not verified "
        "| solves per scenario (median) | wall (s) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        print("| " + " | ".join(row) + " |")

    if args.reference:
        w = args.reference_weight
        ours = results.get(w) or arrival.solve_free_time(scen, time_weight=w)
        print(f"\nscipy bounded Brent over [200, 800] s on SLSQP's J*(T), w = {w:g}:")
        print(
            "| scenario | jaxbez T* (s) | jaxbez J* | Brent T* (s) | Brent J* "
            "| (jaxbez - Brent) / Brent | SLSQP solves |"
        )
        print("|---:|---:|---:|---:|---:|---:|---:|")
        for k, (t, j, calls) in enumerate(_brent_reference(scen, w, args.reference)):
            ratio = (ours.objective[k] - j) / j
            print(
                f"| {k} | {ours.duration[k]:.1f} | {ours.objective[k]:.1f} | {t:.1f} | {j:.1f} | "
                f"{ratio:+.2e} | {calls} |"
            )
    if args.figure:
        _figure(args.figure, scen, results, args.reference_weight)


if __name__ == "__main__":
    main()
