"""Sensitivities of the optimal energy, their accuracy, and a gradient-based design.

Three parts, each printing a markdown table (and the last two writing figures to
``--out``):

* ``accuracy``: ``--accuracy-runs`` paper scenarios, solved with the default config
  and with ``SolverConfig.tight()``; on each config's scenarios whose derivative code
  is ``OK``, that config's cost gradient
  (``jaxbez.sensitivity``) and ``d x*/d theta`` (``jax.jvp`` of
  ``jaxbez.optimal_free``) against central differences of tight re-solves
  warm-started from that config's optimum,
  for ``min_separation``, ``max_accel``, ``duration``, a start coordinate, a final
  coordinate and the formation spacing: median, 90th percentile and worst relative
  error;
* ``paper``: the 252 paper runs (default config): quantiles of ``d E*/d E_min``,
  ``d E*/d s_max``, ``d E*/d T`` and ``d E*/d spacing`` (the trail formation puts
  vehicle ``v`` at ``lead + v * spacing`` along x, so that derivative is
  ``sum_v v dE*/d final[v, x]``), a histogram figure, and the same against
  ``max_accel`` over a sweep;
* ``design``: each of ``--design-runs`` scenarios chooses its duration ``T`` to
  minimise ``J(T) = E*(T) + w T`` (``w`` half the scenario's ``|dE*/dT|`` at the
  preset's 400 s) by optax's Adam on the differentiable optimum, re-solving warm at
  every step; then re-solves on a grid around the answer check it.

Run::

    python experiments/sensitivity.py [--out docs] [--parts accuracy,paper,design]
"""

from __future__ import annotations

import argparse
import os

import jax
import jax.numpy as jnp
import numpy as np
import optax

import jaxbez
from jaxbez import scenarios

TIGHT = jaxbez.SolverConfig.tight()
CONFIGS = {"default": jaxbez.SolverConfig(), "tight": TIGHT}
# (name, field, how the field moves with a unit step, step)
PERTURBATIONS = [
    ("min_separation", "min_separation", lambda shape: np.ones(shape), 0.05),
    ("max_accel", "max_accel", lambda shape: np.ones(shape), 1e-4),
    ("duration", "duration", lambda shape: np.ones(shape), 0.1),
    ("start[0, x]", "start", lambda shape: _at(shape, (0, 0)), 0.5),
    ("final[1, y]", "final", lambda shape: _at(shape, (1, 1)), 0.5),
    ("spacing", "final", lambda shape: _spacing(shape), 0.5),
]


def _at(shape, index):
    out = np.zeros(shape)
    out[(slice(None), *index)] = 1.0
    return out


def _spacing(shape):
    """``d final / d spacing`` of the paper's trail formation: ``v`` along x."""
    out = np.zeros(shape)
    out[:, :, 0] = np.arange(shape[1])
    return out


def tangent(scen, field, direction):
    leaves, treedef = jax.tree.flatten(scen)
    return treedef.unflatten(
        [
            jnp.asarray(direction) if name == field else jnp.zeros_like(leaf)
            for name, leaf in zip(scenarios.FIELDS, leaves, strict=True)
        ]
    )


def along(grads, field, direction):
    """``(B,)`` the directional derivative of a Scenario-shaped gradient."""
    value = np.asarray(getattr(grads, field))
    return np.sum((value * direction).reshape(len(value), -1), axis=1)


def relative_error(ours, reference):
    ours, reference = (np.asarray(x).reshape(len(x), -1) for x in (ours, reference))
    size = np.linalg.norm(reference, axis=1)
    return np.linalg.norm(ours - reference, axis=1) / np.maximum(size, 1e-6 * size.max())


def take(tree, index):
    return jax.tree.map(lambda x: x[index], tree)


def accuracy(runs: int, configs=("default", "tight")) -> None:
    """Each config's derivatives at its own optima against central differences of tight
    re-solves warm-started from that optimum (the same local minimum), all perturbations
    in one batch."""
    scen = scenarios.generate(0, runs, "paper")
    batch, directions = [], []
    for _, field, unit, step in PERTURBATIONS:
        direction = unit(np.shape(getattr(scen, field)))
        directions.append(direction)
        for sign in (1, -1):
            batch.append(
                scen.replace(**{field: np.asarray(getattr(scen, field)) + sign * step * direction})
            )
    stacked = jax.tree.map(lambda *xs: np.concatenate(xs), *batch)
    for label in configs:
        config = CONFIGS[label]
        sol = jaxbez.solve(scen, config=config)
        again = jaxbez.solve(stacked, config=TIGHT, x0=np.tile(sol.free, (len(batch), 1, 1, 1)))
        codes = np.asarray(jaxbez.derivative_status(scen, sol, config=config))
        counts = {d.name: int((codes == d).sum()) for d in jaxbez.Derivative}
        keep = np.flatnonzero(codes == jaxbez.Derivative.OK)
        print(f"\n{label} config, {runs} scenarios; codes {counts}")
        _accuracy_table(scen, sol, config, keep, again, directions, runs)


def _accuracy_table(scen, sol, config, keep, again, directions, runs):
    grads = take(jaxbez.sensitivity(scen, sol, config=config), keep)
    point_derivative = jax.jit(
        lambda s, d: jax.jvp(lambda q: jaxbez.optimal_free(q, sol, config=config), (s,), (d,))[1]
    )
    print("| field | cost gradient: median, 90 %, worst | d x*: median, 90 %, worst | n |")
    print("|---|---|---|---:|")
    for k, ((name, field, _, step), direction) in enumerate(
        zip(PERTURBATIONS, directions, strict=True)
    ):
        plus = take(again, 2 * k * runs + keep)
        minus = take(again, (2 * k + 1) * runs + keep)
        both = np.asarray(plus.success & minus.success)
        fd_cost = (np.asarray(plus.cost) - np.asarray(minus.cost)) / (2 * step)
        fd_free = (np.asarray(plus.free) - np.asarray(minus.free)) / (2 * step)
        point = np.asarray(point_derivative(scen, tangent(scen, field, direction)))[keep]
        cost_error = relative_error(along(grads, field, direction[keep]), fd_cost)[both]
        free_error = relative_error(point, fd_free)[both]
        print(
            f"| `{name}` | "
            + ", ".join(f"{q:.1e}" for q in np.quantile(cost_error, [0.5, 0.9, 1]))
            + " | "
            + ", ".join(f"{q:.1e}" for q in np.quantile(free_error, [0.5, 0.9, 1]))
            + f" | {both.sum()} |"
        )


def sensitivities(scen, config=None):
    """``{name: (B,)}`` dE*/d field of the OK scenarios (NaN elsewhere), and the codes."""
    sol = jaxbez.solve(scen, config=config)
    grads = jaxbez.sensitivity(scen, sol, config=config)
    codes = np.asarray(jaxbez.derivative_status(scen, sol, config=config))
    shape = np.shape(scen.final)
    out = {
        "dE/dE_min (m/s)": np.asarray(grads.min_separation),
        "dE/ds_max (m s)": np.asarray(grads.max_accel),
        "dE/dT (m^2/s^2)": np.asarray(grads.duration),
        "dE/dspacing (m/s)": along(grads, "final", _spacing(shape)),
    }
    return {k: np.where(codes == 0, v, np.nan) for k, v in out.items()}, codes


def paper(out: str) -> None:
    import matplotlib.pyplot as plt

    scen = scenarios.generate(0, 252, "paper")
    values, codes = sensitivities(scen)
    print(f"\n252 paper runs: {int((codes == 0).sum())} with code OK")
    print("| d energy* / d | 10 % | median | 90 % | share > 0 |\n|---|---:|---:|---:|---:|")
    for name, v in values.items():
        v = v[np.isfinite(v)]
        q = np.quantile(v, [0.1, 0.5, 0.9])
        print(f"| {name} | {q[0]:.4g} | {q[1]:.4g} | {q[2]:.4g} | {np.mean(v > 0):.2f} |")
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.4))
    for ax, (name, v) in zip(axes, values.items(), strict=True):
        v = v[np.isfinite(v)]
        scale = max(np.quantile(np.abs(v[v != 0]), 0.1), 1e-12) if np.any(v != 0) else 1.0
        edges = np.sinh(np.linspace(*np.arcsinh(np.array([v.min(), v.max()]) / scale), 41))
        ax.hist(v, bins=edges * scale, color="tab:blue")  # bins even in asinh(value / scale)
        ax.set_xscale("symlog", linthresh=scale)
        ax.set_xlabel(name)
    axes[0].set_ylabel("paper runs")
    fig.suptitle("Sensitivities of the optimal energy over the 252 paper runs (code OK)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "sensitivity_paper.png"), dpi=120)
    accels = [0.4, 0.6, 0.8, 1.2, 1.6]
    print("\n| max_accel | OK | median dE/ds_max | median dE/dT |\n|---:|---:|---:|---:|")
    base = scenarios.generate(1, 128, "paper")
    medians = []
    for accel in accels:
        v, c = sensitivities(base.replace(max_accel=np.full(128, accel)))
        medians.append([np.nanmedian(v[k]) for k in v])
        print(f"| {accel} | {int((c == 0).sum())} | {medians[-1][1]:.4g} | {medians[-1][2]:.4g} |")
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot(accels, [m[1] for m in medians], "o-")
    ax.set_xlabel("max_accel (m/s^2)")
    ax.set_ylabel("median dE*/d max_accel")
    ax.set_yscale("symlog", linthresh=1.0)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "sensitivity_accel_sweep.png"), dpi=120)


def design(runs: int, steps: int, out: str) -> None:
    import matplotlib.pyplot as plt

    scen = scenarios.generate(2, runs, "paper")
    sol = jaxbez.solve(scen, config=TIGHT)
    codes = np.asarray(jaxbez.derivative_status(scen, sol, config=TIGHT))
    keep = np.flatnonzero(codes == 0)
    scen, sol = scen[keep], take(sol, keep)
    weight = 0.5 * np.abs(np.asarray(jaxbez.sensitivity(scen, sol, config=TIGHT).duration))
    duration = jnp.asarray(scen.duration)
    # Adam with steps of ~20 s for half the run, then cosine-decayed to 0, so that the
    # answer settles instead of circling the optimum.
    schedule = optax.join_schedules(
        [optax.constant_schedule(20.0), optax.cosine_decay_schedule(20.0, steps - steps // 2)],
        [steps // 2],
    )
    optimiser = optax.adam(learning_rate=schedule)
    state = optimiser.init(duration)
    history = []
    for _ in range(steps):
        current = scen.replace(duration=np.asarray(duration))
        sol = jaxbez.solve(current, config=TIGHT, x0=sol.free)
        grad = jaxbez.sensitivity(current, sol, config=TIGHT).duration + weight
        objective = np.asarray(sol.cost) + weight * np.asarray(duration)
        history.append(objective)
        grad = jnp.where(jnp.isfinite(grad), grad, 0.0)  # a failed re-solve holds still
        updates, state = optimiser.update(grad, state)
        duration = optax.apply_updates(duration, updates)
    found = np.asarray(duration)
    offsets = np.array([-10.0, -5.0, -2.0, 0.0, 2.0, 5.0, 10.0])
    grid = [scen.replace(duration=found + off) for off in offsets]
    stacked = jax.tree.map(lambda *xs: np.concatenate(xs), *grid)
    checked = jaxbez.solve(stacked, config=TIGHT, x0=np.tile(sol.free, (len(offsets), 1, 1, 1)))
    values = (
        np.asarray(checked.cost) + np.tile(weight, len(offsets)) * np.asarray(stacked.duration)
    ).reshape(len(offsets), -1)
    ok = np.asarray(checked.success).reshape(len(offsets), -1).all(axis=0)
    best = offsets[np.argmin(values, axis=0)]
    print(f"\ndesign: {len(keep)} scenarios, {steps} Adam steps on T (20 s, then cosine-decayed)")
    print("| run | T* (s) | dJ/dT at T* | J(T*) | best of T* + (-10 .. 10 s) | re-solves |")
    print("|---:|---:|---:|---:|---:|---|")
    for b in range(len(keep)):
        lower = values[3, b] - values[:, b].min()
        status = "certified" if ok[b] else "a re-solve failed"
        print(
            f"| {keep[b]} | {found[b]:.1f} | {float(grad[b]):.3g} | {values[3, b]:.7g} | "
            f"{best[b]:+.0f} s ({lower:.3g} lower) | {status} |"
        )
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    history = np.array(history)
    axes[0].plot((history - history[-1]) / np.abs(history[-1]), alpha=0.7)
    axes[0].set_yscale("symlog", linthresh=1e-6)
    axes[0].set_xlabel("Adam step")
    axes[0].set_ylabel("(J - J_final) / J_final")
    for b in range(min(len(keep), 6)):
        axes[1].plot(found[b] + offsets, values[:, b] / values[3, b], "o-", label=f"run {keep[b]}")
    axes[1].set_xlabel("duration T (s), re-solved")
    axes[1].set_ylabel("J(T) / J(T*)")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "sensitivity_design.png"), dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="docs")
    parser.add_argument("--parts", default="accuracy,paper,design")
    parser.add_argument("--accuracy-runs", type=int, default=48)
    parser.add_argument("--design-runs", type=int, default=8)
    parser.add_argument("--design-steps", type=int, default=80)
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    parts = args.parts.split(",")
    if "accuracy" in parts:
        accuracy(args.accuracy_runs)
    if "paper" in parts:
        paper(args.out)
    if "design" in parts:
        design(args.design_runs, args.design_steps, args.out)


if __name__ == "__main__":
    main()
