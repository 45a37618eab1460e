"""The battery-electric vehicle of :mod:`ccdmpc_problems.bev`, composed from the HEV's graphs.

Oracles: counts derived by hand from the wiring (below), the HEV's own declarations and
published figures (ASSUMPTIONS.md section 2) for the derived values, and the energy audit's
boundary balance of a short closed loop.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccdmpc.design.space import ChoiceVariable, DesignSpace, RealVariable
from ccdmpc.model import build_model
from ccdmpc.model.energy import stored_energy
from ccdmpc.problem import get_problem
from ccdmpc_problems import bev
from ccdmpc_problems.bev import components as bc
from ccdmpc_problems.bev import control as bctl
from ccdmpc_problems.bev.system import build_system
from ccdmpc_problems.hev import PROBLEM as HEV
from ccdmpc_problems.hev import components as hc
from ccdmpc_problems.hev import nonlinear as hnl
from ccdmpc_problems.hev.system import build_system as build_hev

REMOVED_KINDS = ("engine", "generator", "rectifier", "planetary_gear", "gearbox")


@pytest.fixture(scope="module")
def system():
    return build_system(25.0)


@pytest.fixture(scope="module")
def model():
    return build_model(build_system(25.0))


def test_composed_counts(system, model):
    """Counts by hand from the wiring (problems/bev/system.py, ASSUMPTIONS.md section 1).

    Components: the HEV's 42 less rectifier, generator, gearbox 1, gearbox 2, engine and
    planetary gear = 36. Connections: the HEV's 60 less the ten that touch them (C41,
    C50-C51, C54-C60) = 50.
    Vertices: HEV 120 less rectifier 4, generator 3, gearboxes 1 + 1, engine 1, planetary
    gear 5 = 105. Algebraic: HEV 31 less rectifier switch current 1, the two gearbox
    torques 2, the planetary gear's sun/ring/carrier speeds and torque 4 = 24; dynamic
    105 - 24 = 81.
    Edges: the 36 components declare 272 - (8 + 6 + 3 + 3 + 3 + 11) = 238, and each of the
    50 connections drops one: 188.
    Sinks: HEV 33 less engine 1s, 3s and the two gearbox loss sinks (4), plus the ends the
    removed connections leave open: thermal combiner 2s (C41), transaxle loop 2s (C50) and
    1s (C51), HV bus 2s (C54), reduction 2s (C60) (5) = 34.
    Inputs: HEV 16 less rectifier duty and throttle = 14.
    """
    assert len(system.instances) == 36 and len(system.connections) == 50
    assert model.n_states == 105
    assert model.algebraic_index.size == 24 and model.dynamic_index.size == 81
    assert model.n_edges == 188 and model.n_sinks == 34 and model.n_inputs == 14
    duties = {"inverter_duty"} | {f"converter_{k}_duty" for k in range(1, 8)}
    flows = {"air_path_mass_flow", "pe_loop_mass_flow", "battery_loop_mass_flow",
             "cabin_air_mass_flow", "transaxle_loop_mass_flow"}
    assert set(model.input_names) == duties | flows | {"brake_command"}


def test_every_sink_is_ambient_or_zero(model):
    from ccdmpc_problems.bev.system import AMBIENT_SINKS, ZERO_SINKS

    sinks = {(s.instance, s.number): s.value for s in model.graph.sinks}
    assert set(sinks) == set(AMBIENT_SINKS) | set(ZERO_SINKS)
    assert not set(AMBIENT_SINKS) & set(ZERO_SINKS)
    assert all(sinks[k] == 25.0 for k in AMBIENT_SINKS)
    assert all(sinks[k] == 0.0 for k in ZERO_SINKS)


def _removed_labels(builder, model):
    kinds = [c.kind for c in builder.instances.values()]
    names = list(builder.instances) + list(model.state_names) + list(model.edge_names) \
        + list(model.input_names) + list(model.sink_names)
    return [k for k in kinds + names if any(r in k for r in REMOVED_KINDS)] \
        + [n for n in model.input_names if "throttle" in n]


def test_no_engine_generator_rectifier_planetary_or_gearbox(system, model):
    assert _removed_labels(system, model) == []
    hev_system = build_hev(25.0)  # the same check finds them in the HEV
    found = _removed_labels(hev_system, build_model(hev_system))
    assert {"engine", "generator", "rectifier", "planetary_gear", "gearbox_1",
            "engine_throttle"} <= set(found)


def test_the_chain_battery_bus_inverter_motor_reduction_wheels(system):
    links = {(c.first[0], c.second[0]) for c in system.connections}
    for link in (("battery", "hv_bus"), ("hv_bus", "inverter"), ("inverter", "motor"),
                 ("motor", "reduction"), ("reduction", "wheels")):
        assert link in links
    assert system.instances["reduction"].kind == "single_speed_reduction"


def test_components_are_the_hevs_except_the_five_derived(system):
    hev_instances = build_hev(25.0).instances
    derived = {"battery", "hv_bus", "reduction", "thermal_combiner", "transaxle_loop"}
    for name, comp in system.instances.items():
        if name in derived:
            assert comp is not hev_instances.get(name)
        else:
            assert comp is hev_instances[name], name


def test_battery_is_96_hev_cells_in_series():
    s = 96 / 76
    for n in (2, 3, 4, 5):
        assert bc.BATTERY.vertex(n).capacitance == pytest.approx(
            s * hc.BATTERY.vertex(n).capacitance, rel=1e-15)
    for n in (2, 3, 4, 5, 6, 7):
        assert bc.BATTERY.edge(n).alpha == pytest.approx(s * hc.BATTERY.edge(n).alpha,
                                                         rel=1e-15)
    assert bc.BATTERY.edge(8).alpha == 1.0
    # the curves: 96 x V_oc(SOC) and 96 cells x 5 Ah x V_oc (Table 1's 1.368e6 C per 76)
    ocv = hnl.open_circuit_voltage(0.5)
    assert bc.BATTERY.edge(1).alpha.function(0.5) == pytest.approx(96 * ocv, rel=1e-14)
    assert bc.BATTERY.edge(1).alpha.function(0.5) == pytest.approx(367.14, abs=0.01)
    assert bc.BATTERY.vertex(1).capacitance.function(0.5) == pytest.approx(
        96 * 5 * 3600 * ocv, rel=1e-14)
    grad = bc.BATTERY.edge(1).alpha.gradient(0.62)[0]
    assert grad == pytest.approx(96 * hnl.open_circuit_voltage_derivative(0.62), rel=1e-14)


def test_pack_energy_at_the_base_design_is_about_24_kwh():
    model = build_model(build_system(), design=bev.BASE_DESIGN)
    soc = model.state_names.index("battery.state_of_charge")
    full, empty = model.initial_state.copy(), model.initial_state.copy()
    full[soc], empty[soc] = 1.0, 0.0
    kwh = (stored_energy(model, full)[soc] - stored_energy(model, empty)[soc]) / 3.6e6
    # hand: 13 strings x 96 cells x 5 Ah x the table's mean OCV (trapezoid, 3.864 V)
    soc_table, ocv_table = hnl.read_table("ocv_lipo_4v2_cell.csv")
    hand = 13 * 96 * 5 * np.trapezoid(ocv_table, soc_table) / 1e3
    assert kwh == pytest.approx(hand, rel=2e-3) and 23.5 < kwh < 24.5


def test_reduction_ratio_and_open_branches(model):
    assert bc.REDUCTION.edge(1).alpha * bc.REDUCTION.edge(6).alpha == pytest.approx(8.19)
    # rigid kinematics: motor at 8.19 x wheel speed needs no torque; the ring branch and
    # the rectifier branch carry nothing
    x = model.initial_state.copy()
    names = model.state_names
    x[names.index("wheels.wheel_angular_velocity")] = 10.0
    x[names.index("motor.angular_velocity")] = 81.9
    u, xs = model.input_nominal.copy(), model.sink_values(0.0)
    x = model.consistent(x, u, xs)
    assert x[names.index("reduction.shaft_angular_velocity")] == pytest.approx(
        81.9 / 3.58, rel=1e-9)
    for label in ("reduction.motor_side_torque", "reduction.wheel_side_torque",
                  "reduction.open_branch_torque", "hv_bus.open_branch_current"):
        assert abs(x[names.index(label)]) < 1e-9, label


def test_open_ports_carry_no_flow(model, rng):
    idx = [model.edge_names.index(e) for e in bctl.OPEN_PORT_EDGES]
    for _ in range(5):
        u = model.input_lower + rng.uniform(size=model.n_inputs) * (
            model.input_upper - model.input_lower)
        x = model.initial_state + rng.uniform(-50.0, 50.0, model.n_states)
        xs = model.sink_values(0.0) + rng.uniform(-10.0, 10.0, model.n_sinks)
        assert np.all(model.edge_flows(x, u, xs)[idx] == 0.0)


def test_vehicle_mass_scales_with_the_strings():
    names = build_model(build_system()).edge_names
    rolling = names.index("wheels.e3")
    base = build_model(build_system(), design=bev.BASE_DESIGN)
    more = build_model(build_system(), design={**bev.BASE_DESIGN,
                                               "battery_parallel_strings": 14.0})
    # 1500 kg curb + 136 kg load at 13 strings; 5.776 kg per 76-cell string x 96/76
    assert base.psi[rolling] == pytest.approx(1636.0, rel=1e-12)
    assert more.psi[rolling] - base.psi[rolling] == pytest.approx(5.776 * 96 / 76, rel=1e-12)
    wheel = base.state_names.index("wheels.wheel_angular_velocity")
    # inertia: the HEV's rotating part 187 - 1808 x 0.32^2, plus mass x 0.32^2
    assert base.psi_c[wheel] == pytest.approx(187.0 - 1808 * 0.1024 + 1636 * 0.1024,
                                              rel=1e-12)


def test_design_space_has_the_three_heat_exchangers_the_strings_and_phi():
    problem = get_problem("bev")
    graph = problem.build_system().compose()
    names = [d.name for d in graph.design_variables]
    assert names == ["battery_heat_exchanger_size", "power_electronics_heat_exchanger_size",
                     "motor_heat_exchanger_size", "battery_parallel_strings"]
    space = DesignSpace.from_model(graph.design_variables,
                                   free=[*names, *problem.controller_choices], fixed={},
                                   choices=problem.controller_choices)
    assert space.plant_names == tuple(names)
    assert space.controller_names == ("dt_s", "epsilon", "tracking_weight")
    assert problem.controller_choices == HEV.controller_choices
    strings = space.variable("battery_parallel_strings")
    assert isinstance(strings, RealVariable) and (strings.lower, strings.upper) == (8.0, 20.0)
    assert isinstance(space.variable("dt_s"), ChoiceVariable)
    assert space.variable("dt_s").options == (0.5, 1.0, 2.0, 3.0)
    for name in names:
        assert space.variable(name).check(bev.BASE_DESIGN[name]) is None
    # theta_c3 scales the motor's heat exchanger (transaxle e6) and nothing of the others
    model = build_model(build_system(), design=bev.BASE_DESIGN)
    doubled = build_model(build_system(), design={**bev.BASE_DESIGN,
                                                  "motor_heat_exchanger_size": 200.0})
    changed = [model.edge_names[j] for j in np.flatnonzero(doubled.psi != model.psi)]
    assert changed == ["transaxle_loop.e6"]


def test_the_registry_finds_the_bev_by_name_and_folder_and_the_manifest_loads():
    from pathlib import Path

    from ccdmpc.study.simulation_manifest import load_simulation_manifest

    by_name, by_folder = get_problem("bev"), get_problem("problems/bev")
    assert by_name == by_folder and by_name.build_system is bev.build_system
    root = Path(__file__).resolve().parents[1]
    manifest = load_simulation_manifest(root / "experiments" / "bev" / "validate_base.toml")
    assert manifest.problem == "bev" and manifest.design == bev.BASE_DESIGN
    assert (manifest.controller.dt_s, manifest.controller.epsilon,
            manifest.controller.tracking_weight) == (1.0, 0.25, 100.0)


def test_control_spec_fits_the_model(model):
    spec = bev.control_spec()
    spec.validate(model)
    assert spec.tracked.state == "wheels.wheel_angular_velocity"
    assert set(spec.energy_edges) == {"battery.e4", "battery.e5", "battery.e6", "battery.e8"}
    assert set(spec.energy_prices) == set(spec.energy_edges) | {"wheels.e5"}
    assert spec.energy_prices["wheels.e5"] == pytest.approx(2 * spec.energy_prices["battery.e8"])
    assert set(spec.input_effort) == {"brake_command"}
    bounded = {b.state for b in spec.bounds}
    assert {"battery.state_of_charge", "battery.surface_temperature", "motor.temperature",
            "inverter.temperature"} <= bounded
    assert not any(any(r in s for r in REMOVED_KINDS) for s in bounded)
    soc = next(b for b in spec.bounds if b.state == "battery.state_of_charge")
    assert (soc.lower, soc.upper) == (0.1, 0.95)


@pytest.fixture(scope="module")
def short_loop():
    """The base design over the first 40 s of UDDS, plant at rtol = atol = 1e-6 (at the
    default 1e-5 the audit's residual is about 1e-4 of the energy dissipated: the
    integrator's own error on the thermal energies c T)."""
    from ccdmpc.closedloop import ClosedLoopSettings, DriveCycle, run_closed_loop
    from ccdmpc.integrate.plant import PlantSettings
    from ccdmpc.mpc import MPCSettings
    from ccdmpc.study.evaluate import problem_model

    model, spec = problem_model("bev", bev.BASE_DESIGN)
    return run_closed_loop(model, spec, DriveCycle.builtin("udds"), MPCSettings(),
                           PlantSettings(rtol=1e-6, atol=1e-6),
                           loop_settings=ClosedLoopSettings(until_s=40.0))


def test_short_closed_loop_energy_balance_closes(short_loop):
    assert short_loop.ok, short_loop.reason
    audit = short_loop.metrics["energy_audit"]
    assert audit["unclassified_boundary_edges"] == []
    assert audit["supplied_MJ"] == 0.0  # no engine: the battery's stored energy pays
    assert audit["stored_MJ"] < 0 < audit["dissipated_MJ"]
    # measured 8e-7 of the dissipated energy over these 40 s (1e-4 at rtol 1e-5)
    assert abs(audit["balance_residual_MJ"]) <= 1e-5 * audit["dissipated_MJ"]
    assert abs(audit["wheel_balance_residual_rel"]) <= 1e-5
    assert audit["dissipated_by_loss_MJ"]["open_ports"] == 0.0
    assert audit["dissipated_by_loss_MJ"]["road_load"] > 0
    assert audit["generator_generating_MJ"] == 0.0 == audit["generator_motoring_MJ"]


def test_short_closed_loop_tracks_within_bounds(short_loop):
    m = short_loop.metrics
    assert m["mpc_failures"] == 0 and m["mpc_compiles"] == 1
    assert m["J_sc"] == 0.0 and max(m["max_violation"].values()) == 0.0
    assert m["mean_abs_speed_error_mph"] < 0.2  # measured 0.08 mph
    soc = short_loop.state("battery.state_of_charge")
    assert soc[0] == pytest.approx(0.9) and soc.min() < soc[0]  # it drives on the battery


def test_the_study_manifest_frees_the_seven_design_variables():
    from pathlib import Path

    from ccdmpc.study.study_manifest import load_study_manifest

    root = Path(__file__).resolve().parents[1]
    study = load_study_manifest(root / "experiments" / "bev" / "simultaneous.toml")
    assert study.problem == "bev" and study.variables.fixed == {}
    assert study.variables.free == (*bev.DESIGN_VARIABLE_NAMES, "dt_s", "epsilon",
                                    "tracking_weight")
