"""Tests of jaxbez.cli that need no solve: the sweep's solver options on the command line."""

import pytest

from jaxbez import cli
from jaxbez.solver import SQP, SolverConfig


def spec_of(argv):
    return cli._sweep_spec(cli.build_parser().parse_args(argv))


def _spec(*solver):
    argv = ["sweep", "--out", "unused", *(x for pair in solver for x in ("--solver", pair))]
    return cli._sweep_spec(cli.build_parser().parse_args(argv))


def test_solver_options_take_the_method_and_its_dotted_options():
    spec = _spec("method=sqp", "method.qp_iterations=8", "num_starts=2")
    assert spec.solver == SolverConfig(method=SQP(qp_iterations=8), num_starts=2)
    assert _spec().solver == SolverConfig()


def test_an_unknown_solver_option_names_the_valid_ones(tmp_path, capsys):
    argv = ["sweep", "--out", str(tmp_path / "x"), "--solver", "num_start=2", "--quiet"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "num_start" in err and "num_starts" in err


def test_a_saved_batch_with_derivative_columns_and_paths_from_the_command_line(tmp_path):
    from jaxbez import scenarios

    scenarios.save(tmp_path / "batch.npz", scenarios.generate(0, 5, "paper"))
    argv = ["sweep", "--scenarios", str(tmp_path / "batch.npz"), "--sensitivities"]
    spec = spec_of([*argv, "--store-paths", "--out", str(tmp_path / "out")])
    assert (spec.per_cell, spec.sensitivities, spec.store_paths) == (5, True, True)
    assert spec.scenarios == str((tmp_path / "batch.npz").resolve())
    with pytest.raises(ValueError, match=r"has no preset cells; drop \['grid'\]"):
        spec_of([*argv, "--grid", "max_accel=0.4,0.8", "--out", str(tmp_path / "out")])
