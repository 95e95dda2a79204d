"""Tests of jaxbez.paper: ``jaxbez paper`` on a handful of runs writes every file with its
schema; the run computes and writes nothing, ``write_outputs`` writes."""

import csv
import importlib.util

import numpy as np
import pytest

from jaxbez import cli
from jaxbez.paper import PaperConfig, run_paper, write_outputs
from jaxbez.paper.report import CSV_COLUMNS, FIGURES, NPZ_KEYS, load_paths
from jaxbez.solver import Status
from jaxbez.testing import assert_paths_verified

pytestmark = pytest.mark.slow  # the paper's experiment, end to end


def test_paper_command_writes_every_file_with_its_schema(tmp_path):
    # Seed 9: runs 0 and 1 are solvable, run 2 is infeasible by construction (its
    # clearance bound is 34 m < E_min = 60 m).
    # Both references: SLSQP (the default) and IPOPT (CasADi, in the test extra).
    argv = [
        "paper",
        "--runs",
        "3",
        "--seed",
        "9",
        "--out",
        str(tmp_path),
        "--processes",
        "1",
        "--restart-starts",
        "3",
        "--reference",
        "slsqp,ipopt",
        "--quiet",
    ]
    assert cli.main(argv) == 0

    for name in FIGURES:
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert (tmp_path / "results.parquet").exists() == bool(importlib.util.find_spec("pyarrow"))

    with (tmp_path / "results.csv").open() as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == CSV_COLUMNS
        rows = list(reader)
    assert [(int(r["scenario"]), r["solver"]) for r in rows] == [
        (k, solver) for solver in ("jax", "slsqp", "ipopt") for k in range(3)
    ]
    statuses = {s.name.lower() for s in Status}
    for row in rows:
        assert row["status"] in statuses
        verified = row["verified"] == "True"
        assert (row["cause"] == "") == verified
        if verified:
            assert float(row["worst_margin"]) >= 0.0
        if row["status"] == "infeasible":  # screened by the JAX solver: not attempted
            assert row["solver"] == "jax" and not verified
            assert int(row["iterations"]) == 0 and int(row["function_evaluations"]) == 0
        else:
            assert int(row["iterations"]) >= 1 and int(row["function_evaluations"]) >= 1
        assert float(row["time_s"]) > 0
    by_run = {(int(r["scenario"]), r["solver"]): r for r in rows}
    for solver in ("jax", "slsqp", "ipopt"):
        assert by_run[(2, solver)]["cause"] == "infeasible-clearance"
        assert float(by_run[(2, solver)]["clearance_bound"]) < 60.0
        assert by_run[(2, solver)]["verified"] == "False"
    assert by_run[(2, "jax")]["status"] == "infeasible"

    for solver in ("jax", "slsqp", "ipopt"):
        with np.load(tmp_path / f"paths_{solver}.npz") as data:
            assert set(data.files) == set(NPZ_KEYS)
            assert data["ctrl"].shape == (3, 3, 6, 3)
            assert data["success"].dtype == bool and data["success"].shape == (3,)
            for key in ("p0", "v0", "pf", "vf"):
                assert data[key].shape == (3, 3, 3)
            assert data["T"].shape == (3,) and data["centre"].shape == (3,)
            assert all(
                data[key].shape == () for key in ("f_min", "f_max", "s_max", "e_min", "radius")
            )
            # No success in the file fails an independent check, redone from the file alone.
            scen, ctrl, success = load_paths(tmp_path / f"paths_{solver}.npz")
            np.testing.assert_array_equal(success, data["success"])
            assert_paths_verified(scen, ctrl, where=data["success"])
            assert [by_run[(k, solver)]["verified"] == "True" for k in range(3)] == list(
                data["success"]
            )
            assert not data["success"][2]

    report = (tmp_path / "report.md").read_text()
    for heading in (
        "## Success rates",
        "## What reproduced",
        "## Agreement",
        "## Iterations",
        "## Failure causes",
    ):
        assert heading in report
    assert "| jax vs slsqp |" in report


def test_paper_command_rejects_bad_arguments(tmp_path, capsys):
    out = str(tmp_path / "never")
    assert cli.main(["paper", "--reference", "fmincon", "--out", out]) == 2
    assert "unknown reference" in capsys.readouterr().err
    assert cli.main(["paper", "--runs", "0", "--out", out]) == 2
    assert "runs" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(preset="nope"), "preset"),
        (dict(references=("SLSQP", "SLSQP")), "distinct"),
        (dict(references=("fmincon",)), "references"),
        (dict(starts=0), "starts"),
        (dict(processes=0), "processes"),
    ],
)
def test_paper_config_validates(changes, message):
    with pytest.raises(ValueError, match=message):
        PaperConfig(**changes)


def test_run_computes_and_writes_nothing_then_write_outputs_writes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = PaperConfig(runs=3, seed=9, references=(), restart_starts=0, progress=False)
    result = run_paper(config)
    assert list(tmp_path.iterdir()) == []  # nothing written by the run
    assert list(result.runs) == ["jax"] and result.runs["jax"].ctrl.shape == (3, 3, 6, 3)
    assert result.wall_s > 0
    files = write_outputs(tmp_path / "out", result)
    assert files[-1] == tmp_path / "out" / "report.md"
    assert {f.name for f in files} >= {"results.csv", "paths_jax.npz", *FIGURES}
    assert all(f.exists() for f in files)
    assert "s to write the files" in files[-1].read_text()
    # The paths file gives the scenarios back, field for field.
    scen, ctrl, _ = load_paths(tmp_path / "out" / "paths_jax.npz")
    for name, value in result.scenarios.as_numpy().items():
        np.testing.assert_array_equal(np.asarray(scen.as_numpy()[name]), value)
    np.testing.assert_array_equal(ctrl, result.runs["jax"].ctrl)
