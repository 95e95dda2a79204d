"""How much of the planned separation a realistic wind eats, and what E_min to plan.

The `paper` preset's certified plans are flown by `jaxbez.dynamics.fly` (the default
autopilot and airframe) in a mean wind of speed W from a random direction per scenario,
with Dryden turbulence of the same wind speed at 20 ft (MIL-F-8785C, low altitude), for
W = 0, 5, 10, 15 m/s. Per wind: the distribution of the loss (planned less flown
separation, per scenario and draw), the share of flights that keep E_min = 60 m, and the
99th percentile of the loss, which gives the E_min to plan for a 99 % chance of keeping
60 m in flight: 60 m plus that loss. That assumes the loss does not grow with the planned
E_min; the script checks it by planning with that E_min, flying again with fresh draws
and counting the flights that keep 60 m.

    python experiments/flown_separation.py [--scenarios 64] [--draws 16] [--step 0.2]

Writes ``docs/flown_separation.json`` and the figures ``docs/flown_separation.png``
(the flown against the planned separation) and ``docs/flown_paths.png`` (one scenario's
planned and flown paths).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxbez  # noqa: E402
from jaxbez import dynamics, plotting, scenarios  # noqa: E402

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"


def winds(total, speed, seed):
    """Horizontal mean winds of ``speed`` (m/s) from a random direction per scenario."""
    angle = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, total)
    return speed * np.stack([np.cos(angle), np.sin(angle), np.zeros(total)], -1)


def fly(scen, solution, speed, draws, seed, step, altitude, **options):
    return dynamics.fly(
        scen,
        solution,
        wind=winds(scen.batch_shape[0], speed, seed),
        turbulence=float(speed) if speed > 0 else None,
        altitude=altitude,
        draws=draws,
        seed=seed,
        step=step,
        **options,
    )


def table(results) -> str:
    """The study's markdown table (docs/dynamics.md)."""
    lines = [
        "| wind (m/s) | flights | kept 60 m | loss median / p90 / p99 (m) "
        "| largest deviation, median (m) | airspeed < 10 m/s | planned E_min: certified plans, "
        "kept 60 m |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in results:
        replans = "; ".join(
            f"{r['e_min']:.0f} m: {r['certified']}"
            + ("" if r["kept_share"] is None else f", {100 * r['kept_share']:.1f} %")
            for r in row["replanned"]
        )
        lines.append(
            f"| {row['wind']:g} | {row['flights']} | {100 * row['kept_share']:.1f} % "
            f"| {row['loss_median']:.1f} / {row['loss_q90']:.1f} / {row['loss_q99']:.1f} "
            f"| {row['max_deviation_median']:.1f} | {100 * row['below_10_m_s']:.0f} % "
            f"| {replans or '-'} |"
        )
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=64)
    parser.add_argument("--draws", type=int, default=16)
    parser.add_argument("--step", type=float, default=0.2)
    parser.add_argument("--altitude", type=float, default=100.0, help="m above ground")
    parser.add_argument("--winds", default="0,5,10,15", help="mean wind speeds (m/s)")
    parser.add_argument("--attempts", type=int, default=3, help="re-plans per wind, at most")
    args = parser.parse_args()
    speeds = [float(w) for w in args.winds.split(",")]

    scen = scenarios.generate(0, args.scenarios, "paper")
    solution = jaxbez.solve(scen)
    ok = np.asarray(solution.success)
    print(f"{ok.sum()} of {ok.size} plans certified")
    scen, solution = scen[np.flatnonzero(ok)], solution[np.flatnonzero(ok)]
    e_min = float(scen.min_separation[0])
    results, flown_by_wind = [], {}
    for k, speed in enumerate(speeds):
        start = time.perf_counter()
        draws = args.draws if speed > 0 else 1  # calm air: every draw is the same flight
        flight = fly(scen, solution, speed, draws, 10 + k, args.step, args.altitude)
        loss = (flight.planned_distance.min(1)[:, None] - flight.flown_separation).ravel()
        q99 = float(np.quantile(loss, 0.99))
        row = {
            "wind": speed,
            "flights": int(loss.size),
            "kept_share": float(flight.kept.mean()),
            "loss_median": float(np.median(loss)),
            "loss_q90": float(np.quantile(loss, 0.90)),
            "loss_q99": q99,
            "max_deviation_median": float(np.median(flight.max_deviation)),
            "saturated_mean": float(flight.saturated.mean()),
            "below_10_m_s": float((flight.min_airspeed < 10.0).mean()),
            "plan_e_min_for_99": e_min + max(q99, 0.0),
            "certified": int(solution.num_scenarios),
            "seconds": time.perf_counter() - start,
        }
        flown_by_wind[f"flown, {speed:g} m/s"] = flight.flown_separation
        # The check: plan with that E_min, fly with fresh draws and count the flights
        # that keep the original E_min; while fewer than 99 % do, widen the plan by the
        # shortfall of the flights' 1 % quantile and try again.
        plan, row["replanned"] = row["plan_e_min_for_99"], []
        for attempt in range(args.attempts if speed > 0 and q99 > 0 else 0):
            wider = scen.replace(min_separation=np.full(scen.batch_shape, plan))
            replanned = jaxbez.solve(wider)
            good = np.flatnonzero(np.asarray(replanned.success))
            if good.size == 0:  # no scenario can be planned that far apart
                row["replanned"].append({"e_min": plan, "certified": 0, "kept_share": None})
                break
            seed = 100 + 10 * k + attempt
            again = fly(wider[good], replanned[good], speed, draws, seed, args.step, args.altitude)
            flown = again.flown_separation.ravel()
            share = float((flown >= e_min).mean())
            row["replanned"].append(
                {"e_min": plan, "certified": int(good.size), "kept_share": share}
            )
            print(json.dumps(row["replanned"][-1]))
            if share >= 0.99:
                break
            plan += e_min - float(np.quantile(flown, 0.01))
        results.append(row)
        print(json.dumps(row))
    (DOCS / "flown_separation.json").write_text(json.dumps(results, indent=1) + "\n")
    print(table(results))

    ax = plotting.plot_flown_separation(
        {k: v for k, v in flown_by_wind.items() if not k.startswith("flown, 0 ")},
        flight.planned_distance.min(1),
        e_min,
    )
    ax.set_title(f"paper preset, {solution.num_scenarios} certified plans, {args.draws} draws")
    ax.figure.savefig(DOCS / "flown_separation.png", dpi=120, bbox_inches="tight")
    plt.close(ax.figure)

    # One scenario's flights: the whole paths, and a close-up of the closest pair's
    # closest points.
    one = fly(scen[:1], solution[:1], 10.0, 4, 7, args.step, args.altitude, keep_trajectories=True)
    fig, (whole, close) = plt.subplots(1, 2, figsize=(12, 5))
    plotting.plot_flights(solution.ctrl[0], one.trajectory.position[0], ax=whole)
    plotting.plot_flights(solution.ctrl[0], one.trajectory.position[0], ax=close)
    i, j = jaxbez.distance.pair_indices(scen.num_vehicles)
    pair = int(np.argmin(one.planned_distance[0]))
    found = jaxbez.distance.min_distance(solution.ctrl[0, i[pair]], solution.ctrl[0, j[pair]])
    centre = np.asarray(jaxbez.bezier.evaluate(solution.ctrl[0, i[pair]], found.s[None]))[0]
    close.set_xlim(centre[0] - 400, centre[0] + 400)
    close.set_ylim(centre[1] - 400, centre[1] + 400)
    close.get_legend().remove()
    whole.set_title("planned (dashed) and flown paths, 10 m/s wind, 4 draws")
    close.set_title(f"around the closest points of vehicles {i[pair]} and {j[pair]}")
    fig.savefig(DOCS / "flown_paths.png", dpi=120, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    main()
