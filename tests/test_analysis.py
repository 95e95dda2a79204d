"""Tests of jaxbez.analysis against scipy, closed forms and hand counts."""

import numpy as np
import pytest
from scipy.stats import binomtest

from jaxbez import analysis, scenarios
from jaxbez.analysis import (
    CAUSES,
    agreement,
    distribution,
    failure_causes,
    objective_differences,
    wilson_interval,
)


@pytest.mark.parametrize(("k", "n"), [(221, 252), (0, 10), (10, 10), (3, 7), (1000, 4096)])
@pytest.mark.parametrize("confidence", [0.9, 0.95])
def test_wilson_interval_matches_scipy(k, n, confidence):
    expected = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    np.testing.assert_allclose(
        wilson_interval(k, n, confidence=confidence),
        (expected.low, expected.high),
        rtol=1e-9,
        atol=1e-12,
    )


@pytest.mark.parametrize("n", [1, 7, 252, 10**5])
def test_wilson_interval_ends_are_exact_at_none_and_all(n):
    assert wilson_interval(0, n)[0] == 0.0 and wilson_interval(0, n)[1] > 0.0
    assert wilson_interval(n, n)[1] == 1.0 and wilson_interval(n, n)[0] < 1.0


def test_agreement_and_objective_differences():
    first = np.array([1, 1, 0, 0, 1], bool)
    second = np.array([1, 0, 1, 0, 1], bool)
    counts = agreement(first, second)
    assert tuple(counts) == (2, 1, 1, 1)
    rel = objective_differences(
        [2.0, 5.0, 1.0, 1.0, 3.0], [1.0, 1.0, 1.0, 1.0, 4.0], first & second
    )
    np.testing.assert_allclose(rel, [1.0, -0.25])


def test_bad_input_raises():
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(5, 4)
    with pytest.raises(ValueError, match="arrays"):
        agreement([True], [True, False])


# ------------------------------------------------------------ failure causes


def test_failure_causes_order_and_contradictions():
    success = np.array([1, 0, 0, 0, 0, 0, 1], bool)
    clearance = np.array([100.0, 30.0, 100.0, 100.0, 70.0, 100.0, 30.0])
    kinematic = np.array([0.5, 2.0, 2.0, 0.5, 0.5, 0.5, 0.5])
    found = np.array([0, 0, 0, 1, 0, 0, 0], bool)
    causes = failure_causes(
        success,
        clearance=clearance,
        min_separation=60.0,
        kinematic=kinematic,
        found_elsewhere=found,
    )
    assert list(causes) == [
        "",
        "infeasible-clearance",
        "infeasible-kinematics",
        "solver",
        "nearly-infeasible",
        "unexplained",
        "contradiction",
    ]
    assert set(causes) - {""} <= set(CAUSES)
    with pytest.raises(ValueError, match="share"):
        failure_causes(
            success[:3],
            clearance=clearance,
            min_separation=60.0,
            kinematic=kinematic,
            found_elsewhere=found,
        )


def test_distribution():
    d = distribution([100, 150, 200, 300, 400])
    assert (d.median, d.minimum, d.maximum) == (200, 100, 400)
    assert d.in_range == pytest.approx(0.6)
    assert np.isnan(distribution([]).median)


def test_the_proofs_former_names_here_are_deprecated_aliases():
    from jaxbez import analysis, feasibility

    with pytest.warns(DeprecationWarning, match="jaxbez.feasibility.clearance_bound"):
        assert analysis.clearance_bound is feasibility.clearance_bound
    with pytest.raises(AttributeError):
        analysis.no_such_name  # noqa: B018


def test_an_end_proof_is_its_own_cause_and_never_a_success():
    success = np.array([False, False, True, False])
    ends = np.array([True, False, True, False])
    causes = failure_causes(
        success,
        clearance=np.full(4, 500.0),
        min_separation=60.0,
        kinematic=np.zeros(4),
        found_elsewhere=np.array([False, True, False, False]),
        ends=ends,
    )
    # Proven at the ends; found elsewhere; a contradiction (solved, yet proven); unexplained.
    assert list(causes) == ["infeasible-ends", "solver", "contradiction", "unexplained"]
    scen = scenarios.generate(0, 3, "paper")
    assert not analysis.ends_infeasible(scen).any()
    inside = scen.replace(
        zone_centre=np.asarray(scen.start)[:, :1],  # a sphere on each first start point
        zone_radius=np.full((3, 1), 50.0),
        zone_floor=np.full((3, 1), np.nan),
        zone_ceiling=np.full((3, 1), np.nan),
    )
    assert analysis.ends_infeasible(inside).all()
