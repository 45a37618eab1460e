"""The compiled plant against the Python path it replaces.

* :class:`HoldFunctions`' right-hand side equals :meth:`GraphModel.dynamic_derivative` to
  rounding, and its Jacobian equals :meth:`GraphModel.dynamic_jacobian` and a central
  finite difference of the right-hand side;
* the batched states and flows of a hold's nodes (the energy audit) equal
  :meth:`GraphModel.full_state_and_flows` point by point;
* :class:`CompiledBDF` takes the steps of scipy's BDF (same counts, same states to
  rounding), and :meth:`Plant.hold` gives the result of the Python path;
* the generated and vectorized edge parameters equal their scalar calls.

The operating points are taken along an open-loop hold of the HEV from its initial state
with inputs perturbed from the nominal ones, so that every edge carries a flow.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ccdmpc.graph.nonlinear import SmoothTable, offset_sigmoid, offset_sigmoid_derivative
from ccdmpc.integrate.bdf import BDFStart, CompiledBDF, LapackBDF
from ccdmpc.integrate.bdf_steps import run_steps
from ccdmpc.integrate.plant import Plant
from ccdmpc.model import build_model
from ccdmpc.model.hold_functions import HoldFunctions
from tests.conftest import central_difference, hev_start


@pytest.fixture(scope="module")
def points():
    """``(model, u, xs, [full states])`` along a 0.5 s hold with perturbed inputs."""
    model, u, xs, x = hev_start(seed=3)
    result = Plant(model, compiled=False).hold(0.0, 0.5, x, u, np.array([0.1, 0.25, 0.5]))
    assert result.success
    states = [x] + [model.full_state(s, u, xs) for s in result.samples]
    return model, u, xs, states


def test_compiled_rhs_equals_the_python_path(points):
    model, u, xs, states = points
    functions = HoldFunctions(model, u)
    for x in states:
        xd = x[model.dynamic_index]
        expected = model.dynamic_derivative(xd, u, xs)
        got = functions.rhs(0.0, xd)
        scale = np.abs(expected) + 1e-9 * np.abs(expected).max()
        assert np.max(np.abs(got - expected) / scale) < 1e-8
        np.testing.assert_allclose(functions.z[: model.n_states], x, rtol=1e-9, atol=1e-9)


def test_compiled_jacobian_equals_the_python_path_and_finite_differences(points):
    model, u, xs, states = points
    functions = HoldFunctions(model, u)
    for x in states[1:]:
        xd = x[model.dynamic_index]
        got = functions.jac(0.0, xd)
        expected = model.dynamic_jacobian(xd, u, xs)
        assert np.max(np.abs(got - expected)) <= 1e-10 * np.abs(expected).max()
        numeric = central_difference(lambda v: model.dynamic_derivative(v, u, xs), xd)
        err = np.abs(got - numeric) / (np.abs(numeric) + 1e-3 * np.abs(numeric).max())
        assert np.max(err) < 1e-4


def test_batched_states_and_flows_equal_the_pointwise_measurement(points):
    model, u, xs, states = points
    functions = HoldFunctions(model, u)
    functions.rhs(0.0, states[0][model.dynamic_index])  # the factorization at this input
    XD = np.array([x[model.dynamic_index] for x in states])
    got_x, got_flows = functions.states_and_flows(XD, np.zeros(len(states)))
    for k, x in enumerate(states):
        full, flows = model.full_state_and_flows(x[model.dynamic_index], u, xs)
        np.testing.assert_allclose(got_x[k], full, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(got_flows[k], flows, rtol=1e-7,
                                   atol=1e-9 * np.abs(flows).max())


def test_compiled_bdf_takes_scipys_steps(points):
    model, u, xs, states = points
    functions = HoldFunctions(model, u)
    y0 = states[0][model.dynamic_index]
    ref = solve_ivp(functions.rhs, (0.0, 0.2), y0, method=LapackBDF, jac=functions.jac,
                    rtol=1e-5, atol=1e-5, dense_output=True)
    solver = CompiledBDF(functions.rhs, 0.0, y0, 0.2, rhs=functions.rhs, jac=functions.jac,
                         rtol=1e-5, atol=1e-5)
    samples = np.linspace(0.01, 0.2, 20)
    ok, _, times, steps, dense = run_steps(solver, samples, functions.compiled_rhs(y0))
    assert ok
    assert times.size == ref.t.size - 1
    assert solver.nfev == ref.nfev and solver.njev == ref.njev
    np.testing.assert_allclose(times, ref.t[1:], rtol=1e-9)
    scale = 1e-5 + 1e-5 * np.abs(ref.y.T[1:])
    assert np.max(np.abs(steps - ref.y.T[1:]) / scale) < 1e-3
    scale = 1e-5 + 1e-5 * np.abs(dense)
    assert np.max(np.abs(dense - ref.sol(samples).T) / scale) < 1e-3


def _two_runs(points, builders):
    """The hold from ``states[1]`` with each of two solvers (``build(functions, y0)`` ->
    ``(solver, compiled right-hand side or None)``): their accepted steps, states, samples
    and counts must be equal bit for bit; returns each solver's start (as built)."""
    model, u, xs, states = points
    y0 = states[1][model.dynamic_index]
    samples = np.linspace(0.01, 0.2, 20)
    starts, runs = [], []
    for build in builders:
        solver, compiled = build(HoldFunctions(model, u), y0)
        starts.append((solver.h_abs, solver.newton_tol, solver.D[:2].copy(), solver.J.copy(),
                       solver.alpha, solver.gamma, solver.error_const, solver.nfev,
                       solver.njev))
        runs.append((run_steps(solver, samples, compiled), solver.nfev, solver.njev,
                     solver.nlu))
    (a, *counts_a), (b, *counts_b) = runs
    assert a[0] and b[0] and counts_a == counts_b
    for got, want in zip(a[2:], b[2:], strict=True):
        np.testing.assert_array_equal(got, want)
    return starts


def test_the_lean_start_is_scipys_start_and_takes_the_same_steps(points):
    """BDFStart leaves what scipy's BDF.__init__ leaves (bit for bit), so the steps match."""
    start_a, start_b = _two_runs(points, [
        lambda f, y0: (CompiledBDF(f.rhs, 0.0, y0, 0.2, rhs=f.rhs, jac=f.jac, rtol=1e-5,
                                   atol=1e-5, max_step=0.5), f.compiled_rhs(y0)),
        lambda f, y0: (BDFStart(f.rhs, f.jac, 0.0, y0, 0.2, rtol=1e-5, atol=1e-5,
                                max_step=0.5), f.compiled_rhs(y0))])
    for a, b in zip(start_a, start_b, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_lean_start_rejects_what_scipy_rejects():
    def rhs(t, y):
        return -y

    def jac(t, y):
        return -np.eye(y.size)

    with pytest.raises(ValueError, match="finite"):
        BDFStart(rhs, jac, 0.0, np.array([np.nan]), 1.0, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="max_step"):
        BDFStart(rhs, jac, 0.0, np.ones(2), 1.0, rtol=1e-5, atol=1e-5, max_step=0.0)
    with pytest.raises(ValueError, match="atol"):
        BDFStart(rhs, jac, 0.0, np.ones(2), 1.0, rtol=1e-5, atol=np.ones(3))
    with pytest.raises(ValueError, match="shape"):
        BDFStart(rhs, lambda t, y: np.eye(3), 0.0, np.ones(2), 1.0, rtol=1e-5, atol=1e-5)


def test_a_compiled_hold_equals_the_python_hold(points):
    model, u, xs, states = points
    x0 = states[1]
    grid = np.arange(1, 21) * 0.01
    fast = Plant(model).hold(0.0, 0.2, x0, u, grid)
    slow = Plant(model, compiled=False).hold(0.0, 0.2, x0, u, grid)
    assert fast.success and slow.success
    assert fast.step_times.size == slow.step_times.size
    assert fast.n_rhs == slow.n_rhs and fast.n_jac == slow.n_jac
    np.testing.assert_allclose(fast.x, slow.x, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(fast.samples, slow.samples, rtol=1e-7, atol=1e-8)


def test_vectorized_parameter_helpers_equal_their_scalar_calls(rng):
    x = np.sort(rng.uniform(-2.0, 12.0, 50))
    table = SmoothTable(np.arange(11.0), rng.uniform(0.0, 5.0, 11))
    np.testing.assert_array_equal(table(x), [table(float(v)) for v in x])
    np.testing.assert_allclose(offset_sigmoid(x), [offset_sigmoid(float(v)) for v in x],
                               rtol=1e-15, atol=1e-16)
    np.testing.assert_allclose(offset_sigmoid_derivative(x),
                               [offset_sigmoid_derivative(float(v)) for v in x], rtol=1e-14,
                               atol=1e-15)
    assert isinstance(offset_sigmoid(0.3), float) and isinstance(table(3.3), float)


def test_sparse_newton_factorization_solves_like_lapack(points, rng):
    from ccdmpc.integrate.lu_plans import factor_newton_matrix
    from ccdmpc.model.sparse_lu import solve_factored

    model, u, xs, states = points
    functions = HoldFunctions(model, u)
    J = functions.jac(0.0, states[1][model.dynamic_index])
    for c in (1e-6, 1e-3, 0.1):
        M = np.eye(J.shape[0]) - c * J
        b = rng.normal(size=J.shape[0])
        ints, vals = factor_newton_matrix(J, c)
        x = b.copy()
        solve_factored(ints, vals, x)
        np.testing.assert_allclose(x, np.linalg.solve(M, b), rtol=1e-9,
                                   atol=1e-12 * np.abs(x).max())


def test_a_model_without_algebraic_states_runs_compiled():
    from ccdmpc_problems.toys.thermal_loop import build_system as thermal_loop

    model = build_model(thermal_loop())
    assert model.algebraic_index.size == 0
    u, xs = model.input_nominal.copy(), model.sink_values(0.0)
    x = model.initial_state.copy()
    functions = HoldFunctions(model, u)
    xd = x[model.dynamic_index]
    np.testing.assert_allclose(functions.rhs(0.0, xd), model.dynamic_derivative(xd, u, xs),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(functions.jac(0.0, xd), model.dynamic_jacobian(xd, u, xs),
                               rtol=1e-12, atol=1e-12)
    assert functions.n_fallback == 0


def test_compiled_step_loop_passes_a_right_hand_side_error_through():
    from ccdmpc.model.algebraic import AlgebraicSolveError

    def rhs(t, y):
        if t > 0.5:
            raise AlgebraicSolveError(f"no solution at t = {t:g}")
        return -y

    def jac(t, y):
        return -np.eye(y.size)

    solver = CompiledBDF(rhs, 0.0, np.ones(3), 1.0, rhs=rhs, jac=jac, rtol=1e-6, atol=1e-6)
    with pytest.raises(AlgebraicSolveError, match="no solution"):
        run_steps(solver, np.array([0.1]))
    solver = CompiledBDF(rhs, 0.0, np.ones(3), 0.4, rhs=rhs, jac=jac, rtol=1e-8, atol=1e-8)
    ok, _, times, states, samples = run_steps(solver, np.array([0.0, 0.1, 0.4]))
    assert ok and times[-1] == 0.4
    np.testing.assert_allclose(samples[:, 0], np.exp(-np.array([0.0, 0.1, 0.4])), rtol=1e-6)
    np.testing.assert_allclose(states[-1], np.exp(-0.4), rtol=1e-6)


def test_the_loops_own_kernel_call_equals_the_python_right_hand_side(points):
    """run_steps runs a hold's compiled right-hand side inside its loop; without one it
    calls the same right-hand side from Python: the same steps, bit for bit."""
    def build(compiled):
        def solver(f, y0):
            return (CompiledBDF(f.rhs, 0.0, y0, 0.2, rhs=f.rhs, jac=f.jac, rtol=1e-5,
                                atol=1e-5), f.compiled_rhs(y0) if compiled else None)
        return solver

    _two_runs(points, [build(True), build(False)])


def test_holds_in_two_threads_equal_the_same_holds_in_turn(points):
    """The compiled loop's callbacks are per thread: concurrent holds do not mix."""
    import sys
    from concurrent.futures import ThreadPoolExecutor

    model, u, xs, states = points
    grid = np.arange(1, 21) * 0.01

    def hold(k):
        return Plant(model.with_design(dict(model.design))).hold(0.0, 0.2, states[k], u, grid)

    alone = [hold(k) for k in (1, 2)]
    switch = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads often: inside each other's holds
    try:
        with ThreadPoolExecutor(2) as pool:
            together = list(pool.map(hold, (1, 2)))
    finally:
        sys.setswitchinterval(switch)
    for a, b in zip(alone, together, strict=True):
        assert a.success and b.success
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.samples, b.samples)


def test_a_hold_that_needs_more_steps_than_allowed_fails_with_a_message():
    def rhs(t, y):
        return -y

    def jac(t, y):
        return -np.eye(y.size)

    solver = CompiledBDF(rhs, 0.0, np.ones(2), 1.0, rhs=rhs, jac=jac, rtol=1e-8, atol=1e-8)
    ok, message, times, states, samples = run_steps(solver, None, max_steps=3)
    assert not ok and message == "more than 3 steps in one hold"
    assert times is None and states is None and samples is None
