"""Tests of jaxbez.solver._kernel: the compiled kernels factorise no more than the pool's
guard assumes (jaxbez._threads.factorisation_guard), for every method."""

import math

import numpy as np
import pytest

from jaxbez import problem, scenarios
from jaxbez._threads import SPLIT_ELEMENTS
from jaxbez.solver import SolverConfig, _kernel

FACTORISATIONS = ("cholesky", "eigh", "lu", "svd", "qr", "schur")


def _sub_jaxprs(value):
    if hasattr(value, "eqns"):
        yield value
    elif hasattr(value, "jaxpr") and hasattr(value.jaxpr, "eqns"):
        yield value.jaxpr
    elif isinstance(value, tuple | list):
        for item in value:
            yield from _sub_jaxprs(item)


def factorised_elements(jaxpr) -> list[tuple[str, int]]:
    """``(primitive, matrix elements of its operand)`` of every batched factorisation in
    ``jaxpr`` and the programs nested in it (loops, branches, custom rules)."""
    found = []
    for eqn in jaxpr.eqns:
        if eqn.primitive.name in FACTORISATIONS:
            found.append((eqn.primitive.name, math.prod(eqn.invars[0].aval.shape)))
        for value in eqn.params.values():
            for sub in _sub_jaxprs(value):
                found += factorised_elements(sub)
    return found


def traced(jitted, *args):
    """The jaxpr of a jitted kernel (its own compiler options keep it top-level)."""
    return jitted.trace(*args).jaxpr.jaxpr


@pytest.mark.parametrize("method", ["augmented-lagrangian", "sqp"])
def test_a_groups_factorisations_are_its_lanes_model_matrices(method):
    config = SolverConfig(method=method, group_size=8).compiled()
    scen = scenarios.generate(0, config.group_size, "paper")
    x0 = np.asarray(problem.initial_guess(scen))
    size = x0[0].size
    state = _kernel.initial_state(config, x0, scen)
    segment = _kernel.compiled_segment(config)._jitted
    found = factorised_elements(traced(segment, state, x0, scen))
    assert found, "the segment factorises its model matrices"
    bound = config.group_size * size * size
    assert max(elements for _, elements in found) <= bound, found
    # So the default group's calls on the paper's shapes are never split over XLA's pool
    # (the guard lets them run freely).
    assert SolverConfig().group_size * size * size < SPLIT_ELEMENTS


def test_the_start_and_check_kernels_factorise_nothing():
    config = SolverConfig(group_size=8).compiled()
    scen = scenarios.generate(0, config.group_size, "paper")
    x0 = np.asarray(problem.initial_guess(scen))
    state = _kernel.initial_state(config, x0, scen)
    fresh = np.ones(config.group_size, bool)
    start = _kernel.compiled_start(config)._jitted
    assert factorised_elements(traced(start, state, x0, scen, fresh)) == []
    check = _kernel.compiled_check(config)._jitted
    z = np.zeros((config.group_size, x0[0].size))
    assert factorised_elements(traced(check, z, x0, scen)) == []
