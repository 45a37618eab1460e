"""The energy audit, the prediction check and a powertrain that cannot cheat.

Oracles: stored energy by hand (c x, c x^2 / 2, a fine trapezoid of the capacitance curve);
boundary balances against end states; the raw dense nodes of every hold (captured from the
audit) for engine speed and fuelled torque; an undersized battery that must fail.
"""

from pathlib import Path

import numpy as np
import pytest

from ccdmpc.closedloop import DriveCycle, run_closed_loop
from ccdmpc.closedloop.energy_audit import EnergyAudit
from ccdmpc.integrate.plant import PlantSettings
from ccdmpc.model import build_model
from ccdmpc.model.energy import EnergyAccounting, stored_energy
from ccdmpc.mpc import MPCSettings
from ccdmpc.study.evaluate import problem_model
from ccdmpc_problems.hev import nonlinear as hev_nl
from ccdmpc_problems.toys import battery_bus

ROOT = Path(__file__).resolve().parents[1]


def test_stored_energy_matches_hand_formulas():
    model = build_model(battery_bus.build_system(), design={"parallel_strings": 2.0})
    x = model.consistent(model.initial_state, model.input_nominal, model.sink_values(0.0))
    energy = stored_energy(model, x)
    names = list(model.state_names)
    temp, speed, soc = (names.index(n) for n in ("battery.temperature", "fan.speed",
                                                  "battery.state_of_charge"))
    c = model.capacitance_constants()
    assert energy[temp] == pytest.approx(c[temp] * x[temp], rel=1e-14)  # type 1
    assert energy[speed] == pytest.approx(0.5 * c[speed] * x[speed] ** 2, rel=1e-14)  # type 2
    (i, curve), = [(i, k) for i, k in model.capacitance_curves() if i == soc]
    s = np.linspace(0.0, x[soc], 200001)
    fine = np.trapezoid([curve.function(v) for v in s], s) * model.psi_c[soc]
    assert energy[soc] == pytest.approx(fine, rel=1e-9)  # type 3
    assert np.all(energy[model.algebraic] == 0.0)


def test_accounting_rejects_unknown_and_inner_edges():
    model = build_model(battery_bus.build_system())
    with pytest.raises(ValueError, match="unknown or dropped edge 'battery.e9'"):
        EnergyAccounting(losses={"x": ("battery.e9",)}).validate(model)
    with pytest.raises(ValueError, match="does not cross the system boundary"):
        EnergyAccounting(losses={"x": ("battery.e3",)}).validate(model)  # i^2 R, internal
    with pytest.raises(ValueError, match="in both"):
        EnergyAccounting(losses={"a": ("bus.e3",), "b": ("bus.e3",)}).validate(model)


def _toy_run(until=30.0, plant=None):
    model = build_model(battery_bus.build_system())
    cycle = DriveCycle.from_csv(ROOT / "experiments" / "toy_cycle.csv")
    from ccdmpc.closedloop import ClosedLoopSettings

    return run_closed_loop(model, battery_bus.control_spec(), cycle, MPCSettings(dt_s=0.5),
                           plant, loop_settings=ClosedLoopSettings(until_s=until))


def test_toy_closed_loop_balance_closes():
    result = _toy_run()
    assert result.status == "ok"
    audit = result.metrics["energy_audit"]
    assert audit["unclassified_boundary_edges"] == []
    assert audit["supplied_MJ"] == 0.0
    # no source: the battery's stored energy pays for every loss
    assert audit["stored_MJ"] < 0 < audit["dissipated_MJ"]
    assert abs(audit["balance_residual_MJ"]) <= 1e-4 * audit["dissipated_MJ"]
    # with no source the relative residual is taken against the energy dissipated
    assert audit["balance_residual_rel"] == audit["balance_residual_MJ"] / audit["dissipated_MJ"]
    assert abs(audit["wheel_balance_residual_rel"]) <= 1e-4  # the fan shaft's own balance
    by_loss = audit["dissipated_by_loss_MJ"]
    assert set(by_loss) == {"battery_to_ambient", "bus_load", "fan"}
    assert by_loss["bus_load"] > 0 and by_loss["fan"] > 0
    assert audit["battery_rms_current_A"] >= abs(audit["battery_mean_current_A"]) > 0
    check = result.metrics["prediction_check"]
    assert check["calls_checked"] > 0
    assert {"soc_delta_corr", "soc_delta_bias_rel", "battery_current_corr",
            "battery_current_rmse_A"} <= set(check)


def test_toy_balance_residual_shrinks_with_the_integrator_tolerance():
    loose = _toy_run(10.0, PlantSettings(rtol=1e-4, atol=1e-4)).metrics["energy_audit"]
    tight = _toy_run(10.0, PlantSettings(rtol=1e-8, atol=1e-8)).metrics["energy_audit"]
    assert abs(tight["balance_residual_MJ"]) < abs(loose["balance_residual_MJ"])
    assert abs(tight["balance_residual_MJ"]) <= 1e-5 * tight["dissipated_MJ"]


@pytest.fixture(scope="module")
def hev_600s():
    """The base design over the first 600 s of UDDS, with every dense audit node kept.

    The plant runs at rtol = atol = 1e-6: the balance residual measures the integrator's
    own error on the large thermal energies (c T with T in degC), 1e-4 of the supplied
    energy at the default 1e-5 and 2e-6 at 1e-7 (measured over 100 s)."""
    from ccdmpc.study.simulation_manifest import load_simulation_manifest

    manifest = load_simulation_manifest(ROOT / "experiments" / "validate_base.toml",
                                        until_override=600.0)
    model, spec = problem_model("hev", manifest.design)
    plant = PlantSettings(rtol=1e-6, atol=1e-6)
    nodes = []
    original = EnergyAudit.add_hold

    def capture(self, times, states, flows, weights):
        nodes.append((np.array(states), np.array(flows)))
        return original(self, times, states, flows, weights)

    EnergyAudit.add_hold = capture
    try:
        result = run_closed_loop(model, spec, manifest.cycle, manifest.controller,
                                 plant, manifest.objectives, manifest.limits)
    finally:
        EnergyAudit.add_hold = original
    return model, result, np.concatenate([n[0] for n in nodes]), \
        np.concatenate([n[1] for n in nodes])


def test_hev_closed_loop_balances_close(hev_600s):
    _, result, _, _ = hev_600s
    audit = result.metrics["energy_audit"]
    assert result.metrics["simulated_s"] == pytest.approx(600.0) or result.status != "ok"
    assert audit["unclassified_boundary_edges"] == []
    assert audit["supplied_MJ"] > 0
    assert abs(audit["balance_residual_rel"]) <= 1e-4
    assert abs(audit["wheel_balance_residual_rel"]) <= 1e-4
    parts = audit["dissipated_by_loss_MJ"]
    assert sum(parts.values()) == pytest.approx(audit["dissipated_MJ"], rel=1e-12)
    assert audit["brake_MJ"] == pytest.approx(parts["brake"], rel=1e-9)
    assert 0 <= audit["brake_during_traction_MJ"] <= audit["brake_MJ"]


def test_hev_engine_never_runs_backwards_nor_fuels_at_rest(hev_600s):
    model, _, states, flows = hev_600s
    omega = states[:, model.state_names.index("engine.angular_velocity")]
    fuelled = flows[:, model.edge_names.index("engine.e1")]
    # the one-way clutch is a regularized lock: reverse torque creeps, by at most its onset
    # (-0.05 rad/s = -0.5 rpm; measured -0.039 rad/s over these 600 s)
    assert omega.min() >= hev_nl.ONE_WAY_CLUTCH_ONSET
    at_rest = omega <= 0.0
    assert at_rest.any()
    assert np.all(fuelled[at_rest] == 0.0)
    # below 1200 rpm the monotone envelope stays below its 107 N*m there
    slow = (omega > 0.0) & (omega < 1200.0 * hev_nl.RPM_TO_RAD_S)
    assert slow.any()
    assert np.all(fuelled[slow] <= 107.0 * omega[slow] * (1 + 1e-12))


def test_undersized_battery_ends_failed_with_the_soc_reason():
    from ccdmpc.closedloop import ClosedLoopSettings
    from ccdmpc.study.simulation_manifest import load_simulation_manifest

    manifest = load_simulation_manifest(ROOT / "experiments" / "validate_base.toml",
                                        until_override=300.0)
    model, spec = problem_model("hev", {**manifest.design, "battery_parallel_strings": 1.0})
    model.initial_state[model.state_names.index("battery.state_of_charge")] = 0.01
    result = run_closed_loop(model, spec, manifest.cycle, manifest.controller,
                             manifest.plant, manifest.objectives,
                             ClosedLoopSettings(until_s=300.0))
    assert result.status == "failed"
    assert "SOC left its physical range [0, 1]" in result.reason
    assert np.isnan(result.metrics["J_st"]) and np.isnan(result.metrics["J_tot_m4"])
    assert result.metrics["simulated_s"] < 300.0


def test_compiled_edge_flows_match_the_numpy_kernel(rng):
    """The compiled flow pass against the vectorized FlowKernel (an independent path)."""
    model, _ = problem_model("hev", {})
    for _ in range(5):
        u = model.input_lower + rng.uniform(size=model.n_inputs) * \
            (model.input_upper - model.input_lower)
        x = model.initial_state + rng.uniform(-2.0, 2.0, model.n_states)
        xs = model.sink_values(0.0) + rng.uniform(-1.0, 1.0, model.n_sinks)
        fast, slow = model.edge_flows(x, u, xs), model.edge_flows_reference(x, u, xs)
        assert np.allclose(fast, slow, rtol=1e-12, atol=1e-9 * np.max(np.abs(slow)))


def test_measuring_leaves_the_plants_algebraic_caches_alone():
    model, _ = problem_model("hev", {})
    warm = model.warm_start()
    u, xs = model.input_nominal.copy(), model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs, warm=warm)
    xd = x[model.dynamic_index]
    model.full_state(xd, u, xs, warm=warm)  # the plant's last solve
    guess, lu = warm.guess.copy(), warm.lu
    assert lu is not None and lu[0] == u.tobytes()
    u2 = u.copy()
    u2[model.input_names.index("inverter_duty")] = 0.03  # another input: a fresh Newton
    full, flows = model.full_state_and_flows(xd, u2, xs, warm)
    assert np.array_equal(warm.guess, guess) and warm.lu is lu
    assert np.allclose(full, model.consistent(full, u2, xs), rtol=1e-9, atol=1e-9)
    assert np.allclose(flows, model.edge_flows(full, u2, xs), rtol=1e-12, atol=1e-9)
