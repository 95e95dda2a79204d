"""Tests of jaxbez.sweep: specs, cells and seeds, the dataset, resume (SIGKILL too), Dask."""

import os
import pathlib
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pandas as pd
import pytest

import jaxbez
from jaxbez import scenarios, sweep
from jaxbez.solver import Status
from jaxbez.sweep import SweepSpec, _work

# A small sweep: 4 cells of 4 scenarios, chunks of 3 (the last one short, chunks that
# straddle cells); heading 0 puts the paper's +x formation in trail (mostly proven
# infeasible), 90 line abreast.
SMALL = dict(
    grid={"final_heading": [0.0, 90.0], "max_accel": [0.5, 0.8]}, per_cell=4, seed=3, chunk_size=3
)
MEASURED = ["time_s"]  # the one column that a rerun may change
# One worker runs this module (pyproject's --dist loadgroup): the fixture sweep once.
pytestmark = [pytest.mark.xdist_group("sweep"), pytest.mark.slow]


def frame(out) -> pd.DataFrame:
    return sweep.read_results(out).to_pandas().sort_values(["cell", "index"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "run"
    result = sweep.run(SweepSpec(**SMALL), out, progress=False)
    return out, result


# -- the spec -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (dict(grid={"bogus": [1.0]}), r"axis bogus, value 1.0: unknown override\(s\) \['bogus'\]"),
        (dict(grid={"max_accel": []}), "axis max_accel is empty"),
        (dict(grid={"max_accel": [0.4, -0.8]}), "axis max_accel, value -0.8: max_accel must be"),
        (dict(grid={"max_accel": [0.4, "fast"]}), "axis max_accel: value 'fast' is not a number"),
        (dict(grid={"max_accel": [0.4, 0.4]}), "axis max_accel repeats a value"),
        (dict(grid={"final_heading": [40, 400]}), r"repeats a heading: .* \[40.0, 40.0\]"),
        (dict(grid={"num_vehicles": [2, 3]}), "axis num_vehicles: it changes the compiled"),
        (dict(grid={"separation": ["spatial", "temporal"]}), "axis separation: it changes"),
        (dict(overrides={"separation": "time"}), "overrides: separation must be one of"),
        (dict(grid={"ring_radius": [1e3]}), r"axis ring_radius, value 1000.0: .*'paper'"),
        (dict(ranges={"max_accel": [0.8, 0.4]}, num_points=4), "axis max_accel: .* low < high"),
        (dict(ranges={"max_accel": [0.4, 0.8]}), "ranges need num_points >= 1"),
        (dict(grid={"max_accel": [0.4]}, overrides={"max_accel": 0.5}), "also an override"),
        (dict(seed=1.5), r"seed must be an int in \[0, 2\*\*63\); got 1.5"),
        (dict(seed=True), "seed must be an int"),
        (dict(per_cell=0), "per_cell must be an int >= 1"),
        (dict(seeds="same"), "seeds must be one of"),
        (dict(preset="nope"), "unknown preset 'nope'"),
    ],
)
def test_bad_specs_fail_naming_the_axis_and_value(spec, message):
    with pytest.raises(ValueError, match=message):
        SweepSpec(**spec)


def test_temporal_separation_is_an_override_of_the_whole_sweep():
    spec = SweepSpec(
        grid={"max_accel": [0.6, 0.8]}, overrides={"separation": "temporal"}, per_cell=3
    )
    again = SweepSpec.from_document(tomllib.loads(spec.to_toml()))
    assert again.overrides == {"separation": "temporal"}
    for chunk in range(spec.num_chunks):
        scen, _, _ = _work.chunk_scenarios(spec, chunk)
        assert scen.separation == "temporal"


def test_a_value_that_fails_scenario_validation_fails_before_solving(tmp_path):
    spec = SweepSpec(grid={"max_speed": [40.0, 15.0]}, per_cell=2)  # 20 m/s ends > 15
    with pytest.raises(ValueError, match=r"cell 1 \(max_speed=15.0\): start_velocity speed"):
        sweep.run(spec, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()  # nothing was written, nothing solved


def test_cells_seeds_and_chunks():
    spec = SweepSpec(**SMALL)
    assert spec.num_cells == 4 and spec.total == 16 and spec.num_chunks == 6
    assert spec.cells() == [
        {"final_heading": h, "max_accel": a} for h in (0.0, 90.0) for a in (0.5, 0.8)
    ]
    # Common random numbers: every cell draws with one seed, so cells share start points.
    chunk, cell, index = sweep.chunk_scenarios(spec, 1)  # rows 3..5: cell 0 row 3, cell 1 0..1
    np.testing.assert_array_equal(cell, [0, 1, 1])
    np.testing.assert_array_equal(index, [3, 0, 1])
    for row, (c, i) in enumerate(zip(cell, index, strict=True)):
        drawn = scenarios.generate(3, 4, "paper", **spec.cells()[c])
        for name in scenarios.FIELDS:
            np.testing.assert_array_equal(getattr(chunk, name)[row], getattr(drawn, name)[i])
    np.testing.assert_array_equal(chunk.start[0], scenarios.generate(3, 4, "paper").start[3])
    independent = SweepSpec(**{**SMALL, "seeds": "independent"})
    seeds = [independent.cell_seed(c) for c in range(4)]
    assert len(set(seeds)) == 4 and all(0 <= s < 2**63 for s in seeds)
    assert seeds == [independent.cell_seed(c) for c in range(4)]  # deterministic


def test_latin_hypercube_design_over_ranges():
    spec = SweepSpec(
        grid={"max_accel": [0.4, 0.8]},
        ranges={"final_heading": [0.0, 180.0], "formation_spacing": [100.0, 300.0]},
        num_points=10,
    )
    cells = spec.cells()
    assert len(cells) == spec.num_cells == 20
    headings = np.array([c["final_heading"] for c in cells[:10]])
    spacing = np.array([c["formation_spacing"] for c in cells[:10]])
    # One point in each tenth of each range (Latin hypercube), the same for both grid values.
    np.testing.assert_array_equal(np.sort(np.floor(headings / 18.0)), np.arange(10))
    np.testing.assert_array_equal(np.sort(np.floor((spacing - 100.0) / 20.0)), np.arange(10))
    assert [c["final_heading"] for c in cells[10:]] == list(headings)
    random = SweepSpec(ranges={"final_heading": [0.0, 180.0]}, num_points=50, sampling="random")
    values = np.array([c["final_heading"] for c in random.cells()])
    assert 0.0 <= values.min() and values.max() <= 180.0 and len(np.unique(values)) == 50


def test_spec_toml_round_trip_and_differences(tmp_path):
    spec = SweepSpec(
        **SMALL, overrides={"duration": 450.0}, solver=jaxbez.SolverConfig(num_starts=2)
    )
    (tmp_path / "s.toml").write_text(spec.to_toml())
    back = sweep.load_spec(tmp_path / "s.toml")
    assert back == spec and not back.differences(spec)
    other = SweepSpec(**{**SMALL, "per_cell": 8}, solver=jaxbez.SolverConfig(num_starts=3))
    assert back.differences(other) == [
        "overrides.duration: 450.0 -> '(absent)'",
        "per_cell: 4 -> 8",
        "solver.num_starts: 2 -> 3",
    ]
    # The method and its options are a nested table: [solver.method].
    sqp = SweepSpec(**SMALL, solver=jaxbez.SolverConfig(method=jaxbez.solver.SQP(qp_iterations=9)))
    text = sqp.to_toml()
    assert '[solver.method]\nname = "sqp"\nqp_iterations = 9' in text
    (tmp_path / "sqp.toml").write_text(text)
    assert sweep.load_spec(tmp_path / "sqp.toml") == sqp
    assert "solver.method.name: 'augmented-lagrangian' -> 'sqp'" in back.differences(sqp)
    # A spec file of an earlier version (flat solver keys) still reads, with a warning.
    (tmp_path / "old.toml").write_text('preset = "paper"\n[solver]\ninner = "sqp"\n')
    with pytest.warns(DeprecationWarning):
        assert sweep.load_spec(tmp_path / "old.toml").solver.method == jaxbez.solver.SQP()
    (tmp_path / "bad.toml").write_text('preset = "paper"\nper_cel = 4\n')
    with pytest.raises(ValueError, match=r"unknown sweep spec key\(s\) \['per_cel'\]"):
        sweep.load_spec(tmp_path / "bad.toml")


# -- running -------------------------------------------------------------------------------
def test_the_dataset_has_one_checked_row_per_scenario(uninterrupted):
    out, result = uninterrupted
    data = frame(out)
    assert len(data) == 16 and not data.duplicated(["cell", "index"]).any()
    assert result.chunks_run == 6 and len(list((out / "results.parquet").iterdir())) == 6
    for name in (
        "final_heading",
        "max_accel",
        "min_separation",
        "achieved_separation",
        "seed",
        "status",
        "success",
        "cost",
        "energy",
        "length",
        "time_s",
    ):
        assert name in data.columns, name
    np.testing.assert_array_equal(data["min_separation"], 60.0)  # the required E_min
    assert set(data["status"]) <= {s.name for s in Status}
    np.testing.assert_allclose(data["final_heading_deg"] % 360, data["final_heading"], atol=1e-9)
    infeasible = data["status"] == "INFEASIBLE"
    assert infeasible.any() and data.loc[infeasible, ["cost", "energy"]].isna().all().all()
    assert not data.loc[data["success"], "cost"].isna().any()
    # The rows are jaxbez.solve's results for the same scenarios, solved in one batch.
    scen = scenarios.concatenate(
        [scenarios.generate(3, 4, "paper", **c) for c in result.spec.cells()]
    )
    direct = jaxbez.solve(scen)
    np.testing.assert_array_equal(data["success"], np.asarray(direct.success))
    np.testing.assert_array_equal(data["inner_iterations"], np.asarray(direct.inner_iterations))
    solved = np.asarray(direct.success)
    np.testing.assert_array_equal(data["cost"][solved], np.asarray(direct.cost)[solved])
    # The summary agrees with the dataset; its Wilson interval holds the rate.
    summary = pd.read_csv(out / "summary.csv")
    counts = data.groupby("cell")["success"].sum().to_numpy()
    np.testing.assert_array_equal(summary["successes"], counts)
    assert (summary["success_low"] <= summary["success_rate"]).all()
    assert (summary["success_rate"] <= summary["success_high"]).all()
    assert {p.name for p in result.figures} == {
        "success_vs_final_heading.png",
        "success_vs_max_accel.png",
        "success_heatmap.png",
    }


def test_resume_runs_only_the_missing_chunks_and_a_changed_spec_is_an_error(
    uninterrupted, tmp_path
):
    out, _ = uninterrupted
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-r", str(out), str(copy)], check=True)
    (copy / "results.parquet" / "part-000002.parquet").unlink()
    (copy / "results.parquet" / ".part-000004.tmp123").write_bytes(b"cut off")
    again = sweep.run(SweepSpec(**SMALL), copy, progress=False, figures=False)
    assert again.chunks_run == 1
    assert not list((copy / "results.parquet").glob(".*"))
    pd.testing.assert_frame_equal(
        frame(copy).drop(columns=MEASURED), frame(out).drop(columns=MEASURED)
    )
    assert sweep.run(SweepSpec(**SMALL), copy, progress=False, figures=False).chunks_run == 0
    changed = SweepSpec(**{**SMALL, "grid": {"final_heading": [0.0, 90.0], "max_accel": [0.5]}})
    with pytest.raises(
        ValueError, match=r"spec differs in: grid.max_accel: \[0.5, 0.8\] -> \[0.5\]"
    ):
        sweep.run(changed, copy, progress=False)


def _cli_sweep(target) -> list:
    """``jaxbez sweep`` of SMALL into ``target``, as a command line."""
    return [
        sys.executable,
        "-m",
        "jaxbez.cli",
        "sweep",
        "--grid",
        "final_heading=0,90",
        "--grid",
        "max_accel=0.5,0.8",
        "--per-cell",
        "4",
        "--seed",
        "3",
        "--chunk-size",
        "3",
        "--out",
        str(target),
        "--quiet",
    ]


def _start_and_wait_for_a_part(target):
    """The sweep in a subprocess, once its first chunk is on disk."""
    process = subprocess.Popen(_cli_sweep(target), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    parts = target / "results.parquet"
    deadline = time.monotonic() + 300
    while not list(parts.glob("part-*.parquet")) and time.monotonic() < deadline:
        assert process.poll() is None, process.stderr.read().decode()
        time.sleep(0.02)
    return process, parts


def test_sigkill_mid_run_then_resume_gives_the_uninterrupted_dataset(uninterrupted, tmp_path):
    out, _ = uninterrupted
    target = tmp_path / "killed"
    process, parts = _start_and_wait_for_a_part(target)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    written = len(list(parts.glob("part-*.parquet")))
    assert 1 <= written < 6, written  # killed mid-run
    result = sweep.run(SweepSpec(**SMALL), target, progress=False, figures=False)
    assert result.chunks_run == 6 - written
    pd.testing.assert_frame_equal(
        frame(target).drop(columns=MEASURED), frame(out).drop(columns=MEASURED)
    )


@pytest.mark.parametrize(
    ("signal_name", "twice"), [("SIGINT", False), ("SIGTERM", False), ("SIGUSR1", True)]
)
def test_a_signal_stops_the_sweep_cleanly_with_its_exit_code(
    uninterrupted, tmp_path, signal_name, twice
):
    """The first signal finishes the chunks in flight (no new one starts), a second
    drops them; either way whole chunks only, the exit code 128 + the signal's number,
    and no abort at exit (134); a resume gives the uninterrupted dataset."""
    out, _ = uninterrupted
    target = tmp_path / signal_name
    number = getattr(signal, signal_name)
    process, parts = _start_and_wait_for_a_part(target)
    os.kill(process.pid, number)
    if twice:
        time.sleep(0.2)  # the first handler has run
        os.kill(process.pid, number)
    _, stderr = process.communicate(timeout=300)
    stderr = stderr.decode()
    assert process.returncode == 128 + number == sweep.EXIT_CODES[signal_name], stderr
    assert f"{signal_name} received; finishing the chunks in flight" in stderr
    assert f"stopped by {signal_name}:" in stderr and "chunks left" in stderr
    written = len(list(parts.glob("part-*.parquet")))
    # Stopped before the end (chunks of 3 scenarios take a fraction of a second each, so
    # a few may finish before the signal is handled), whole chunks only, and the
    # message counts what is left.
    assert 1 <= written < 6 and not list(parts.glob(".part-*")), written
    assert f"{6 - written} of 6 chunks left" in stderr
    result = sweep.run(SweepSpec(**SMALL), target, progress=False, figures=False)
    assert result.chunks_run == 6 - written
    pd.testing.assert_frame_equal(
        frame(target).drop(columns=MEASURED), frame(out).drop(columns=MEASURED)
    )


def test_default_chunks_are_an_eighth_of_the_sweep_and_progress_counts_scenarios(tmp_path):
    assert [sweep.default_chunk_size(n) for n in (1, 2048, 8192, 10**5)] == [256, 256, 1024, 4096]
    assert SweepSpec(per_cell=512, grid={"max_accel": [0.4, 0.8]}).num_chunks == 4
    assert SweepSpec(**SMALL).chunk_size == 3  # given: kept
    # The local executor reports a chunk's scenarios as they finish (a scenario's
    # starts one by one, as fractions), adding up to the chunk.
    seen = []
    spec = SweepSpec(**SMALL)
    results = sweep.LocalExecutor().map(spec, [0], progress=lambda c, n: seen.append((c, n)))
    [(chunk, columns)] = list(results)
    assert chunk == 0 and {c for c, _ in seen} == {0}
    assert sum(n for _, n in seen) == pytest.approx(len(columns["cell"]))


def test_cli_spec_file_and_errors(uninterrupted, tmp_path, capsys):
    out, _ = uninterrupted
    from jaxbez import cli

    assert cli.main(["sweep", "--spec", str(out / "sweep.toml"), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out  # --quiet: no header, the final line only
    assert printed.startswith("[jaxbez sweep] done:") and printed.count("\n") == 1
    assert cli.main(["sweep", "--grid", "max_accel=0.4,-1", "--out", str(tmp_path / "x")]) == 2
    assert "axis max_accel, value -1.0" in capsys.readouterr().err
    assert cli.main(["sweep", "--spec", "s.toml", "--per-cell", "3", "--out", "x"]) == 2
    assert "--spec gives the whole sweep" in capsys.readouterr().err


# -- Dask ---------------------------------------------------------------------------------
def _dies_once(spec, chunk, marker):
    """Chunk 1's first attempt kills its worker process (the scheduler re-runs it)."""
    from jaxbez.sweep._work import run_chunk

    marker = pathlib.Path(marker)
    if chunk == 1 and not marker.exists():
        marker.write_text("died")
        os._exit(1)
    return run_chunk(spec, chunk)


def test_dask_local_cluster_gives_the_same_dataset_and_survives_a_dead_worker(
    uninterrupted, tmp_path
):
    pytest.importorskip("distributed")
    import cloudpickle
    import distributed

    out, _ = uninterrupted
    target = tmp_path / "dask"
    # A cluster started and stopped by the test, reached by its address as a remote one.
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    with cluster, sweep.DaskExecutor(address=cluster.scheduler_address) as executor:
        assert len(executor.client.scheduler_info()["workers"]) == 2
        result = sweep.run(
            SweepSpec(**SMALL), target, executor=executor, progress=False, figures=False
        )
        cloudpickle.register_pickle_by_value(sys.modules[__name__])
        marker = tmp_path / "marker"
        spec = SweepSpec(**SMALL)
        futures = [
            executor.client.submit(_dies_once, spec, c, str(marker), pure=False) for c in range(3)
        ]
        rows = executor.client.gather(futures)
    assert result.chunks_run == 6
    pd.testing.assert_frame_equal(
        frame(target).drop(columns=MEASURED), frame(out).drop(columns=MEASURED)
    )
    assert marker.exists()  # a worker died on chunk 1, and its chunk ran again
    data = frame(out)
    for chunk, columns in enumerate(rows):
        expected = data[data["chunk"] == chunk]
        np.testing.assert_array_equal(columns["success"], expected["success"])
        np.testing.assert_array_equal(columns["inner_iterations"], expected["inner_iterations"])


def test_figures_name_their_axes_in_words_say_what_is_pooled_and_keep_the_legend_off_the_data(
    tmp_path,
):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = SweepSpec(preset="paper", grid={"final_heading": [0, 90], "max_accel": [0.4, 0.8]})
    cells = [(h, a) for h in (0.0, 90.0) for a in (0.4, 0.8)]
    successes = np.array([0, 3, 28, 31])
    summary = pd.DataFrame(
        {
            "cell": range(4),
            "final_heading": [h for h, _ in cells],
            "max_accel": [a for _, a in cells],
            "scenarios": 32,
            "successes": successes,
            "success_rate": successes / 32,
            "success_low": np.maximum(successes / 32 - 0.1, 0),
            "success_high": np.minimum(successes / 32 + 0.1, 1),
            "proven_infeasible": [1.0, 0.9, 0.05, 0.0],
        }
    )
    shown = []
    original = plt.Figure.savefig

    def keep(fig, *args, **kwargs):
        fig.canvas.draw()
        ax = fig.axes[0]
        renderer = fig.canvas.get_renderer()
        legend = ax.get_legend()
        below = legend is None or (
            legend.get_window_extent(renderer).y1 <= ax.get_window_extent(renderer).y0
        )
        shown.append((ax.get_xlabel(), ax.get_ylabel(), ax.get_title(), below))
        return original(fig, *args, **kwargs)

    plt.Figure.savefig = keep
    try:
        files = sweep.write_figures(tmp_path, summary, spec)
    finally:
        plt.Figure.savefig = original
    assert [f.name for f in files] == [
        "success_vs_final_heading.png",
        "success_vs_max_accel.png",
        "success_heatmap.png",
    ]
    heading, accel, heatmap = shown
    assert heading[0] == "final heading (deg)"
    assert accel[0] == "acceleration limit (m/s²)"
    assert "pooled over acceleration limit" in heading[2]
    assert "pooled over final heading" in accel[2]
    assert heatmap[1] == "acceleration limit (m/s²)"
    assert heading[3] and accel[3], "the legend sits below the axes, off the points"


# -- the extras: a saved batch, derivative columns, stored paths ---------------------------
def test_a_sweep_over_a_saved_batch_with_sensitivities_and_paths_matches_direct_calls(tmp_path):
    batch = scenarios.generate(5, 7, "paper", max_accel=0.7)
    scenarios.save(tmp_path / "batch.npz", batch)
    spec = SweepSpec(
        scenarios=str(tmp_path / "batch.npz"), chunk_size=3, sensitivities=True, store_paths=True
    )
    assert (spec.per_cell, spec.num_cells, spec.num_chunks) == (7, 1, 3)
    out = tmp_path / "run"
    result = sweep.run(spec, out, progress=False)
    data = frame(out)
    assert len(data) == 7 and list(data["index"]) == list(range(7))
    direct = jaxbez.solve(batch)
    np.testing.assert_array_equal(data["success"], np.asarray(direct.success))
    np.testing.assert_array_equal(data["max_accel"], 0.7)
    # Derivative columns: the chunk's own calls (chunks of 3) equal the batch's.
    grads = jaxbez.sensitivity(batch, direct)
    codes = np.asarray(jaxbez.derivative_status(batch, direct))
    assert list(data["derivative_status"]) == [jaxbez.Derivative(int(c)).name for c in codes]
    for name in ("min_separation", "max_accel", "duration"):
        np.testing.assert_allclose(
            data[f"dcost_d_{name}"], np.asarray(getattr(grads, name)), rtol=1e-9, atol=1e-12
        )
    # Stored paths: keyed as the rows, equal to the solve's control points.
    keys, ctrl = sweep.read_paths(out)
    assert ctrl.shape == (7, 3, 6, 3)
    order = np.argsort(keys["index"].to_numpy())
    np.testing.assert_array_equal(ctrl[order], np.asarray(direct.ctrl))
    assert result.summary["scenarios"].tolist() == [7]
    # The resolved spec records the file and its hash; a changed file refuses to resume.
    assert "scenarios_sha256" in (out / "sweep.toml").read_text()
    scenarios.save(tmp_path / "batch.npz", scenarios.generate(6, 7, "paper"))
    with pytest.raises(ValueError, match="has changed since the sweep was written"):
        sweep.load_spec(out / "sweep.toml")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(grid={"max_accel": [0.4]}), r"has no preset cells; drop \['grid'\]"),
        (dict(per_cell=5), "per_cell must be the batch's size 7"),
        (dict(sensitivities="yes"), "sensitivities must be True or False"),
    ],
)
def test_a_batch_sweep_refuses_preset_options(changes, message, tmp_path):
    scenarios.save(tmp_path / "batch.npz", scenarios.generate(5, 7, "paper"))
    with pytest.raises(ValueError, match=message):
        SweepSpec(scenarios=str(tmp_path / "batch.npz"), **changes)
    with pytest.raises(ValueError, match="is not a file"):
        SweepSpec(scenarios=str(tmp_path / "missing.npz"))


def test_chunks_of_a_zones_sweep_keep_the_zones_and_limits():
    # A cell without zones (probability 0) and one with: the chunk joining them pads.
    spec = SweepSpec(
        preset="zones", grid={"zone_probability": [0.0, 1.0]}, per_cell=3, chunk_size=4
    )
    chunk, cell, index = sweep.chunk_scenarios(spec, 0)  # rows 0..3: cell 0 rows 0-2, cell 1 row 0
    np.testing.assert_array_equal(cell, [0, 0, 0, 1])
    np.testing.assert_array_equal(index, [0, 1, 2, 0])
    assert chunk.limits == scenarios.LIMIT_FIELDS and chunk.num_zones == 4
    assert np.all(np.isnan(chunk.zone_radius[:3]))
    drawn = scenarios.generate(spec.cell_seed(1), 3, "zones", zone_probability=1.0)
    for name in (*scenarios.LIMIT_FIELDS, *scenarios.ZONE_FIELDS):
        np.testing.assert_array_equal(getattr(chunk, name)[3], getattr(drawn, name)[0])
