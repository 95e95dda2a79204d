"""Tests of jaxbez.solver.config: validation and the fields that change compiled code."""

import dataclasses

import pytest

from jaxbez.solver import SolverConfig


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (dict(inner="bfgs"), "inner"),
        (dict(max_steps=0), "max_steps"),
        (dict(separation_search_every=0), "separation_search_every"),
        (dict(group_size=0), "group_size"),
        (dict(linesearch="zoom"), "linesearch"),
        (dict(penalty_growth=1.0), "penalty_growth"),
        (dict(constraint_margin=-1e-3), "constraint_margin"),
        (dict(feasibility_tol=float("nan")), "feasibility_tol"),
        (dict(active_set_passes=-1), "active_set_passes"),
        (dict(active_set_passes=51), "active_set_passes"),
        (dict(active_set_passes=2.0), "active_set_passes"),
    ],
)
def test_bad_config_raises_value_error(changes, message):
    with pytest.raises(ValueError, match=message):
        SolverConfig(**changes)


def test_compiled_resets_the_host_fields_only():
    host = dict(num_starts=4, random_spread=10.0, seed=3, batch_size=32, repair=False,
                screen=False, progress=True)  # fmt: skip
    config = SolverConfig(**host, max_steps=120)
    key = config.compiled()
    # Host-side fields do not change the key; every other field does.
    assert key == SolverConfig(max_steps=120).compiled() == SolverConfig(max_steps=120)
    assert key != SolverConfig().compiled()
    marked = {f.name for f in dataclasses.fields(SolverConfig) if f.metadata.get("host")}
    assert marked == set(host)
    assert hash(key) == hash(SolverConfig(max_steps=120))


@pytest.mark.parametrize(
    ("batch_size", "group_size", "lanes"), [(256, 64, 256), (1, 64, 64), (65, 64, 128), (3, 2, 4)]
)
def test_lanes_are_batch_size_rounded_up_to_whole_groups(batch_size, group_size, lanes):
    assert SolverConfig(batch_size=batch_size, group_size=group_size).lanes == lanes
