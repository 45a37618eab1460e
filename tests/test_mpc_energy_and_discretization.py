"""The MPC's energy prices (ECMS-style term), their SOC feedback, and backward Euler.

Oracles: central finite differences of the edge flows; the nonlinear plant over one step;
hand-computed price factors; the plan's battery power with and without a price.
"""

from dataclasses import replace

import numpy as np
import pytest

from ccdmpc.integrate.plant import Plant
from ccdmpc.linearization import linearize
from ccdmpc.model import build_model
from ccdmpc.mpc import MPCSettings, choose_model_reduction, make_controller
from ccdmpc.mpc.spec import PriceFeedback
from ccdmpc.study.evaluate import problem_model
from ccdmpc_problems.toys import battery_bus


def test_edge_flow_gradient_matches_finite_differences(rng):
    model, _ = problem_model("hev", {})
    u = model.input_nominal + 0.3 * (model.input_upper - model.input_lower) * \
        rng.uniform(size=model.n_inputs)
    xs = model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs) + rng.uniform(0.5, 2.0, model.n_states)
    x[model.state_names.index("engine.angular_velocity")] = 300.0  # envelope's live range
    weights = np.zeros(model.n_edges)
    for label in ("engine.e1", "battery.e8", "battery.e4", "wheels.e5", "rectifier.e5",
                  "engine.e3", "wheels.e2"):
        weights[model.edge_names.index(label)] = rng.uniform(0.5, 2.0)
    g_x, g_u, _ = model.edge_flow_gradient(x, u, xs, weights)

    def total(xx, uu):
        return weights @ model.edge_flows(xx, uu, xs)

    for i in range(model.n_states):
        h = 1e-6 * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        fd = (total(xp, u) - total(xm, u)) / (2 * h)
        assert g_x[i] == pytest.approx(fd, rel=1e-6, abs=1e-6), model.state_names[i]
    for k in range(model.n_inputs):
        up, um = u.copy(), u.copy()
        up[k] += 1e-7
        um[k] -= 1e-7
        fd = (total(x, up) - total(x, um)) / 2e-7
        assert g_u[k] == pytest.approx(fd, rel=1e-6, abs=1e-6), model.input_names[k]


def _toy(settings, spec=None):
    model = build_model(battery_bus.build_system())
    spec = spec or battery_bus.control_spec()
    u = model.input_nominal.copy()
    xs = model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs)
    warm = Plant(model).hold(0.0, 20.0, x, u)
    x = warm.x
    lin = linearize(model, x, u, xs)
    if settings.reduction_method == "eigen":
        alg = choose_model_reduction(lin, settings.dt_s, model.algebraic)
    else:
        alg = model.algebraic.copy()
    return model, x, u, xs, lin, make_controller(model, spec, settings, alg)


def test_backward_euler_keeps_every_state_and_predicts_one_step():
    settings = MPCSettings(dt_s=0.5, epsilon=0.02, discretization="backward_euler",
                           band="additive", tracking_weight=1.0)
    assert settings.reduction_method == "none"
    model, x, u, xs, lin, mpc = _toy(settings)
    assert mpc.problem.is_dpp()
    assert mpc.formulation.dyn.size == model.dynamic_index.size  # nothing reduced
    speed = model.state_names.index("fan.speed")
    sinks = np.tile(xs, (settings.horizon, 1))
    plan = mpc.solve(lin, x, u, np.full(5, 1.05 * x[speed]), sinks)
    assert plan.success
    assert np.allclose(plan.states[0], x)  # stage 0 is the measured state
    result = Plant(model).hold(0.0, settings.dt_s, x, plan.inputs[0])
    predicted, actual = plan.states[1], result.x
    step = np.abs(actual - x)
    moving = step > 1e-6 * (1 + np.abs(x))
    # first-order accurate: the one-step increment within 30 % where states move
    assert np.all(np.abs(predicted - actual)[moving] <= 0.3 * step[moving] + 1e-9)
    assert mpc.hold_stage_offset == 1


def test_price_feedback_factor_is_as_documented():
    spec = replace(battery_bus.control_spec(), energy_prices={"battery.e2": 2.0},
                   price_feedback=(PriceFeedback("battery.state_of_charge", 0.5, 4.0,
                                                 ("battery.e2",)),))
    model, x, u, xs, lin, mpc = _toy(MPCSettings(dt_s=0.5), spec)
    j = model.edge_names.index("battery.e2")
    soc = model.state_names.index("battery.state_of_charge")
    for value, factor in ((0.5, 1.0), (0.3, 1.8), (0.7, 0.2), (0.9, 0.0)):
        x2 = x.copy()
        x2[soc] = value
        prices = mpc.formulation.prices_now(x2)
        assert prices[j] == pytest.approx(2.0 * factor)
        assert np.count_nonzero(prices) == (1 if factor else 0)


def test_pricing_battery_power_makes_the_plan_draw_less():
    base = battery_bus.control_spec()
    spec = replace(base, energy_prices={"battery.e2": 1.0})
    # a small input-change weight, so that the price (not the move penalty) sets the plan
    settings = MPCSettings(dt_s=0.5, discretization="backward_euler", input_change_weight=1e-2,
                           tracking_weight=1.0)
    drawn = {}
    for scale in (0.0, 1e-2):
        model, x, u, xs, lin, mpc = _toy(replace(settings, energy_price_scale=scale), spec)
        speed = model.state_names.index("fan.speed")
        plan = mpc.solve(lin, x, u, np.full(5, 1.5 * x[speed]), np.tile(xs, (4, 1)))
        assert plan.success
        current = model.state_names.index("battery.current")
        drawn[scale] = plan.states[1:, current].sum()
        assert (mpc.p_gx is None) == (scale == 0.0)
    assert drawn[1e-2] < drawn[0.0]


def test_exact_hold_predicts_the_held_step_and_its_mean():
    """Inputs held (band 0): the exact ZOH step and its Simpson mean match the plant."""
    settings = MPCSettings(dt_s=0.5, epsilon=0.0, discretization="exact_hold",
                           reduction="none", tracking_weight=1.0)
    from ccdmpc.mpc.exact_hold import ExactHoldMPC

    model = build_model(battery_bus.build_system())
    spec = battery_bus.control_spec()
    u = model.input_nominal.copy()
    xs = model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs)
    u[model.input_names.index("fan_duty")] *= 1.5  # a step: the plant is not at rest
    lin = linearize(model, x, u, xs)
    mpc = ExactHoldMPC(model, spec, settings, model.algebraic.copy())
    assert mpc.qp.problem.is_dpp() and mpc.compile_count == 1
    plan = mpc.solve(lin, x, u, np.zeros(5), np.tile(xs, (4, 1)))
    assert plan.success
    assert np.allclose(plan.inputs, u)  # band 0: the inputs are held
    grid = np.linspace(0.0, 0.5, 501)[1:]
    hold = Plant(model).hold(0.0, 0.5, x, u, grid)
    current = model.state_names.index("battery.current")
    speed = model.state_names.index("fan.speed")
    samples = np.array([model.full_state(xd, u, xs) for xd in hold.samples])
    start = model.consistent(x, u, xs)  # right after the input step
    plant_mean = np.trapezoid(np.concatenate([[start[current]], samples[:, current]]),
                              np.concatenate([[0.0], grid])) / 0.5
    step = abs(hold.x[speed] - x[speed])
    assert step > 0.01 * abs(x[speed])  # the fan does accelerate
    assert plan.states[1, speed] == pytest.approx(hold.x[speed], abs=0.02 * step)
    assert plan.hold_means[0, current] == pytest.approx(plant_mean, rel=0.02)
    assert mpc.hold_stage_offset == 1


def test_relative_band_is_the_papers_band_with_a_floor():
    settings = MPCSettings(dt_s=0.5, epsilon=0.25, band="relative", band_floor=0.1)
    model, x, u, xs, lin, mpc = _toy(settings)
    rng_ = model.input_upper - model.input_lower
    # far from zero: (1 -+ eps) u
    lo, hi = mpc.formulation.input_bounds(model.input_lower + 0.8 * rng_)
    u_big = model.input_lower + 0.8 * rng_
    width = 0.25 * np.abs(u_big)
    inside = (u_big - width > model.input_lower) & (u_big + width < model.input_upper)
    assert np.allclose(lo[inside], (u_big - width)[inside])
    assert np.allclose(hi[inside], (u_big + width)[inside])
    # at zero: +- eps * floor * range
    lo0, hi0 = mpc.formulation.input_bounds(np.zeros(model.n_inputs))
    at_zero = model.input_lower == 0
    assert np.allclose(hi0[at_zero], np.minimum(0.25 * 0.1 * rng_, model.input_upper)[at_zero])
    assert np.all(lo0[at_zero] == 0.0)


def test_clipped_retry_caps_only_the_unstable_growth():
    import scipy.sparse as sp

    from ccdmpc.mpc.exact_hold import exact_hold_maps

    model = build_model(battery_bus.build_system())
    u, xs = model.input_nominal, model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs)
    lin = linearize(model, x, u, xs)
    dyn, alg = model.dynamic_index, model.algebraic_index
    r = lin.V @ xs + lin.W
    exact, _, _ = exact_hold_maps(lin, dyn, alg, 0.5, r)
    clipped, _, _ = exact_hold_maps(lin, dyn, alg, 0.5, r, "clipped")
    assert np.allclose(clipped, exact, rtol=1e-8, atol=1e-10)  # a stable model: unchanged
    # make the fan speed's own mode strongly unstable: growth e^(lambda dt) >> e per step
    speed = model.state_names.index("fan.speed")
    boost = np.zeros(model.n_states)
    boost[speed] = 50.0 * lin.C[speed]
    unstable = replace(lin, A=(lin.A + sp.diags(boost)).tocsr())
    exact_u, _, _ = exact_hold_maps(unstable, dyn, alg, 0.5, r)
    clipped_u, _, _ = exact_hold_maps(unstable, dyn, alg, 0.5, r, "clipped")
    n_d = dyn.size
    growth = np.max(np.abs(np.linalg.eigvals(exact_u[:, :n_d])))
    capped = np.max(np.abs(np.linalg.eigvals(clipped_u[:, :n_d])))
    assert growth > 1e4 and capped <= np.e * (1 + 1e-9)
