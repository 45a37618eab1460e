"""The condensed exact-hold MPC against references: its sparse form, the direct-Clarabel
oracle (built from the declared problem data only), cvxpy's own path and an independent
matrix exponential.

Instances: six MPC calls captured from a closed loop of the HEV base design over the first
300 s of UDDS (``tests/data/hev_mpc_instances.npz``: the linearization point, the reference,
the sinks, phi_3 (the same in every call), and the prediction model's algebraic set); the
linearization is recomputed from them.
"""

from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sla

from ccdmpc.linearization import linearize
from ccdmpc.mpc import MPCSettings, make_controller
from ccdmpc.mpc.exact_hold import ExactHoldMPC
from ccdmpc.mpc.hold_maps import eliminate_algebraic, hold_maps
from ccdmpc.study.evaluate import problem_model
from ccdmpc_problems.hev import BASE_DESIGN
from tests.oracles.direct_qp import DirectClarabelMPC
from tests.oracles.sparse_hold import solve_sparse_hold

DATA = np.load(Path(__file__).parent / "data" / "hev_mpc_instances.npz")
CALLS = range(DATA["x"].shape[0])
#: Tight Clarabel settings for the comparisons (both forms).
TIGHT = {"max_iter": 400, "tol_gap_abs": 1e-13, "tol_gap_rel": 1e-14, "tol_feas": 1e-12,
         "tol_ktratio": 1e-11, "static_regularization_constant": 1e-10}


@pytest.fixture(scope="module")
def hev():
    model, spec = problem_model("hev", BASE_DESIGN)
    assert np.all(DATA["weight"] == DATA["weight"][0])
    settings = MPCSettings(tracking_weight=float(DATA["weight"][0]))
    mpc = make_controller(model, spec, settings, DATA["prediction_algebraic"])
    assert isinstance(mpc, ExactHoldMPC)
    return model, spec, mpc


def instance(model, k):
    """``(lin, x_now, u_last, reference, sinks)`` of captured call ``k``."""
    lin = linearize(model, DATA["x"][k], DATA["u"][k], DATA["xs"][k])
    return lin, DATA["x"][k], DATA["u"][k], DATA["reference"][k], DATA["sinks"][k]


def maps_of(mpc, lin, sinks, method="exact"):
    r = lin.V @ np.asarray(sinks)[0] + lin.W
    return hold_maps(lin, mpc.formulation.dyn, mpc.formulation.alg, mpc.settings.dt_s, r, method)


def tight_plan(mpc, lin, x, u, ref, sinks):
    """The condensed plan with tight solver settings."""
    original = mpc.solver_attempts
    mpc.solver_attempts = lambda: [{**TIGHT, "iterative_refinement_enable": True}]
    try:
        return mpc.solve(lin, x, u, ref, sinks)
    finally:
        mpc.solver_attempts = original


def assert_same_optimum(mpc, plan, other, rel_objective, input_error, state_error=1e-4):
    """Same objective, same applied inputs, same predicted dynamic states (relative to
    1 + |x|: the fast currents follow input differences at the solver's tolerance)."""
    assert plan.success and other.success
    assert plan.objective == pytest.approx(other.objective, rel=rel_objective)
    applied = mpc.settings.inputs_applied
    error = np.abs(plan.inputs[:applied] - other.inputs[:applied]) / mpc.formulation.input_range
    assert error.max() <= input_error
    # the plan's predicted dynamic states are the other's (same inputs)
    scale = 1.0 + np.abs(other.states[:applied + 1, mpc.formulation.dyn])
    assert np.all(np.abs(plan.states[:applied + 1, mpc.formulation.dyn]
                         - other.states[:applied + 1, mpc.formulation.dyn]) <= state_error * scale)


@pytest.mark.parametrize("k", CALLS)
def test_condensed_optimum_equals_the_sparse_form_of_the_same_discretization(hev, k):
    model, spec, mpc = hev
    lin, x, u, ref, sinks = instance(model, k)
    plan = tight_plan(mpc, lin, x, u, ref, sinks)
    sparse = solve_sparse_hold(mpc, maps_of(mpc, lin, sinks), lin, x, u, ref, TIGHT)
    # the input-change penalty of 1e4 spreads the Hessian over more orders of magnitude:
    # the two forms then agree to 2.4e-6 of an input's range (measured), not 1e-6
    assert_same_optimum(mpc, plan, sparse, 1e-8, 1e-5, 1e-3)


@pytest.mark.parametrize("k", CALLS)
def test_condensed_optimum_equals_the_direct_clarabel_oracle(hev, k):
    """The oracle shares only the declared data: its own elimination, ``expm``, band,
    ties, bounds (with ``S >= 0``), input terms and energy price."""
    model, spec, mpc = hev
    lin, x, u, ref, sinks = instance(model, k)
    oracle = DirectClarabelMPC(model, spec, mpc.settings, DATA["prediction_algebraic"])
    direct = oracle.solve(lin, x, u, ref, sinks)
    plan = tight_plan(mpc, lin, x, u, ref, sinks)
    assert_same_optimum(mpc, plan, direct, 1e-8, 1e-5, 1e-3)
    applied = mpc.settings.inputs_applied
    np.testing.assert_allclose(direct.hold_means[:applied], plan.hold_means[:applied],
                               rtol=1e-3, atol=1e-3)


@pytest.mark.parametrize("k", [0, 3])
def test_clarabel_path_data_are_cvxpys_problem_data(hev, k):
    """The Clarabel path's data are exactly what cvxpy's own chain produces."""
    model, spec, mpc = hev
    lin, x, u, ref, sinks = instance(model, k)
    values = mpc.parameter_values(maps_of(mpc, lin, sinks), lin, x, u, ref)
    for p, v in values.items():
        p.value = v
    data, _, inverse = mpc.qp.problem.get_problem_data(cp.CLARABEL)
    a, b, q, offset = mpc.clarabel.data(values)
    A = mpc.clarabel.A_pattern.copy()
    A.data = a
    assert abs(A - data["A"]).max() <= 1e-12 * max(1.0, abs(data["A"]).max())
    np.testing.assert_allclose(b, data["b"], rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(q, data["c"], rtol=1e-13, atol=1e-12)
    assert offset == pytest.approx(inverse[-1]["offset"], rel=1e-13, abs=1e-12)
    assert abs(mpc.clarabel.P - sp_triu(data["P"])).max() == 0.0


def sp_triu(P):
    import scipy.sparse as sp

    return sp.triu(sp.csc_matrix(P)).tocsc()


def test_clarabel_path_solve_is_cvxpys_solve(hev):
    model, spec, mpc = hev
    lin, x, u, ref, sinks = instance(model, 2)
    values = mpc.parameter_values(maps_of(mpc, lin, sinks), lin, x, u, ref)
    options = {**TIGHT, "iterative_refinement_enable": True}
    result = mpc.clarabel.solve(values, [mpc.qp.u], options)
    for p, v in values.items():
        p.value = v
    mpc.qp.problem.solve(solver=cp.CLARABEL, **options)
    assert result.objective == pytest.approx(mpc.qp.problem.value, rel=1e-10)
    applied = mpc.settings.inputs_applied * model.n_inputs  # (the last stages' are flat)
    error = np.abs(result.values[mpc.qp.u] - mpc.qp.u.value)[:applied]
    assert np.max(error / np.tile(mpc.formulation.input_range, mpc.settings.inputs_applied)) <= 1e-6


@pytest.mark.parametrize("k", [1, 4])
def test_hold_maps_are_van_loans_exponential(hev, k):
    """Step and step mean equal one ``expm`` of ``[[Z, I], [0, 0]]`` (Van Loan)."""
    model, spec, mpc = hev
    lin, x, u, ref, sinks = instance(model, k)
    r = lin.V @ sinks[0] + lin.W
    f = mpc.formulation
    F, H, _ = eliminate_algebraic(lin.A.toarray(), lin.B.toarray(), lin.C, r, f.dyn, f.alg)
    n, q = F.shape[0], F.shape[0] + H.shape[1]
    big = np.zeros((2 * q, 2 * q))
    big[:n, :n], big[:n, n:q], big[:q, q:] = F, H, np.eye(q)  # dt = 1 s
    E = sla.expm(big)
    maps = maps_of(mpc, lin, sinks)
    for ours, exact in ((maps.step, E[:n, :q]), (maps.mean, E[:n, q:])):
        assert np.abs(ours - exact).max() <= 1e-9 * np.abs(exact).max()
    rows = np.arange(3 * n, dtype=float).reshape(3, n)
    np.testing.assert_allclose(maps.mean_left(rows), rows @ maps.mean[:, :n], rtol=1e-12,
                               atol=1e-12 * np.abs(rows @ maps.mean[:, :n]).max())


def test_a_failed_first_attempt_is_retried_and_counted_and_never_leaks(hev):
    model, spec, mpc = hev
    lin, x, u, ref, sinks = instance(model, 3)
    original = mpc.solver_attempts
    first = {**original()[0], "max_iter": 1}
    mpc.solver_attempts = lambda: [first, *original()[1:]]
    before = mpc.retries
    seen = []
    solve = mpc.clarabel.solve

    def recording(values, wanted, options=None):
        out = solve(values, wanted, options)
        seen.append(mpc.clarabel.solver.get_settings().max_iter)
        return out

    mpc.clarabel.solve = recording
    try:
        for _ in range(2):
            assert mpc.solve(lin, x, u, ref, sinks).success
    finally:
        mpc.solver_attempts = original
        del mpc.clarabel.solve
    assert mpc.retries == before + 2
    assert seen == [1, 200, 1, 200]  # every call starts from its first attempt's settings


def test_a_solver_error_is_a_failed_plan(hev, monkeypatch):
    import ccdmpc.mpc.clarabel_path as clarabel_path

    model, spec, mpc = hev
    lin, x, u, ref, sinks = instance(model, 0)

    class Broken:
        def __init__(self, *args, **kwargs):
            pass

        def update(self, **kwargs):
            pass

        def solve(self):
            raise RuntimeError("forced failure")

    monkeypatch.setattr(mpc.clarabel, "solver", Broken())
    monkeypatch.setattr(clarabel_path.clarabel, "DefaultSolver", Broken)
    plan = mpc.solve(lin, x, u, ref, sinks)
    assert not plan.success and "forced failure" in plan.status
    monkeypatch.undo()
    assert mpc.solve(lin, x, u, ref, sinks).success  # the solver is rebuilt


def test_shaping_terms_scale_with_a_larger_tracking_weight():
    """max(1, phi_3 / reference): stated weights at and below the reference, scaled above."""
    for weight, scale in ((10.0, 1.0), (100.0, 1.0), (1000.0, 10.0), (1e5, 1000.0)):
        s = MPCSettings(tracking_weight=weight)
        assert s.shaping_scale == scale
        assert s.change_weight == s.input_change_weight * scale
        assert s.effort_weight == s.input_effort_weight * scale
        assert s.price_weight == s.energy_price_scale * scale
    assert MPCSettings(tracking_weight=1e4, shaping_reference_weight=0.0).shaping_scale == 1.0
    with pytest.raises(ValueError, match="shaping_reference_weight"):
        MPCSettings(shaping_reference_weight=-1.0)


@pytest.mark.parametrize("k", [0, 2])
def test_ten_times_phi_3_is_ten_times_the_reference_cost(hev, k):
    """Dividing the phi_3 = 1000 cost by 10 gives the phi_3 = 100 cost with the bound
    weights at a tenth (tracking, shaping terms and energy prices all scale): same optimum,
    a tenth of the objective, when no soft bound is active (checked on the plans'
    slack-free predictions)."""
    from dataclasses import replace

    model, spec, mpc = hev
    lin, x, u, ref, sinks = instance(model, k)
    big = make_controller(model, spec, replace(mpc.settings, tracking_weight=1000.0),
                          DATA["prediction_algebraic"])
    ref_weight = make_controller(model, spec, replace(mpc.settings, tracking_weight=100.0),
                                 DATA["prediction_algebraic"])
    plan_big = tight_plan(big, lin, x, u, ref, sinks)
    plan_ref = tight_plan(ref_weight, lin, x, u, ref, sinks)
    for b in spec.bounds:  # the bounds are inactive, so their weights play no part
        i = model.state_names.index(b.state)
        assert np.all((plan_ref.states[1:, i] >= b.lower) & (plan_ref.states[1:, i] <= b.upper))
    assert plan_big.objective == pytest.approx(10 * plan_ref.objective, rel=1e-6)
    assert_same_optimum(mpc, plan_big, replace(plan_ref, objective=10 * plan_ref.objective),
                        1e-6, 1e-5, 1e-3)


def test_condensed_optimum_equals_the_oracle_at_a_scaled_phi_3(hev):
    model, spec, mpc = hev
    from dataclasses import replace

    settings = replace(mpc.settings, tracking_weight=1000.0)
    lin, x, u, ref, sinks = instance(model, 1)
    condensed = make_controller(model, spec, settings, DATA["prediction_algebraic"])
    direct = DirectClarabelMPC(model, spec, settings, DATA["prediction_algebraic"])
    assert_same_optimum(mpc, tight_plan(condensed, lin, x, u, ref, sinks),
                        direct.solve(lin, x, u, ref, sinks), 1e-8, 1e-5, 1e-3)
