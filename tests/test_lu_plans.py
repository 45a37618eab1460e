"""Planned factorizations of BDF's Newton matrix against the dense elimination.

:func:`factor_planned` must return :func:`factor_newton_matrix`'s factors bit for bit -
for the vehicle's Jacobians over step sizes that pivot differently, for random matrices
of one pattern with exact zeros inside it, across a change of pattern, with plans
evicted - and a hold integrated with plans must equal the same hold without any.
"""

from __future__ import annotations

import numpy as np
import pytest

import ccdmpc.integrate.bdf as bdf
from ccdmpc.integrate.lu_plans import factor_newton_matrix, factor_planned, new_plans, set_pattern
from ccdmpc.integrate.plant import Plant
from ccdmpc.model import build_model
from ccdmpc.model.hold_functions import HoldFunctions
from ccdmpc_problems.hev.system import build_system
from tests.conftest import hev_start


def _used(ints, vals, n):
    """The parts of a factorization that a solve reads (the rest is never written)."""
    nl, nu = ints[2 * n], ints[3 * n + 1]
    li, ui = 3 * n + 2, 3 * n + 2 + n * n
    return (ints[:li], ints[li:li + nl], ints[ui:ui + nu], vals[:nl],
            vals[n * n:n * n + nu], vals[2 * n * n:])


def _assert_same(J, c, plans):
    n = J.shape[0]
    for a, b in zip(_used(*factor_newton_matrix(J, c), n), _used(*factor_planned(J, c, plans), n),
                    strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.fixture(scope="module")
def jacobians():
    """The vehicle's eliminated Jacobian at states scattered around its start."""
    model, u, xs, x = hev_start(seed=5)
    functions = HoldFunctions(model, u)
    xd0 = x[model.dynamic_index]
    rng = np.random.default_rng(8)
    return [np.ascontiguousarray(functions.jac(0.0, xd0 + 0.01 * (np.abs(xd0) + 1.0)
                                               * rng.normal(size=xd0.size)))
            for _ in range(12)]


def test_planned_factors_equal_the_dense_ones_for_the_vehicle(jacobians):
    n = jacobians[0].shape[0]
    plans = new_plans(n)
    pivoted = set()
    for _ in range(2):  # the second pass runs on the plans the first one made
        for J in jacobians:
            set_pattern(J, plans)
            for c in np.geomspace(1e-7, 1.0, 15):
                _assert_same(J, c, plans)
                pivoted.add(factor_newton_matrix(J, c)[0][:n].tobytes())
    assert len(pivoted) > 3 and (plans.used > 0).sum() >= 3  # several pivot sequences


def test_planned_factors_equal_the_dense_ones_for_one_pattern_with_zeros(rng):
    n = 30
    mask = rng.random((n, n)) < 0.12
    plans = new_plans(n, slots=3)  # fewer plans than pivot sequences: evictions
    for trial in range(60):
        J = np.where(mask, rng.normal(scale=10.0 ** rng.uniform(-2, 4), size=(n, n)), 0.0)
        if trial % 3 == 0:  # an exact zero inside the pattern (the pattern changes)
            rows, cols = np.nonzero(mask)
            J[rows[trial % rows.size], cols[trial % cols.size]] = 0.0
        if trial == 30:  # another pattern altogether
            mask = rng.random((n, n)) < 0.2
        set_pattern(J, plans)
        for c in (1e-4, 1e-2, 0.3, 5.0):
            _assert_same(J, c, plans)


def test_a_hold_with_plans_equals_a_hold_without(monkeypatch):
    model, u, xs, x = hev_start(seed=2)
    grid = np.linspace(0.0, 0.5, 6)
    planned = Plant(build_model(build_system(25.0))).hold(0.0, 0.5, x, u, grid)
    monkeypatch.setattr(bdf, "new_plans", lambda n: new_plans(n, slots=0))
    dense = Plant(build_model(build_system(25.0))).hold(0.0, 0.5, x, u, grid)
    assert planned.success and dense.success
    np.testing.assert_array_equal(planned.samples, dense.samples)
    np.testing.assert_array_equal(planned.step_states, dense.step_states)
    assert planned.n_rhs == dense.n_rhs
