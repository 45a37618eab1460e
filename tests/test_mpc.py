"""The cvxpy MPC: DPP, agreement with the direct-Clarabel oracle, prediction quality,
failure fallback and compile counting."""


import numpy as np
import pytest

from ccdmpc.closedloop import DriveCycle, run_closed_loop
from ccdmpc.integrate.plant import Plant
from ccdmpc.linearization import linearize
from ccdmpc.model import build_model
from ccdmpc.mpc import CentralizedMPC, MPCSettings, choose_model_reduction
from ccdmpc.mpc.backends import make_controller
from ccdmpc.mpc.plan import MPCPlan
from ccdmpc_problems.toys import battery_bus
from tests.oracles.direct_qp import DirectClarabelMPC

#: The sparse Eq. (11) form these tests check (forward Euler, the paper's cost).
SPARSE = {"discretization": "forward_euler", "band": "additive", "energy_price_scale": 0.0,
          "tracking_weight": 1.0}


def _setup(build, spec, settings):
    model = build_model(build())
    u = model.input_nominal.copy()
    xs = model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs)
    lin = linearize(model, x, u, xs)
    alg = choose_model_reduction(lin, settings.dt_s, model.algebraic)
    return model, x, u, xs, lin, CentralizedMPC(model, spec, settings, alg)


#: References the battery-bus fan can follow within the horizon (the thermal loop's plate
#: does not respond to its pump within 2 s: a flat optimum would check nothing).
CASES = [
    (battery_bus.build_system, battery_bus.control_spec, np.array([0, 50, 100, 150, 200.0])),
    (battery_bus.build_system, battery_bus.control_spec, np.array([0, 20, 20, 10, 0.0])),
]


@pytest.mark.parametrize("build, make_spec, reference", CASES)
@pytest.mark.parametrize("band", ["additive", "multiplicative", "relative"])
def test_condensed_mpc_matches_the_direct_clarabel_oracle(build, make_spec, reference, band):
    settings = MPCSettings(band=band, dt_s=0.5, tracking_weight=100.0, input_change_weight=1e-2)
    model = build_model(build())
    u, xs = model.input_nominal.copy(), model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs)
    lin = linearize(model, x, u, xs)
    sinks = np.tile(xs, (settings.horizon, 1))
    plans = [controller(model, make_spec(), settings, model.algebraic.copy()).solve(
        lin, x, u, reference, sinks) for controller in (make_controller, DirectClarabelMPC)]
    assert all(p.success for p in plans)
    assert plans[0].objective == pytest.approx(plans[1].objective, rel=1e-6, abs=1e-8)
    scale = np.maximum(model.input_upper - model.input_lower, 1e-9)
    assert np.max(np.abs(plans[0].inputs - plans[1].inputs) / scale) < 1e-5
    assert np.max(np.abs(plans[0].inputs - u) / scale) > 1e-2  # the plans do move


def test_parameter_updates_do_not_recompile():
    settings = MPCSettings(**SPARSE, dt_s=0.5)
    model, x, u, xs, lin, mpc = _setup(battery_bus.build_system, battery_bus.control_spec(),
                                       settings)
    sinks = np.tile(xs, (settings.horizon, 1))
    mpc.solve(lin, x, u, np.zeros(5), sinks)
    cache = mpc.problem._cache.param_prog
    for ref in (10.0, 100.0):
        plan = mpc.solve(lin, x, u, np.full(5, ref), sinks)
        assert plan.success
    assert mpc.problem._cache.param_prog is cache  # same compiled parametric program
    assert mpc.compile_count == 1


def test_one_step_prediction_matches_nonlinear_plant():
    settings = MPCSettings(**SPARSE, dt_s=0.5, epsilon=0.02)  # small input changes
    model, x, u, xs, lin, mpc = _setup(battery_bus.build_system, battery_bus.control_spec(),
                                       settings)
    # move to a near-steady operating point first, then linearize there
    warm = Plant(model).hold(0.0, 20.0, x, u)
    assert warm.success
    x = warm.x
    lin = linearize(model, x, u, xs)
    speed = model.state_names.index("fan.speed")
    plan = mpc.solve(lin, x, u, np.full(5, 1.05 * x[speed]), np.tile(xs, (settings.horizon, 1)))
    assert plan.success
    assert np.max(np.abs(plan.inputs[0] - u)) > 0  # the plan does move the input
    result = Plant(model).hold(0.0, settings.dt_s, x, plan.inputs[0])
    assert result.success
    compare = [i for i in mpc.formulation.dyn]  # states that stay dynamic in the prediction
    predicted, actual = plan.states[1, compare], result.x[compare]
    # within 1 % of each state, and the one-step change has the right sign and size
    # (forward Euler over dt is first-order accurate: 25 % on the increment here)
    np.testing.assert_allclose(predicted, actual, rtol=1e-2, atol=1e-6)
    change_pred, change_true = predicted - x[compare], actual - x[compare]
    big = np.abs(change_true) > 1e-6 * (1 + np.abs(actual))
    assert np.all(np.sign(change_pred[big]) == np.sign(change_true[big]))
    assert np.all(np.abs(change_pred[big] - change_true[big]) <= 0.25 * np.abs(change_true[big]))


def test_failed_qp_takes_fallback_and_is_counted(monkeypatch):
    model = build_model(battery_bus.build_system())
    spec = battery_bus.control_spec()
    cycle = DriveCycle("toy", np.array([0, 10.0]), np.array([0, 10.0]))
    real_solve = CentralizedMPC.solve
    calls = {"n": 0}

    def flaky(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] in (3, 4):  # two consecutive failures
            n, m, N = model.n_states, model.n_inputs, self.settings.horizon
            return MPCPlan(False, "infeasible", np.full((N, m), np.nan),
                           np.full((N + 1, n), np.nan), float("nan"), 0.0, 0.0)
        return real_solve(self, *args, **kwargs)

    monkeypatch.setattr(CentralizedMPC, "solve", flaky)
    result = run_closed_loop(model, spec, cycle, MPCSettings(**SPARSE, dt_s=0.5))
    assert result.ok
    assert result.metrics["mpc_failures"] == 2
    assert result.metrics["mpc_compiles"] == 1
    # call 3 (t = 2.0 s) used inputs 3 and 4 of plan 2 (unused before); call 4 held the last
    assert np.all(np.isfinite(result.inputs))


def test_solver_error_is_a_failed_plan_not_an_exception(monkeypatch):
    import cvxpy as cp

    settings = MPCSettings(**SPARSE, dt_s=0.5)
    model, x, u, xs, lin, mpc = _setup(battery_bus.build_system, battery_bus.control_spec(),
                                       settings)

    def broken(*args, **kwargs):
        raise cp.error.SolverError("forced failure")

    monkeypatch.setattr(mpc.problem, "solve", broken)
    plan = mpc.solve(lin, x, u, np.zeros(5), np.tile(xs, (settings.horizon, 1)))
    assert not plan.success and "forced failure" in plan.status


def test_model_reduction_makes_euler_prediction_stable():
    from ccdmpc.mpc.reduction import reduced_euler_map

    model = build_model(battery_bus.build_system())
    u, xs = model.input_nominal, model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs)
    lin = linearize(model, x, u, xs)
    before, _ = reduced_euler_map(lin, model.algebraic, 0.5)
    assert np.max(np.abs(np.linalg.eigvals(before))) > 1.0  # the bus voltage is too fast
    alg = choose_model_reduction(lin, 0.5, model.algebraic)
    after, _ = reduced_euler_map(lin, alg, 0.5)
    assert np.max(np.abs(np.linalg.eigvals(after))) <= 1.0 + 1e-9


def test_settings_are_validated():
    with pytest.raises(ValueError, match="epsilon"):
        MPCSettings(epsilon=1.5)
    with pytest.raises(ValueError, match="band"):
        MPCSettings(band="sideways")
    with pytest.raises(ValueError, match="not installed"):
        MPCSettings(solver="NOPE")
    with pytest.raises(ValueError, match="inputs_applied"):
        MPCSettings(horizon=2, inputs_applied=3)


def test_retry_settings_never_reach_the_next_call():
    """A retry's relaxed settings must not leak into the following call (cvxpy merges the
    options of a call into its cached Clarabel solver's settings)."""
    settings = MPCSettings(**SPARSE, dt_s=0.5)
    model, x, u, xs, lin, mpc = _setup(battery_bus.build_system, battery_bus.control_spec(),
                                       settings)
    sinks = np.tile(xs, (settings.horizon, 1))
    # first attempts stop after one iteration (so they fail); the retry may run 400
    original_attempts = mpc.solver_attempts
    first = {**original_attempts()[0], "max_iter": 1}
    mpc.solver_attempts = lambda: [first, *original_attempts()[1:]]
    seen = []
    original = mpc.problem.solve

    def recording_solve(*args, **kwargs):
        out = original(*args, **kwargs)
        solver = mpc.problem._solver_cache.get("CLARABEL")
        seen.append(solver.get_settings().max_iter if solver is not None else None)
        return out

    mpc.problem.solve = recording_solve
    for ref in (10.0, 20.0):
        plan = mpc.solve(lin, x, u, np.full(5, ref), sinks)
        assert plan.success
    assert mpc.retries == 2  # each call failed its first attempt and was rescued
    # attempts: call 1 (base, retry), call 2 (base, retry): every base attempt ran with
    # max_iter = 1, whatever the attempt before it used
    assert seen == [1, 400, 1, 400]


def test_solver_attempts_are_complete_and_distinct():
    settings = MPCSettings(**SPARSE, dt_s=0.5)
    *_, mpc = _setup(battery_bus.build_system, battery_bus.control_spec(), settings)
    base, retry = mpc.solver_attempts()
    assert set(base) == set(retry)
    assert base["max_iter"] == 200 and retry["max_iter"] == 400
    assert base["tol_feas"] == 1e-8 and retry["tol_feas"] == 1e-6
