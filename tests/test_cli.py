"""Tests of jaxbez.cli that need no solve: the sweep's solver options on the command line."""

from jaxbez import cli
from jaxbez.solver import SQP, SolverConfig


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
