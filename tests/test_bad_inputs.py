"""Bad inputs across the API: each raises a clear exception that names the field.

The cases of issue 19's fuzzing (an empty batch, out-of-range indices, a missing
vehicle axis, complex and string values, precision loss, config types and ranges,
seeds, overrides) and the kinds that were already handled (NaN/inf per field, signs,
shapes, presets). Each asserts the exception type and the name in its message.
"""

import re

import jax
import numpy as np
import pytest

import jaxbez
from jaxbez import feasibility, scenarios
from jaxbez.scenarios import Scenario

BASE = scenarios.generate(0, 4, "paper")
FIELDS = {name: np.asarray(getattr(BASE, name)) for name in scenarios.FIELDS}


def build(**changes):
    return Scenario(**{**FIELDS, **changes}, degree=changes.pop("degree", 5))


@pytest.mark.parametrize("name", scenarios.FIELDS)
@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_values_name_the_field_and_scenario(name, value):
    bad = FIELDS[name].copy()
    bad[2] = value
    with pytest.raises(ValueError, match=rf"{name} is not finite in scenario 2"):
        build(**{name: bad})


def test_centre_error_names_the_scenario_not_a_vehicle():
    centre = FIELDS["centre"].copy()
    centre[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"centre is not finite in scenario 1\.$"):
        build(centre=centre)


@pytest.mark.parametrize(
    "name", ["duration", "min_speed", "max_speed", "max_accel", "min_separation", "radius"]
)
def test_non_positive_limits_name_the_field(name):
    bad = FIELDS[name].copy()
    bad[3] = -1.0
    with pytest.raises(ValueError, match=rf"{name} must be > 0; scenario 3 has -1.0"):
        build(**{name: bad})


@pytest.mark.parametrize("name", scenarios.FIELDS)
def test_complex_and_string_values_are_refused(name):
    with pytest.raises(ValueError, match=rf"{name} must be real; got complex"):
        build(**{name: FIELDS[name] + 1j})
    with pytest.raises(ValueError, match=rf"{name} must be real numbers"):
        build(**{name: FIELDS[name].astype(str)})


def test_missing_vehicle_axis_is_explained():
    vehicle = ("start", "start_velocity", "final", "final_velocity")
    one = scenarios.generate(0, 8, "paper", num_vehicles=1)
    fields = {name: np.asarray(getattr(one, name)) for name in scenarios.FIELDS}
    with pytest.raises(ValueError, match=r"duration has shape \(8,\) but start \(8, 3\)"):
        Scenario(**{**fields, **{k: fields[k][:, 0] for k in vehicle}})
    with pytest.raises(ValueError, match=r"one shape .* got start \(8, 3\), start_velocity"):
        Scenario(**{**fields, "start": fields["start"][:, 0]})


def test_vehicle_rows_with_scalar_limits_are_ambiguous_and_refused():
    eight = scenarios.generate(0, 8, "paper", num_vehicles=1)
    rows = {k: np.asarray(getattr(eight, k))[:, 0] for k in ("start", "start_velocity")}
    rows |= {k: np.asarray(getattr(eight, k))[:, 0] for k in ("final", "final_velocity")}
    scalars = [k for k in scenarios.FIELDS if k not in rows and k != "centre"]
    limits = {k: float(np.asarray(getattr(eight, k))[0]) for k in scalars}
    limits["centre"] = np.zeros(3)
    with pytest.raises(
        ValueError, match=r"start has shape \(8, 3\) .* one scenario of 8 vehicles or 8"
    ):
        Scenario(**rows, **limits)
    # Either reading, spelt out, is accepted.
    assert Scenario(**{k: v[:, None] for k, v in rows.items()}, **limits).batch_shape == (8,)
    assert Scenario(**{k: v[None] for k, v in rows.items()}, **limits).num_vehicles == 8


def test_positions_that_round_the_velocity_away_are_an_error():
    far = {k: FIELDS[k] + 1e30 for k in ("start", "final", "centre")}
    with pytest.raises(ValueError, match=r"start is too large for its velocity .* scenario 0"):
        build(**far)


def test_bad_degree_is_refused_everywhere(tmp_path):
    with pytest.raises(ValueError, match="degree must be an int"):
        Scenario(**FIELDS, degree=5.5)
    with pytest.raises(ValueError, match="degree must be an int"):
        scenarios.generate(0, 2, "paper", degree=5.5)
    arrays = scenarios.to_arrays(BASE)
    arrays["degree"] = np.asarray(5.5)
    with pytest.raises(ValueError, match="degree must be one int"):
        scenarios.from_arrays(arrays)


@pytest.mark.parametrize("index", [4, -5, np.array([0, 4]), [1, -7]])
def test_out_of_range_indices_raise_index_error(index):
    with pytest.raises(IndexError, match=r"Scenario index .* out of range for 4 rows"):
        BASE[index]


def test_index_kinds():
    with pytest.raises(IndexError, match="a mask of length 3 for 4 rows"):
        BASE[np.ones(3, bool)]
    with pytest.raises(TypeError, match="indices must be ints"):
        BASE[1.0]
    assert BASE[-4].batch_shape == () and BASE[np.array([True, False] * 2)].batch_shape == (2,)


def test_empty_batch_gives_an_empty_solution_and_bounds():
    empty = BASE[np.zeros(4, bool)]
    solution = jaxbez.solve(empty)
    # m = 3 vehicles, degree 5, d = 3; 315 rows (300 kinematic, 6 airspace, 3 pairs x 3
    # trackers) as in a solve of the paper preset.
    shapes = dict(ctrl=(0, 3, 6, 3), free=(0, 3, 2, 3), multipliers=(0, 315), trackers=(0, 3, 3, 2))
    for name, field in solution.as_dict().items():
        assert field.shape == shapes.get(name, (0,)), name
    assert solution.success.dtype == bool and solution.cost.dtype == np.float64
    assert solution.num_scenarios == 0 and feasibility.clearance_bound(empty).bound.shape == (0,)
    assert jaxbez.to_dataframe(empty, solution).shape[0] == 0
    with pytest.raises(IndexError, match="Solution index 0 is out of range for 0 rows"):
        solution[0]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(seed=1.5), "seed must be an int"),
        (dict(seed=-1), r"seed must be in \[0, 2\*\*63 - 1\] \(a jax.random seed\); got -1"),
        (dict(screen="no"), "screen must be True or False"),
        (dict(repair=None), "repair must be True or False"),
        (dict(progress=1), "progress must be True or False"),
        (dict(num_starts=2**40), r"num_starts must be in \[1, 1024\] \(each start"),
        (dict(num_starts=True), "num_starts must be an int"),
        (dict(batch_size=2**30), r"batch_size must be in \[1, 2\*\*20\]"),
        (dict(length_scale=1e-300), r"length_scale must be a number in \(0.001, 1e\+09\]"),
        (dict(certify_tol=1e30), r"certify_tol must be a number in \(0, 10\]"),
        (dict(certify_tol=0.0), "certify_tol"),
        (dict(mode=1), "mode must be one of"),
        (dict(max_steps=3.0), "max_steps must be an int"),
        (dict(method="newton"), "method must be one of"),
        (dict(random_spread=float("inf")), "random_spread"),
        (dict(constraint_margin=True), "constraint_margin"),
    ],
)
def test_solver_config_checks_types_and_ranges(changes, message):
    with pytest.raises(ValueError, match=message):
        jaxbez.SolverConfig(**changes)


@pytest.mark.parametrize(
    ("method", "changes", "message"),
    [
        ("AugmentedLagrangian", dict(decrease_ratio=1.0), r"decrease_ratio must be a number"),
        ("AugmentedLagrangian", dict(penalty_growth=1.0), "penalty_growth"),
        ("AugmentedLagrangian", dict(inner="gauss-newton"), "inner must be a GaussNewton"),
        ("GaussNewton", dict(max_backtracking=61), "max_backtracking"),
        ("SQP", dict(qp_iterations=1.5), "qp_iterations must be an int"),
    ],
)
def test_the_methods_check_their_options(method, changes, message):
    with pytest.raises(ValueError, match=message):
        getattr(jaxbez.solver, method)(**changes)


@pytest.mark.parametrize(
    ("args", "overrides", "message"),
    [
        ((0.5, 4), {}, "seed must be an int or a jax.random key"),
        ((2**70, 4), {}, r"seed must be an int in \[0, 2\*\*63\)"),
        ((0, 0), {}, "num must be an int >= 1"),
        ((0, 4, "nope"), {}, "unknown preset 'nope'"),
        ((0, 4), dict(num_vehicles=0), "num_vehicles must be >= 1"),
        ((0, 4), dict(bogus=1.0), r"unknown override\(s\) \['bogus'\]"),
        ((0, 4), dict(max_accel=np.ones(2)), "max_accel must be a number or have one value"),
        ((0, 4), dict(speed=[1 + 1j] * 4), "speed must be real numbers"),
        ((0, 4), dict(max_speed=15.0), "start_velocity speed must lie in"),
        ((0, 4), dict(radius=100.0), "fixed control point P0 lies outside the airspace"),
    ],
)
def test_generate_errors_name_the_argument(args, overrides, message):
    with pytest.raises(ValueError, match=message):
        scenarios.generate(*args, **overrides)


def test_solve_input_errors():
    with pytest.raises(TypeError, match="scenarios must be a jaxbez Scenario"):
        jaxbez.solve({"start": 1})
    with pytest.raises(TypeError, match="config must be a SolverConfig"):
        jaxbez.solve(BASE, config={"num_starts": 1})
    with pytest.raises(ValueError, match=r"scenarios must have batch shape \(B,\)"):
        jaxbez.solve(BASE[0])
    with pytest.raises(ValueError, match=r"x0 must be real with shape \(B, m, n-3, d\)"):
        jaxbez.solve(BASE, x0=np.zeros((4, 3, 3, 3)))


# -- command line, sweep directory, verify ------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seed", "-1"], r"seed must be an int in \[0, 2\*\*63\)"),
        (["--seed", str(2**64)], r"seed must be an int in \[0, 2\*\*63\)"),
        (["--starts", "2000"], "starts and restart_starts must be at most 1024"),
    ],
)
def test_paper_command_line_errors_are_one_line_before_any_work(argv, message, capsys):
    from jaxbez import cli

    assert cli.main(["paper", "--out", "unused-out", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxbez paper: ") and err.count("\n") == 1
    assert re.search(message, err), err


@pytest.mark.parametrize("command", ["paper", "sweep"])
def test_an_output_that_cannot_be_written_is_refused_before_any_work(command, tmp_path, capsys):
    from jaxbez import cli

    a_file = tmp_path / "a-file"
    a_file.write_text("")
    for out, message in ((a_file, "is a file"), (a_file / "below", "cannot be created")):
        argv = [command, "--out", str(out)] + (
            ["--grid", "max_accel=0.5"] if command == "sweep" else []
        )
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"jaxbez {command}: --out {out} {message}"), err


def test_a_sweep_directory_with_a_stray_part_file_is_refused(tmp_path):
    from jaxbez import sweep

    spec = sweep.SweepSpec(grid={"max_accel": [0.5, 0.8]}, per_cell=2, chunk_size=2)
    parts = tmp_path / "results.parquet"
    parts.mkdir()
    (tmp_path / "sweep.toml").write_text(spec.to_toml())
    (parts / "part-000099.parquet").write_bytes(b"")
    with pytest.raises(ValueError, match=r"not chunks of this sweep \(it has 2\).*part-000099"):
        sweep.run(spec, tmp_path, progress=False)


def test_verify_takes_an_integer_bound_depth():
    with pytest.raises(ValueError, match="bound_depth must be an int"):
        jaxbez.verify.verify(BASE, np.zeros((4, 3, 6, 3)), bound_depth=2.9)


def test_derivatives_refuse_a_solution_of_other_scenarios_or_another_objective():
    solution = jaxbez.solve(BASE)
    other = scenarios.generate(1, 4, "paper")  # same shapes, other ends
    functions = (jaxbez.sensitivity, jaxbez.derivative_status, jaxbez.optimal_cost)
    for fn in (*functions, jaxbez.to_dataframe, jaxbez.to_arrow):
        with pytest.raises(ValueError, match=r"do not start and end as these scenarios do"):
            fn(other, solution)
    # A length-objective solve's cost is its length: with the energy config, an error.
    as_length = solution.replace(cost=solution.length)
    with pytest.raises(ValueError, match=r"cost is not its energy: .* another objective"):
        jaxbez.sensitivity(BASE, as_length)
    codes = np.asarray(jaxbez.derivative_status(BASE, solution))  # the right pair works
    assert codes.shape == (4,)
    assert len(jaxbez.to_dataframe(BASE, solution)) == 4


def _unvalidated(**changes):
    """BASE with fields changed and no validation (as a JAX transformation builds it)."""
    leaves = [np.asarray(changes.get(name, FIELDS[name])) for name in scenarios.FIELDS]
    return jax.tree.unflatten(jax.tree.structure(BASE), leaves)


@pytest.mark.slow
def test_a_scenario_built_without_validation_is_not_attempted_nor_certified():
    start = FIELDS["start"].copy()
    start[1, 0] = FIELDS["centre"][1] + [1.5 * FIELDS["radius"][1], 0.0, 0.0]
    radius = FIELDS["radius"].copy()
    radius[2] = -radius[2]  # squared in every row: it would solve as +radius
    bad = _unvalidated(start=start, radius=radius)
    with pytest.raises(ValueError):
        scenarios.validate(bad)
    np.testing.assert_array_equal(scenarios.is_valid(bad), [True, False, False, True])
    solution = jaxbez.solve(bad)
    status = np.asarray(solution.status)
    assert status[1] == status[2] == int(jaxbez.Status.INVALID_INPUT)
    assert not np.asarray(solution.success)[1:3].any()
    assert np.isnan(np.asarray(solution.cost)[1:3]).all()
    # The certified check re-checks the scenario: the valid scenarios' paths put on the
    # invalid ones are still refused (the others still pass).
    honest = jaxbez.solve(BASE)
    assert np.asarray(honest.success).all()
    violation, _ = jaxbez.solver.certify(np.asarray(honest.free), bad)
    violation = np.asarray(violation)
    assert np.isinf(violation[1:3]).all()
    np.testing.assert_allclose(violation[[0, 3]], np.asarray(honest.max_violation)[[0, 3]])
    # verify re-derives it independently: the outside start by its airspace margin, the
    # negative radius by the limits' signs.
    passed = np.asarray(jaxbez.verify.verify(bad, honest.ctrl).passed)
    np.testing.assert_array_equal(passed, [True, False, False, True])
