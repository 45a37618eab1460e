"""The 42-component HEV of the supplement: instances, Table 9, inputs, sinks, design.

``build_system()`` returns a :class:`ccdmpc.graph.SystemBuilder`; ``.compose()`` gives the
flat graph and ``.build(design={...})`` the numeric model. Every decision the paper leaves
open is recorded in ``problems/hev/ASSUMPTIONS.md``, which also defines the audit IDs
(F1-F3, A1-A14) used below.
"""

from __future__ import annotations

from ccdmpc.graph import (
    Affine,
    Component,
    DesignVariable,
    Inverse,
    Proportional,
    Scaling,
    SystemBuilder,
)

from . import components as c
from . import nonlinear as nl

#: Paper graph number (supplement Sec. III list) -> instance name.
GRAPH_NUMBERS: dict[int, str] = {
    1: "battery", 2: "hv_bus", 3: "inverter", 4: "motor", 5: "transmission", 6: "wheels",
    7: "converter_1", 8: "lv_bus", 9: "air_path", 10: "pe_loop", 11: "radiator_1",
    12: "thermal_combiner", 13: "virtual_inductor_1", 14: "virtual_inductor_2",
    15: "converter_2", 16: "converter_3", 17: "pump_1", 18: "fan_1", 19: "vcs",
    20: "converter_4", 21: "virtual_inductor_3", 22: "vcs_loop", 23: "battery_loop",
    24: "pump_2", 25: "converter_5", 26: "virtual_inductor_4", 27: "cabin_air_path",
    28: "cabin", 29: "fan_2", 30: "converter_6", 31: "virtual_inductor_5",
    32: "transaxle_loop", 33: "radiator_2", 34: "pump_3", 35: "converter_7",
    36: "virtual_inductor_6", 37: "rectifier", 38: "generator", 39: "gearbox_1",
    40: "gearbox_2", 41: "engine", 42: "planetary_gear",
}

#: Paper graph number -> component declaration.
GRAPH_COMPONENTS: dict[int, Component] = {
    1: c.BATTERY, 2: c.HV_BUS, 3: c.INVERTER, 4: c.MOTOR, 5: c.TRANSMISSION, 6: c.WHEELS,
    7: c.CONVERTER, 8: c.LV_BUS, 9: c.AIR_PATH, 10: c.PE_LOOP, 11: c.RADIATOR,
    12: c.THERMAL_COMBINER, 13: c.VIRTUAL_INDUCTOR, 14: c.VIRTUAL_INDUCTOR,
    15: c.CONVERTER, 16: c.CONVERTER, 17: c.PUMP, 18: c.FAN, 19: c.VCS, 20: c.CONVERTER,
    21: c.VIRTUAL_INDUCTOR, 22: c.VCS_LOOP, 23: c.BATTERY_LOOP, 24: c.PUMP,
    25: c.CONVERTER, 26: c.VIRTUAL_INDUCTOR, 27: c.CABIN_AIR_PATH, 28: c.CABIN, 29: c.FAN,
    30: c.CONVERTER, 31: c.VIRTUAL_INDUCTOR, 32: c.TRANSAXLE_LOOP, 33: c.RADIATOR,
    34: c.PUMP, 35: c.CONVERTER, 36: c.VIRTUAL_INDUCTOR, 37: c.RECTIFIER, 38: c.GENERATOR,
    39: c.GEARBOX, 40: c.GEARBOX, 41: c.ENGINE, 42: c.PLANETARY_GEAR,
}

_SAME = "identical type and parameter (ASSUMPTIONS.md section 3); " \
        "dominance irrelevant, first taken"

#: Supplement Table 9: (connection, graph A, edge A, graph B, edge B, dominant, reason).
#: ``dominant`` is 1 for graph A's edge and 2 for graph B's.
TABLE_9: tuple[tuple[int, int, int, int, int, int, str], ...] = (
    (1, 1, 8, 2, 1, 1, _SAME),
    (2, 2, 6, 3, 1, 1, _SAME),
    (3, 3, 6, 4, 1, 1, _SAME),
    (4, 4, 5, 5, 4, 1, _SAME),
    (5, 5, 6, 6, 1, 1, "gear ratio 2.57 (motor:wheel 3.58*2.57 = 9.2); wheels e1 is a plain "
     "coupling (A9) - audit, high"),
    (6, 2, 7, 7, 1, 1, _SAME),
    (7, 7, 6, 8, 1, 1, _SAME),
    (8, 9, 7, 11, 2, 2, "air-path e7 alpha = 0 is a placeholder (A8); radiator 1000 W/K - "
     "audit, high"),
    (9, 11, 1, 10, 7, 2, "PE-loop 151 W/K looks deliberately chosen (radiator UA 131 vs 500 "
     "W/K) - audit proposal, LOW confidence"),
    (10, 18, 6, 9, 11, 1, "air-path e11 alpha = 0 (A8); otherwise the fan heat has nowhere "
     "to go - audit, high"),
    (11, 17, 6, 10, 8, 1, "1000 W/K matches the other pumps' and fans' edge 6 (C12, C47); "
     "affects only the pump temperature - audit, low"),
    (12, 24, 6, 23, 6, 1, _SAME),
    (13, 34, 6, 32, 16, 1, "transaxle e16 1 W/K looks like a placeholder; affects only the "
     "pump temperature - audit, medium"),
    (14, 17, 1, 15, 6, 1, _SAME),
    (15, 18, 1, 16, 6, 1, _SAME),
    (16, 19, 1, 20, 6, 1, "VCS edge dominates (A5): the VCS is a 1.64 S load on its "
     "converter; the other choice reads VCS state 1 as a current - audit, high"),
    (17, 24, 1, 25, 6, 1, _SAME),
    (18, 29, 1, 30, 6, 1, _SAME),
    (19, 34, 1, 35, 6, 1, _SAME),
    (20, 8, 3, 13, 1, 1, _SAME),
    (21, 8, 4, 14, 1, 1, _SAME),
    (22, 8, 5, 21, 1, 1, _SAME),
    (23, 8, 6, 26, 1, 1, _SAME),
    (24, 8, 7, 31, 1, 1, _SAME),
    (25, 8, 10, 36, 1, 1, _SAME),
    (26, 15, 1, 13, 2, 1, _SAME),
    (27, 16, 1, 14, 2, 1, _SAME),
    (28, 20, 1, 21, 2, 1, _SAME),
    (29, 25, 1, 26, 2, 1, _SAME),
    (30, 30, 1, 31, 2, 1, _SAME),
    (31, 35, 1, 36, 2, 1, _SAME),
    (32, 12, 1, 10, 5, 2, "theta_c2 scales PE-loop e5 (905 W/K), so it must survive - audit, "
     "high"),
    (33, 12, 3, 3, 8, 1, _SAME),
    (34, 12, 4, 7, 8, 1, _SAME),
    (35, 12, 5, 15, 8, 1, _SAME),
    (36, 12, 6, 16, 8, 1, _SAME),
    (37, 12, 7, 20, 8, 1, _SAME),
    (38, 12, 8, 25, 8, 1, _SAME),
    (39, 12, 9, 30, 8, 1, _SAME),
    (40, 12, 10, 35, 8, 1, _SAME),
    (41, 12, 2, 37, 8, 1, _SAME),
    (42, 9, 10, 19, 5, 2, "VCS condenser heat 5.16 x_2 (A5); air-path e10 alpha = 0 (A8) - "
     "audit, high"),
    (43, 19, 4, 22, 4, 1, "VCS evaporator heat 4.16 x_2 (A5); the loop edge would read x_2 "
     "as a temperature - audit, high"),
    (44, 22, 5, 23, 4, 1, _SAME),
    (45, 22, 6, 27, 2, 2, "the air side limits the evaporator exchange; 33.3 W/K looks "
     "deliberately chosen - audit, medium"),
    (46, 27, 4, 28, 1, 1, _SAME + " (both type 7 after F3, same mass-flow input)"),
    (47, 29, 6, 27, 5, 1, _SAME),
    (48, 23, 5, 1, 9, 1, "theta_c1 scales battery-loop e5 (43.75 W/K); battery e9 (1 W/K, "
     "scaled by theta_c6 in Sec. IV) is dropped, so its theta_c6 scaling is lost (A7)"),
    (49, 32, 6, 4, 6, 1, "theta_c3 scales transaxle e6 (216.7 W/K) - audit, high"),
    (50, 32, 5, 38, 6, 1, "theta_c4 scales transaxle e5 (53.33 W/K) - audit, high"),
    (51, 32, 4, 42, 10, 1, "theta_c5 scales transaxle e4 (1600 W/K) - audit, high"),
    (52, 32, 13, 33, 1, 2, "a 1 W/K radiator would make the transaxle radiator useless - "
     "audit proposal, medium/low confidence (sets radiator 2's UA)"),
    (53, 9, 8, 33, 2, 2, "air-path e8 alpha = 0 is a placeholder (A8) - audit, high"),
    (54, 2, 5, 37, 1, 1, _SAME),
    (55, 37, 6, 38, 1, 1, _SAME),
    (56, 38, 5, 39, 2, 1, _SAME),
    (57, 39, 1, 42, 1, 1, _SAME),
    (58, 41, 2, 40, 1, 1, _SAME),
    (59, 40, 2, 42, 6, 1, _SAME),
    (60, 42, 8, 5, 5, 2, "gear ratio 0.714 (motor:ring 3.58*0.714 = 2.56) - audit, high"),
)

# -- inputs ---------------------------------------------------------------------------------
#: Power-electronics instance -> (system input, lower, upper, nominal, description).
#: Bounds: main text Sec. V.A. Nominal: the middle of the narrow auxiliary bands; 0 for the
#: inverter and rectifier (vehicle at rest, machines unpowered).
DUTY_INPUTS: dict[str, tuple[str, float, float, float, str]] = {
    "inverter": ("inverter_duty", 0.0, 1.0, 0.0, "inverter (HV bus -> motor) duty cycle"),
    "converter_1": ("converter_1_duty", 0.19, 0.2, 0.195, "HV -> LV converter duty cycle"),
    "converter_2": ("converter_2_duty", 0.0, 0.3, 0.15, "converter of pump 1 (PE loop)"),
    "converter_3": ("converter_3_duty", 0.04, 0.05, 0.045, "converter of fan 1 (air path)"),
    "converter_4": ("converter_4_duty", 0.09, 0.1, 0.095, "converter of the VCS"),
    "converter_5": ("converter_5_duty", 0.0, 0.3, 0.15, "converter of pump 2 (battery loop)"),
    "converter_6": ("converter_6_duty", 0.04, 0.05, 0.045, "converter of fan 2 (cabin air)"),
    "converter_7": ("converter_7_duty", 0.0, 0.3, 0.15, "converter of pump 3 (transaxle)"),
    "rectifier": ("rectifier_duty", 0.0, 1.0, 0.0, "rectifier (generator -> HV bus) duty "
                  "cycle; 0 disables the gates (generator off)"),
}

#: Speed ranges (rad/s) over which the mass-flow bounds are taken from supp. Eqs. (7)-(8).
#: Steady pump speed at the largest duty (0.3) and a full battery is ~73 rad/s, steady fan
#: speed at duty 0.05 ~12 rad/s (see :func:`steady_machine_speed`); margins are added.
PUMP_SPEED_RANGE = (0.0, 100.0)
FAN_SPEED_RANGE = (0.0, 20.0)

#: Mass-flow input -> (driving pump/fan instance, circuit instances reading it, map).
MASS_FLOW_INPUTS: dict[str, tuple[str, tuple[str, ...], str]] = {
    "air_path_mass_flow": ("fan_1", ("air_path",), "air"),
    "pe_loop_mass_flow": ("pump_1", ("pe_loop",), "liquid"),
    "battery_loop_mass_flow": ("pump_2", ("battery_loop",), "liquid"),
    "cabin_air_mass_flow": ("fan_2", ("cabin_air_path", "cabin"), "air"),
    "transaxle_loop_mass_flow": ("pump_3", ("transaxle_loop",), "liquid"),
}
#: Power electronics instance feeding each pump / fan (Table 9 C14-C19).
MACHINE_CONVERTER = {"pump_1": "converter_2", "fan_1": "converter_3",
                     "pump_2": "converter_5", "fan_2": "converter_6", "pump_3": "converter_7"}

# -- sinks ----------------------------------------------------------------------------------
#: External vertices that stay sinks and are the ambient (air) temperature: the two air
#: inlets (which enter the dynamics through c_p m T_in) and every heat-rejection sink
#: labelled "Temperature" (their value does not enter any flow: types 1, 4, 6, 7 read only
#: the tail, and the type-5 ones have alpha = 0).
AMBIENT_SINKS: tuple[tuple[str, int], ...] = (
    ("air_path", 1),  # inlet air of the front air path (enters via e1)
    ("cabin_air_path", 2),  # fresh-air inlet of the cabin air path (enters via e3)
    ("air_path", 2),  # air-path outlet (exhaust)
    ("air_path", 5),  # e9, alpha = 0 placeholder (A8)
    ("cabin", 3),  # cabin exhaust air
    ("pe_loop", 2),  # e6, alpha = 0
    ("transaxle_loop", 4),  # e11, alpha = 0
    ("hv_bus", 5),  # bus losses (type 4)
    ("lv_bus", 7),  # bus losses (type 4)
    ("transmission", 4),  # gear losses (type 4)
    ("wheels", 2),  # aerodynamic drag heat (type 6)
    ("wheels", 3),  # rolling resistance heat (type 1)
    ("wheels", 5),  # brake heat (type 7)
    ("vcs", 2),  # 15 % VCS losses (type 1)
)
#: Sinks that are not temperatures, held at 0 ("all other external state profiles set to
#: zero", main text Sec. V.B): load torques of pumps/fans (their load is edge 4), the engine's
#: combustion-torque source (edge 1 reads only the head), loss/abstract sinks, and the cabin
#: heat load (A10: a heat input in W, 0 W).
ZERO_SINKS: tuple[tuple[str, int], ...] = (
    ("pump_1", 2), ("pump_2", 2), ("pump_3", 2), ("fan_1", 2), ("fan_2", 2),
    ("engine", 1), ("engine", 3), ("wheels", 4), ("wheels", 6), ("wheels", 7),
    ("gearbox_1", 3), ("gearbox_2", 3),
    ("virtual_inductor_1", 3), ("virtual_inductor_2", 3), ("virtual_inductor_3", 3),
    ("virtual_inductor_4", 3), ("virtual_inductor_5", 3), ("virtual_inductor_6", 3),
    ("cabin", 2),
)

# -- design (supplement Sec. IV; main text Eqs. 13-14) --------------------------------------
DESIGN_VARIABLES: tuple[DesignVariable, ...] = (
    DesignVariable("battery_heat_exchanger_size", 0.1, 100.0, 100.0,
                   description="theta_c1: heat exchanger near the battery (graph 23 c2, e5)"),
    DesignVariable("power_electronics_heat_exchanger_size", 0.1, 100.0, 100.0,
                   description="theta_c2: heat exchanger near the power electronics "
                   "(graph 10 c1, e5)"),
    DesignVariable("motor_heat_exchanger_size", 0.1, 100.0, 100.0,
                   description="theta_c3: heat exchanger near the motor (graph 32 c4, e6)"),
    DesignVariable("generator_heat_exchanger_size", 0.1, 100.0, 100.0,
                   description="theta_c4: heat exchanger near the generator (graph 32 c3, e5)"),
    DesignVariable("planetary_gear_heat_exchanger_size", 0.1, 100.0, 100.0,
                   description="theta_c5: heat exchanger near the planetary gear "
                   "(graph 32 c2, e4)"),
    DesignVariable("battery_parallel_strings", 1.0, 10.0, 3.0,
                   description="theta_c6: battery cells (strings of 76) in parallel; also "
                   "scales vehicle mass (Eqs. 9-10)"),
)
DESIGN_NAMES: tuple[str, ...] = tuple(d.name for d in DESIGN_VARIABLES)


def design_scalings() -> tuple[Scaling, ...]:
    """The Psi_c / Psi entries of supplement Sec. IV (battery e9 excluded, see A7)."""
    t1, t2, t3, t4, t5, t6 = DESIGN_NAMES
    out = [
        Scaling("battery_loop", "capacitance", 2, Proportional(t1)),
        Scaling("battery_loop", "edge", 5, Proportional(t1)),
        Scaling("pe_loop", "capacitance", 1, Proportional(t2)),
        Scaling("pe_loop", "edge", 5, Proportional(t2)),
        Scaling("transaxle_loop", "capacitance", 4, Proportional(t3)),
        Scaling("transaxle_loop", "edge", 6, Proportional(t3)),
        Scaling("transaxle_loop", "capacitance", 3, Proportional(t4)),
        Scaling("transaxle_loop", "edge", 5, Proportional(t4)),
        Scaling("transaxle_loop", "capacitance", 2, Proportional(t5)),
        Scaling("transaxle_loop", "edge", 4, Proportional(t5)),
    ]
    out += [Scaling("battery", "capacitance", k, Proportional(t6)) for k in range(1, 6)]
    # Sec. IV also lists battery edge 9; C48 drops it (graph 23 e5 dominates), and the
    # library refuses to scale a dropped edge (A7).
    out += [Scaling("battery", "edge", k, Proportional(t6)) for k in (5, 6, 7)]
    out.append(Scaling("battery", "edge", 4, Inverse(t6)))
    out.append(Scaling("wheels", "capacitance", 1, Affine(t6, *nl.F1_INERTIA)))
    out += [Scaling("wheels", "edge", k, Affine(t6, *nl.F2_MASS)) for k in (3, 4)]
    return tuple(out)


# -- operating point used for initial conditions and nominal inputs -------------------------
INITIAL_SOC = 0.5


def steady_machine_speed(voltage: float, machine: Component) -> float:
    """Steady speed, rad/s, of a motor-type machine with no load torque at ``voltage``.

    From L di/dt = V - k w - R i = 0 and J dw/dt = k i - b w = 0: w = V / (k + R b / k).
    """
    k = float(machine.edge(2).alpha)
    r = float(machine.edge(3).alpha)
    b = float(machine.edge(4).alpha)
    return voltage / (k + r * b / k)


def nominal_voltages() -> dict[str, float]:
    """Open-circuit operating voltages at the initial SOC and the nominal duty cycles.

    HV side: 76 V_oc(SOC_0) (no current, RC voltages 0); each converter's low side at
    duty * high side; the LV bus at converter 1's low side.
    """
    duty = {inst: spec[3] for inst, spec in DUTY_INPUTS.items()}
    hv = nl.CELLS_IN_SERIES * nl.open_circuit_voltage(INITIAL_SOC)
    lv = duty["converter_1"] * hv
    out = {"hv": hv, "lv": lv, "inverter": duty["inverter"] * hv,
           "rectifier": duty["rectifier"] * hv, "converter_1": lv}
    for k in range(2, 8):
        out[f"converter_{k}"] = duty[f"converter_{k}"] * lv
    return out


def _mass_flow(kind: str, omega: float) -> float:
    return nl.air_mass_flow(omega) if kind == "air" else nl.liquid_mass_flow(omega)


def build_system(ambient_degC: float = 25.0) -> SystemBuilder:
    """Declare the supplement's 42-component HEV (Tables 1-9, Sec. IV).

    Parameters
    ----------
    ambient_degC : float
        Ambient air temperature, degC: the value of every sink in :data:`AMBIENT_SINKS`
        and the initial value of every temperature state.
    """
    system = SystemBuilder("hev")
    mass_flow_of = {inst: name for name, (_, insts, _) in MASS_FLOW_INPUTS.items()
                    for inst in insts}
    for number in sorted(GRAPH_NUMBERS):
        inst = GRAPH_NUMBERS[number]
        comp = GRAPH_COMPONENTS[number]
        if inst in DUTY_INPUTS:
            inputs = {"duty": DUTY_INPUTS[inst][0]}
        elif inst in mass_flow_of:
            inputs = {"mass_flow": mass_flow_of[inst]}
        elif inst == "engine":
            inputs = {"throttle": "engine_throttle"}
        elif inst == "wheels":
            inputs = {"brake": "brake_command"}
        elif inst == "generator":
            inputs = {"gate": "rectifier_duty"}  # the rectifier's gates open its winding
        else:
            inputs = {}
        system.add(inst, comp, inputs=inputs)

    for conn, ga, ea, gb, eb, dominant, reason in TABLE_9:
        system.connect(conn, (GRAPH_NUMBERS[ga], ea), (GRAPH_NUMBERS[gb], eb),
                       dominant=dominant, reason=reason)

    # Inputs: 9 duty cycles, throttle, brake, 5 mass flows (16; the mass flows by fix F3).
    volts = nominal_voltages()
    for name, low, high, nominal, text in DUTY_INPUTS.values():
        system.add_input(name, low, high, nominal, "1", text)
    system.add_input("engine_throttle", 0.0, 1.0, 0.0, "1",
                     "engine throttle; tau_e = throttle * envelope(omega)")
    system.add_input("brake_command", 0.0, 1.0, 0.0, "1",
                     "brake command; brake torque 3840 * u * f_sig(omega) N*m")
    add_mass_flow_inputs(system, MASS_FLOW_INPUTS, volts, "supp.")
    set_sinks(system, AMBIENT_SINKS, ZERO_SINKS, ambient_degC)
    # Initial conditions: temperatures at ambient, SOC 0.5, speeds/currents/distance 0,
    # voltages at the open-circuit operating point, VCS state 1 at its steady value.
    set_initial_conditions(system, volts, INITIAL_SOC, ("inverter", "rectifier", "converter_1"),
                           ambient_degC)
    add_design(system, DESIGN_VARIABLES, design_scalings())
    return system


def add_mass_flow_inputs(system: SystemBuilder, mass_flow_inputs: dict, volts: dict[str, float],
                         source: str) -> None:
    """Declare one mass-flow input per entry of ``mass_flow_inputs`` (name -> (machine,
    instances, "air" or "liquid")): bounds the fan or pump map over its speed range, kg/s,
    nominal at the machine's steady speed on its converter's nominal voltage (``volts``);
    ``source`` names the supplement the equations come from in each description."""
    for name, (machine, _, kind) in mass_flow_inputs.items():
        speeds = PUMP_SPEED_RANGE if kind == "liquid" else FAN_SPEED_RANGE
        low, high = (_mass_flow(kind, w) for w in speeds)
        comp = c.PUMP if kind == "liquid" else c.FAN
        nominal = _mass_flow(kind, steady_machine_speed(volts[MACHINE_CONVERTER[machine]],
                                                        comp))
        system.add_input(name, low, high, nominal, "kg/s",
                         f"{kind} mass flow driven by {machine} ({source} Eq. "
                         f"{7 if kind == 'air' else 8}); bounds = map over "
                         f"{speeds[0]:g}-{speeds[1]:g} rad/s")


def set_sinks(system: SystemBuilder, ambient_sinks, zero_sinks, ambient_degC: float) -> None:
    """Ambient sinks at ``ambient_degC`` (degC), the others at 0."""
    for inst, number in ambient_sinks:
        system.set_external(inst, number, float(ambient_degC))
    for inst, number in zero_sinks:
        system.set_external(inst, number, 0.0)


def set_initial_conditions(system: SystemBuilder, volts: dict[str, float], initial_soc: float,
                           hv_converters: tuple[str, ...], ambient_degC: float) -> None:
    """Temperatures at ambient (degC), SOC ``initial_soc``, the buses and converters at
    ``volts`` (V; ``hv_converters`` hang on the high-voltage bus, ``converter_2`` ...
    ``converter_7`` on the low-voltage one), VCS state 1 at its steady value; every other
    state (speeds, currents, distance) starts at 0."""
    for inst, comp in system.instances.items():
        for v in comp.vertices:
            if v.unit == "degC" and not v.is_algebraic:
                system.set_initial(inst, v.number, ambient_degC)
    system.set_initial("battery", 1, initial_soc)
    system.set_initial("hv_bus", 1, volts["hv"])
    for inst in hv_converters:
        system.set_initial(inst, 1, volts["hv"])
        system.set_initial(inst, 3, volts[inst])
    system.set_initial("lv_bus", 1, volts["lv"])
    for k in range(2, 8):
        system.set_initial(f"converter_{k}", 1, volts["lv"])
        system.set_initial(f"converter_{k}", 3, volts[f"converter_{k}"])
    system.set_initial("vcs", 1, float(c.VCS.edge(1).alpha) * volts["converter_4"] ** 2)


def add_design(system: SystemBuilder, variables, scalings) -> None:
    """Declare the design variables and the scalings (Eq. 3) they act through."""
    for variable in variables:
        system.add_design_variable(variable)
    for scaling in scalings:
        system.scale(scaling)
