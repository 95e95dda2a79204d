"""Command line: ``jaxbez paper`` (the paper's experiment), ``jaxbez sweep``, ``jaxbez demo``.

Argument parsing only; the work is done by library functions.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import signal
import sys
import time

import jaxbez
from jaxbez._cache import enable_by_default
from jaxbez._checks import check_output_directory


def _demo(args: argparse.Namespace) -> int:
    """Evaluates, subdivides and bounds a few random curves; writes ``demo.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import jax
    import matplotlib.pyplot as plt
    import numpy as np

    from jaxbez import bezier, plotting

    key = jax.random.key(args.seed)
    # Three degree-5 paths of about 6 km in the plane, flown in T = 400 s.
    start = jax.random.uniform(key, (3, 1, 2), minval=-3000.0, maxval=3000.0)
    offsets = np.linspace(0.0, 1.0, 6)[None, :, None] * np.array([6000.0, 0.0])
    wiggle = 800.0 * jax.random.normal(jax.random.fold_in(key, 1), (3, 6, 2))
    ctrl = np.asarray(start + offsets + wiggle.at[:, [0, -1]].set(0.0))
    duration = 400.0

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 5))
    for k, curve in enumerate(ctrl):
        plotting.plot_curve(curve, ax=left, label=f"path {k + 1}")
    pieces = np.asarray(bezier.subdivide(ctrl[0], 2))
    for piece in pieces:
        left.plot(piece[:, 0], piece[:, 1], "k.:", lw=0.8, ms=3)
    left.set_title("degree-5 paths, control polygons, depth-2 subdivision of path 1")
    plotting.plot_speed_bounds(ctrl[0], duration, depth=3, ax=right)
    right.set_title("path 1: speed and its certified enclosure (depth 3)")

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out / "demo.png", dpi=120)
    lengths = np.asarray(bezier.arc_length(ctrl))
    energies = np.asarray(bezier.energy(ctrl, duration))
    for k in range(len(ctrl)):
        print(f"path {k + 1}: length {lengths[k]:9.1f} m, energy {energies[k]:10.1f} m^2/s")
    print(f"wrote {out / 'demo.png'}")
    return 0


def _paper(args: argparse.Namespace) -> int:
    """The paper's experiment: solve, compare, analyse, write report and files."""
    from jaxbez.paper import PaperConfig, run_paper, write_outputs
    from jaxbez.reference import METHODS

    names = {m.lower(): m for m in METHODS}
    chosen = [] if args.reference.lower() == "none" else args.reference.lower().split(",")
    unknown = [m for m in chosen if m not in names]
    if unknown:
        print(
            f"jaxbez paper: unknown reference {unknown}; choose from {', '.join(names)} or none.",
            file=sys.stderr,
        )
        return 2
    try:
        config = PaperConfig(
            runs=args.runs,
            seed=args.seed,
            preset=args.preset,
            references=tuple(names[m] for m in chosen),
            starts=args.starts,
            restart_starts=args.restart_starts,
            processes=args.processes,
            progress=not args.quiet,
        )
        check_output_directory(args.out)  # before minutes of solving, not after
    except ValueError as error:
        print(f"jaxbez paper: {error}", file=sys.stderr)
        return 2
    result = run_paper(config)
    if config.progress:
        print(f"[jaxbez paper] writing {args.out}", flush=True)
    begin = time.perf_counter()
    write_outputs(args.out, result)
    if config.progress:
        print(
            f"[jaxbez paper] done: {result.wall_s:.0f} s to compute, "
            f"{time.perf_counter() - begin:.0f} s to write; "
            f"report: {pathlib.Path(args.out) / 'report.md'}",
            flush=True,
        )
    return 0


def _literal(text: str):
    """A TOML literal (``0.5``, ``true``, ``"x"``) or, failing that, the text itself."""
    import tomllib

    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text


def _pairs(items, option: str) -> dict[str, str]:
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"{option} takes NAME=VALUE; got {item!r}.")
        if name in out:
            raise ValueError(f"{option} {name} is given twice.")
        out[name.strip()] = value.strip()
    return out


def _sweep_spec(args: argparse.Namespace):
    """The [`jaxbez.sweep.SweepSpec`][] of the command line (or of ``--spec``)."""
    from jaxbez.solver import SolverConfig
    from jaxbez.sweep import SweepSpec, load_spec

    defining = [
        args.grid,
        args.range,
        args.set,
        args.solver,
        args.points,
        args.per_cell,
        args.seed,
        args.seeds,
        args.sampling,
        args.chunk_size,
        args.scenarios,
        args.sensitivities or None,
        args.store_paths or None,
    ]
    if args.spec is not None:
        if any(x is not None for x in defining) or args.preset != "paper":
            raise ValueError("--spec gives the whole sweep; drop the other sweep options.")
        return load_spec(args.spec)
    grid = {
        k: [_literal(x) for x in v.split(",")] if v else []
        for k, v in _pairs(args.grid, "--grid").items()
    }
    ranges = {}
    for name, value in _pairs(args.range, "--range").items():
        low, sep, high = value.partition(":")
        if not sep:
            raise ValueError(f"--range {name} takes LOW:HIGH; got {value!r}.")
        ranges[name] = [_literal(low), _literal(high)]
    overrides = {k: _literal(v) for k, v in _pairs(args.set, "--set").items()}
    solver = {k: _literal(v) for k, v in _pairs(args.solver, "--solver").items()}
    options = dict(
        per_cell=args.per_cell,
        seed=args.seed,
        seeds=args.seeds,
        sampling=args.sampling,
        num_points=args.points,
        chunk_size=args.chunk_size,
        scenarios=args.scenarios,
    )
    return SweepSpec(
        preset=args.preset,
        grid=grid,
        ranges=ranges,
        overrides=overrides,
        solver=SolverConfig.from_document(solver),
        sensitivities=args.sensitivities,
        store_paths=args.store_paths,
        **{k: v for k, v in options.items() if v is not None},
    )


def _sweep(args: argparse.Namespace) -> int:
    """A sweep over scenario parameters: ``jaxbez.sweep.run`` into ``--out``."""
    from jaxbez import sweep

    try:
        spec = _sweep_spec(args)
        check_output_directory(args.out)
    except (ValueError, TypeError, OSError) as error:
        print(f"jaxbez sweep: {error}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(
            f"[jaxbez sweep] {spec.num_cells} cells x {spec.per_cell} scenarios = "
            f"{spec.total} in {spec.num_chunks} chunks -> {args.out}",
            flush=True,
        )
    try:
        result = sweep.run(
            spec,
            args.out,
            executor=args.executor,
            workers=args.workers,
            address=args.address,
            progress=not args.quiet,
            figures=not args.no_figures,
        )
    except ValueError as error:
        print(f"jaxbez sweep: {error}", file=sys.stderr)
        return 2
    except sweep.SweepInterrupted as stopped:
        # The process is ending with the stop's code: a repeat of the signal while it
        # shuts down (the sweep's handlers are gone) must not kill it with another one.
        for name in sweep.EXIT_CODES:
            signal.signal(getattr(signal, name), signal.SIG_IGN)
        print(f"jaxbez sweep: {stopped}", file=sys.stderr, flush=True)
        if stopped.dropped:  # threads may still be inside a compiled call: no shutdown
            sys.stdout.flush()
            os._exit(stopped.exit_code)
        return stopped.exit_code
    except KeyboardInterrupt:
        return 130
    solved = int(result.summary["successes"].sum())
    print(  # the one line --quiet keeps
        f"[jaxbez sweep] done: {solved} of {spec.total} verified solved; "
        f"{result.chunks_run} chunks run in {result.seconds:.0f} s; "
        f"{pathlib.Path(args.out) / 'summary.csv'}",
        flush=True,
    )
    return 0


def _add_paper(commands) -> None:
    """``jaxbez paper``: the paper's experiment."""
    paper = commands.add_parser(
        "paper",
        help="the paper's experiment: 252 runs, JAX vs scipy, failure analysis",
        description="Solves the paper's random scenarios with jaxbez.solve and a scipy "
        "reference, verifies every path, explains every failure, and writes report.md, "
        "results.csv, paths_<solver>.npz and figures into --out.",
    )
    paper.add_argument("--runs", type=int, default=252, help="scenarios (default: 252)")
    paper.add_argument("--seed", type=int, default=0, help="scenario seed (default: 0)")
    paper.add_argument("--out", default="out/paper", help="output folder (default: out/paper)")
    paper.add_argument(
        "--reference",
        default="slsqp",
        help="comma-separated references: slsqp, trust-constr, ipopt (CasADi: pip install "
        "'jaxbez[ipopt]'), or none (default: slsqp)",
    )
    paper.add_argument("--starts", type=int, default=1, help="JAX starts per run (default: 1)")
    paper.add_argument(
        "--restart-starts",
        type=int,
        default=8,
        help="starts of the restart of failed runs, 0 for none (default: 8)",
    )
    paper.add_argument("--preset", default="paper", help="scenario preset (default: paper)")
    paper.add_argument(
        "--processes", type=int, default=None, help="scipy worker processes (default: all cores)"
    )
    paper.add_argument("--quiet", action="store_true", help="no progress bars")
    paper.set_defaults(run=_paper)


def _add_sweep(commands) -> None:
    """``jaxbez sweep``: a sweep over scenario parameters."""
    sweep = commands.add_parser(
        "sweep",
        help="a resumable sweep over scenario parameters, written as a Parquet dataset",
        description="Solves per_cell scenarios for every cell of a grid (and/or a design over "
        "ranges) of preset parameters, in chunks written to DIR/results.parquet as they "
        "finish; the same command on the same DIR resumes. Also writes DIR/sweep.toml, "
        "DIR/summary.csv and figures. docs/sweeps.md has examples. A first SIGINT "
        "(Ctrl-C), SIGTERM or SIGUSR1 finishes and writes the chunks in flight, a second "
        "drops them; the exit code is then 128 + the signal's number (130, 143, 138).",
    )
    _add_sweep_cells(sweep)
    _add_sweep_run(sweep)
    sweep.set_defaults(run=_sweep)


def _add_sweep_cells(sweep) -> None:
    """The sweep's options of what to solve: the spec, preset, axes, seeds."""
    sweep.add_argument("--spec", help="a sweep.toml (instead of the options below)")
    sweep.add_argument("--preset", default="paper", help="scenario preset (default: paper)")
    sweep.add_argument(
        "--grid",
        action="append",
        metavar="NAME=V1,V2,...",
        help="an axis of values, e.g. final_heading=0,30,60,90 (repeatable)",
    )
    sweep.add_argument(
        "--range",
        action="append",
        metavar="NAME=LOW:HIGH",
        help="an axis of a design over a range (repeatable; needs --points)",
    )
    sweep.add_argument("--points", type=int, help="points of the design over the ranges")
    sweep.add_argument(
        "--sampling", choices=("lhs", "random"), help="design over the ranges (default: lhs)"
    )
    sweep.add_argument("--per-cell", type=int, help="scenarios per cell (default: 256)")
    sweep.add_argument("--seed", type=int, help="scenario seed (default: 0)")
    sweep.add_argument(
        "--seeds",
        choices=("common", "independent"),
        help="seed policy across cells (default: common random numbers)",
    )
    sweep.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="a preset parameter fixed for the sweep (repeatable)",
    )


def _add_sweep_run(sweep) -> None:
    """The sweep's options of how to solve and where to write."""
    sweep.add_argument(
        "--solver",
        action="append",
        metavar="KEY=VALUE",
        help="a jaxbez.SolverConfig option, e.g. num_starts=2, method=sqp or "
        "method.qp_iterations=8 (repeatable; docs/generated/options.md lists them)",
    )
    sweep.add_argument(
        "--chunk-size",
        type=int,
        help="scenarios per chunk (default: about an eighth of the sweep, 256 to 4096)",
    )
    sweep.add_argument(
        "--scenarios",
        metavar="FILE",
        help="solve a batch saved by jaxbez.scenarios.save (.npz) instead of preset cells",
    )
    sweep.add_argument(
        "--sensitivities",
        action="store_true",
        help="add derivative_status and dcost_d_<field> columns (jaxbez.sensitivity)",
    )
    sweep.add_argument(
        "--store-paths",
        action="store_true",
        help="also store every scenario's control points in DIR/paths.parquet",
    )
    sweep.add_argument("--out", required=True, help="output directory (resumed if it exists)")
    sweep.add_argument(
        "--executor",
        default="local",
        choices=("local", "dask"),
        help="where chunks run (default: local, this process)",
    )
    sweep.add_argument("--workers", type=int, help="dask: local worker processes (default 2)")
    sweep.add_argument("--address", help="dask: a scheduler address instead of a local cluster")
    sweep.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    sweep.add_argument(
        "--quiet", action="store_true", help="no progress bar or header (the final line stays)"
    )


def _add_demo(commands) -> None:
    """``jaxbez demo``: a few curves and their speed bounds."""
    demo = commands.add_parser("demo", help="evaluate and plot a few curves to demo.png")
    demo.add_argument("--out", default="out", help="output folder (default: out)")
    demo.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    demo.set_defaults(run=_demo)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxbez", description="Spatially deconflicted Bézier paths for many UAVs."
    )
    parser.add_argument("--version", action="version", version=f"jaxbez {jaxbez.__version__}")
    commands = parser.add_subparsers(dest="command")
    for add in (_add_paper, _add_sweep, _add_demo):
        add(commands)
    for command in commands.choices.values():
        command.add_argument(
            "--no-cache",
            action="store_true",
            help="do not keep compiled programs on disk (default: kept in "
            "~/.cache/jaxbez, or $JAXBEZ_COMPILATION_CACHE; =0 there turns it off too)",
        )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    # A later run (a resume, the same experiment again) loads the compiled solver
    # instead of compiling it: seconds instead of tens of seconds.
    enable_by_default(off=args.no_cache)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
