"""Tests of jaxbez.solver._config and _options: validation from the declarations, the
method field, the deprecated keywords, the document form, the generated options table."""

import dataclasses
import pathlib

import pytest

from jaxbez.solver import SQP, AugmentedLagrangian, GaussNewton, SolverConfig, _config
from jaxbez.solver._options import Bounds, check, option

DOCS = pathlib.Path(__file__).parents[1] / "docs"


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(method="bfgs"), "method"),
        (dict(method=3), "method"),
        (dict(max_steps=0), "max_steps"),
        (dict(max_steps=2.0), "max_steps"),
        (dict(max_steps=True), "max_steps"),
        (dict(separation_search_every=0), "separation_search_every"),
        (dict(group_size=0), "group_size"),
        (dict(constraint_margin=-1e-3), "constraint_margin"),
        (dict(constraint_margin=1.0), "constraint_margin"),  # the interval is open at 1
        (dict(feasibility_tol=float("nan")), "feasibility_tol"),
        (dict(feasibility_tol=0.0), "feasibility_tol"),
        (dict(mode="exact"), "mode"),
        (dict(repair=1), "repair"),
        (dict(separation_trackers=17), "separation_trackers"),
    ],
)
def test_bad_config_raises_value_error(changes, message):
    with pytest.raises(ValueError, match=message):
        SolverConfig(**changes)


def test_the_error_names_the_allowed_values_and_why():
    with pytest.raises(ValueError, match=r"in \[1, 10\*\*6\] \(an instance's whole budget\)"):
        SolverConfig(max_steps=0)


def test_bounds_follow_the_interval_notation():
    assert 0.0 in Bounds(0.0, 1.0) and 1.0 in Bounds(0.0, 1.0)
    assert 0.0 not in Bounds(0.0, 1.0, "(]") and 1.0 in Bounds(0.0, 1.0, "(]")
    assert 1.0 not in Bounds(0.0, 1.0, "[)") and 0.5 in Bounds(0.0, 1.0, "()")
    assert str(Bounds(1, 2**16)) == "[1, 2**16]" and str(Bounds(0.0, 1.0, "(]")) == "(0, 1]"


def test_check_reads_only_declared_fields():
    @dataclasses.dataclass(frozen=True)
    class Options:
        count: int = option(2, bounds=Bounds(1, 3), why="a test", doc="A count.")
        free: object = None  # not an option: never checked

    check(Options(free="anything"))
    with pytest.raises(ValueError, match=r"count must be in \[1, 3\] \(a test\); got 4"):
        check(Options(count=4))


def test_method_by_name_or_object():
    assert SolverConfig().method == AugmentedLagrangian(inner=GaussNewton())
    assert SolverConfig(method="sqp").method == SQP()
    custom = AugmentedLagrangian(max_outer=10, inner=GaussNewton(max_backtracking=4))
    config = SolverConfig(method=custom)
    assert config.method is custom
    assert hash(config) == hash(SolverConfig(method=custom))
    assert config != SolverConfig()


def test_inner_is_deprecated_and_the_removed_methods_say_what_to_use():
    with pytest.warns(DeprecationWarning, match="method='sqp'"):
        assert SolverConfig(inner="sqp").method == SQP()
    with pytest.warns(DeprecationWarning):
        assert SolverConfig(inner="gauss-newton") == SolverConfig()
    for removed in ("newton", "lbfgs"):
        with pytest.raises(ValueError, match="removed"):
            SolverConfig(inner=removed)
    with pytest.raises(ValueError, match="not both"), pytest.warns(DeprecationWarning):
        SolverConfig(inner="sqp", method=AugmentedLagrangian(max_outer=3))


def test_compiled_resets_the_host_fields_only():
    host = dict(
        num_starts=4,
        random_spread=10.0,
        seed=3,
        batch_size=32,
        repair=False,
        screen=False,
        progress=True,
    )
    config = SolverConfig(**host, max_steps=120)
    key = config.compiled()
    # Host-side fields do not change the key; every other field does, the method's too.
    assert key == SolverConfig(max_steps=120).compiled() == SolverConfig(max_steps=120)
    assert key != SolverConfig().compiled()
    assert SolverConfig(method=SQP(qp_iterations=8)).compiled() != SolverConfig(method="sqp")
    marked = {f.name for f in dataclasses.fields(SolverConfig) if f.metadata.get("host")}
    assert marked == set(host)
    assert hash(key) == hash(SolverConfig(max_steps=120))


@pytest.mark.parametrize(
    ("batch_size", "group_size", "lanes"), [(256, 64, 256), (1, 64, 64), (65, 64, 128), (3, 2, 4)]
)
def test_lanes_are_batch_size_rounded_up_to_whole_groups(batch_size, group_size, lanes):
    assert SolverConfig(batch_size=batch_size, group_size=group_size).lanes == lanes


@pytest.mark.parametrize(
    "config",
    [
        SolverConfig(),
        SolverConfig(method=SQP(qp_iterations=7, max_weight=1e6), num_starts=2),
        SolverConfig(method=AugmentedLagrangian(inner=GaussNewton(max_backtracking=3))),
    ],
)
def test_the_document_form_round_trips(config):
    document = config.to_document()
    assert isinstance(document["method"], dict) and document["method"]["name"]
    assert SolverConfig.from_document(document) == config


def test_the_document_takes_names_and_dotted_keys():
    assert SolverConfig.from_document({"method": "sqp"}) == SolverConfig(method="sqp")
    dotted = {"method": "sqp", "method.qp_iterations": 9, "max_steps": 50}
    assert SolverConfig.from_document(dotted) == SolverConfig(
        method=SQP(qp_iterations=9), max_steps=50
    )
    nested = {"method.inner.max_backtracking": 4}
    assert SolverConfig.from_document(nested).method == AugmentedLagrangian(
        inner=GaussNewton(max_backtracking=4)
    )


def test_the_document_names_the_valid_keys_of_an_unknown_one():
    with pytest.raises(ValueError, match=r"unknown solver option\(s\) \['num_start'\].*num_starts"):
        SolverConfig.from_document({"num_start": 2})
    with pytest.raises(ValueError, match=r"\['qp_iteration'\] of method 'sqp'.*qp_iterations"):
        SolverConfig.from_document({"method": "sqp", "method.qp_iteration": 2})


def test_the_flat_keys_of_earlier_versions_still_read_with_a_warning():
    with pytest.warns(DeprecationWarning, match="deprecated"):
        config = SolverConfig.from_document(
            {"inner": "sqp", "qp_iterations": 5, "penalty_max": 1e6, "max_backtracking": 7}
        )
    assert config.method == SQP(qp_iterations=5, max_weight=1e6, max_backtracking=7)
    with pytest.warns(DeprecationWarning):
        config = SolverConfig.from_document(
            {"max_outer": 12, "max_backtracking": 3, "linesearch": "parallel"}
        )
    assert config.method == AugmentedLagrangian(max_outer=12, inner=GaussNewton(max_backtracking=3))


def test_the_options_reference_in_the_docs_is_generated_from_the_declarations():
    page = (DOCS / "generated" / "options.md").read_text()
    assert page == _config.options_reference(), (
        "docs/generated/options.md is out of date: run `python docs/generate.py`"
    )
    for cls in (SolverConfig, AugmentedLagrangian, GaussNewton, SQP):
        for field in dataclasses.fields(cls):
            if "doc" in field.metadata:
                assert f"{field.name}`" in page, field.name
