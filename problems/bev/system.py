"""The BEV: the HEV's graphs without engine, generator, rectifier, planetary gear, gearboxes.

battery -> HV bus -> inverter -> motor -> single-speed reduction -> wheels, with the HEV's
LV bus, its seven DC-DC converters and the thermal management they power: the battery
loop (pump 2, chiller through the VCS loop), the power-electronics loop (pump 1,
radiator 1, fan 1 and the air path), the motor's loop (the transaxle loop, pump 3,
radiator 2), the VCS and the cabin (fan 2). Instances, connections, sinks and inputs are
the HEV's (:mod:`ccdmpc_problems.hev.system`, imported), less what the removed components
touch; decisions in ``problems/bev/ASSUMPTIONS.md``.
"""

from __future__ import annotations

from dataclasses import replace

from ccdmpc.graph import Affine, DesignVariable, Scaling, SystemBuilder
from ccdmpc_problems.hev import nonlinear as hev_nl
from ccdmpc_problems.hev import system as hev

from . import components as c

#: HEV graph numbers (supplement Sec. III) the BEV does not have: rectifier, generator,
#: gearbox 1, gearbox 2, engine, planetary gear.
REMOVED_GRAPHS = (37, 38, 39, 40, 41, 42)
#: Instance names that differ from the HEV's (graph 5, the transmission, is a reduction).
RENAMED = {5: "reduction"}
#: Components that differ from the HEV's (derived in :mod:`.components`).
DERIVED = {1: c.BATTERY, 2: c.HV_BUS, 5: c.REDUCTION, 12: c.THERMAL_COMBINER,
           32: c.TRANSAXLE_LOOP}

#: HEV graph number -> BEV instance name (36 components).
GRAPH_NUMBERS: dict[int, str] = {n: RENAMED.get(n, name) for n, name in
                                 hev.GRAPH_NUMBERS.items() if n not in REMOVED_GRAPHS}
#: HEV graph number -> component declaration.
GRAPH_COMPONENTS = {n: DERIVED.get(n, hev.GRAPH_COMPONENTS[n]) for n in GRAPH_NUMBERS}

#: Reasons that read differently in the BEV.
_REASONS = {5: f"reduction e6 dominates: motor:wheel = 3.58 x {c.REDUCTION.edge(6).alpha:.4g} "
               f"= {c.REDUCTION_RATIO} (wheels e1 is a plain coupling, HEV A9)"}
#: The HEV's Table 9 rows whose two graphs both exist here (50 of 60: C41 and C50-C60 go),
#: numbered as in the HEV.
CONNECTIONS: tuple[tuple[int, int, int, int, int, int, str], ...] = tuple(
    (conn, ga, ea, gb, eb, dominant, _REASONS.get(conn, reason))
    for conn, ga, ea, gb, eb, dominant, reason in hev.TABLE_9
    if ga in GRAPH_NUMBERS and gb in GRAPH_NUMBERS)

# -- inputs ---------------------------------------------------------------------------------
#: HV bus voltage ratio BEV / HEV at equal SOC (cells in series).
HV_RATIO = c.SERIES_SCALE


def _duty_inputs() -> dict[str, tuple[str, float, float, float, str]]:
    """The HEV's duty inputs without the rectifier; converter 1's band divided by HV_RATIO,
    so the LV bus sits at the HEV's voltage for the same SOC."""
    out = {}
    for inst, (name, low, high, nominal, text) in hev.DUTY_INPUTS.items():
        if inst == "rectifier":
            continue
        if inst == "converter_1":
            low, high, nominal = (v / HV_RATIO for v in (low, high, nominal))
            text += f" (HEV band / {HV_RATIO:.4g}: the HEV's LV voltage)"
        out[inst] = (name, low, high, nominal, text)
    return out


DUTY_INPUTS = _duty_inputs()
#: The HEV's five mass-flow inputs (pumps 1-3, fans 1-2), unchanged.
MASS_FLOW_INPUTS = hev.MASS_FLOW_INPUTS

# -- sinks ----------------------------------------------------------------------------------
_RENAME_INSTANCE = {"transmission": "reduction"}
#: The HEV's ambient sinks (transmission -> reduction), plus the ends the removed
#: components leave behind; these carry no flow (their edges are at 0 in :mod:`.components`).
AMBIENT_SINKS: tuple[tuple[str, int], ...] = tuple(
    (_RENAME_INSTANCE.get(inst, inst), n) for inst, n in hev.AMBIENT_SINKS) + (
    ("thermal_combiner", 2),  # was the rectifier's temperature (C41), e2 at 0
    ("transaxle_loop", 1),  # was the planetary gear's temperature (C51), e4 at 0
    ("transaxle_loop", 2),  # was the generator's temperature (C50), e5 at 0
)
_GONE = {hev.GRAPH_NUMBERS[n] for n in REMOVED_GRAPHS}
#: The HEV's zero sinks of the components that remain, plus the open branches' ends.
ZERO_SINKS: tuple[tuple[str, int], ...] = tuple(
    (inst, n) for inst, n in hev.ZERO_SINKS if inst not in _GONE) + (
    ("hv_bus", 2),  # was the rectifier's voltage (C54), e5 at 0
    ("reduction", 2),  # was the ring gear's speed (C60), e5 at 0
)

# -- design ---------------------------------------------------------------------------------
#: Strings of 96 cells in parallel at the base design (24.1 kWh, ASSUMPTIONS.md section 2).
BASE_PARALLEL_STRINGS = 13.0
#: Vehicle mass at the base design, kg: curb mass + 136 kg (ASSUMPTIONS.md section 2).
CURB_MASS_KG = 1500.0
TEST_LOAD_KG = 136.0
#: Mass of one string of 96 HEV cells, kg: the HEV's string mass (Eq. 10 slope, 76 cells)
#: times 96/76.
STRING_MASS_KG = hev_nl.F2_MASS[1] * c.SERIES_SCALE
#: Mass without the cells: the base design's vehicle mass less its strings.
MASS_WITHOUT_CELLS_KG = CURB_MASS_KG + TEST_LOAD_KG - STRING_MASS_KG * BASE_PARALLEL_STRINGS
#: Vehicle-mass factor f_2 = MASS_WITHOUT_CELLS_KG + STRING_MASS_KG theta (HEV Eq. 10's form).
F2_MASS = (MASS_WITHOUT_CELLS_KG, STRING_MASS_KG)
_R2 = hev_nl.WHEEL_RADIUS_M ** 2
#: Rotating inertia of the wheels, kg m^2: the HEV's f_1 offset less its mass x r^2 (Eqs. 9-10).
WHEEL_ROTATING_INERTIA = hev_nl.F1_INERTIA[0] - hev_nl.F2_MASS[0] * _R2
#: Inertia factor f_1 = rotating inertia + mass x r^2 (HEV Eq. 9's form).
F1_INERTIA = (WHEEL_ROTATING_INERTIA + MASS_WITHOUT_CELLS_KG * _R2, STRING_MASS_KG * _R2)

#: The design variables that remain: the HEV's theta_c1-3 as declared, and theta_c6 with
#: bounds around the base pack.
_KEPT = ("battery_heat_exchanger_size", "power_electronics_heat_exchanger_size",
         "motor_heat_exchanger_size")
DESIGN_VARIABLES: tuple[DesignVariable, ...] = tuple(
    d for d in hev.DESIGN_VARIABLES if d.name in _KEPT) + tuple(
    replace(d, lower=8.0, upper=20.0, nominal=BASE_PARALLEL_STRINGS,
            description="strings of 96 cells in parallel (8-20: 14.8-37.1 kWh); also "
            "scales vehicle mass (f_1, f_2)")
    for d in hev.DESIGN_VARIABLES if d.name == "battery_parallel_strings")
DESIGN_NAMES: tuple[str, ...] = tuple(d.name for d in DESIGN_VARIABLES)


def design_scalings() -> tuple[Scaling, ...]:
    """The HEV's scalings of the remaining variables; the wheels' with the BEV's f_1, f_2."""
    affine = {("wheels", "capacitance", 1): F1_INERTIA, ("wheels", "edge", 3): F2_MASS,
              ("wheels", "edge", 4): F2_MASS}
    out = []
    for s in hev.design_scalings():
        if s.factor.variable not in DESIGN_NAMES:
            continue
        key = (s.instance, s.target, s.number)
        if key in affine:
            s = replace(s, factor=Affine(s.factor.variable, *affine[key]))
        out.append(s)
    return tuple(out)


# -- operating point ------------------------------------------------------------------------
#: Initial SOC (a charged pack; ASSUMPTIONS.md section 4).
INITIAL_SOC = 0.9


def nominal_voltages(soc: float = INITIAL_SOC) -> dict[str, float]:
    """Open-circuit operating voltages at ``soc`` and the nominal duties (HEV's rule)."""
    duty = {inst: spec[3] for inst, spec in DUTY_INPUTS.items()}
    hv = c.CELLS_IN_SERIES * hev_nl.open_circuit_voltage(soc)
    lv = duty["converter_1"] * hv
    out = {"hv": hv, "lv": lv, "inverter": duty["inverter"] * hv, "converter_1": lv}
    for k in range(2, 8):
        out[f"converter_{k}"] = duty[f"converter_{k}"] * lv
    return out


def build_system(ambient_degC: float = 25.0) -> SystemBuilder:
    """Declare the BEV (36 of the HEV's 42 graphs, 50 of its 60 connections).

    Parameters
    ----------
    ambient_degC : float
        Ambient air temperature, degC: every ambient sink and every initial temperature.
    """
    system = SystemBuilder("bev")
    mass_flow_of = {inst: name for name, (_, insts, _) in MASS_FLOW_INPUTS.items()
                    for inst in insts}
    for number in sorted(GRAPH_NUMBERS):
        inst = GRAPH_NUMBERS[number]
        if inst in DUTY_INPUTS:
            inputs = {"duty": DUTY_INPUTS[inst][0]}
        elif inst in mass_flow_of:
            inputs = {"mass_flow": mass_flow_of[inst]}
        elif inst == "wheels":
            inputs = {"brake": "brake_command"}
        else:
            inputs = {}
        system.add(inst, GRAPH_COMPONENTS[number], inputs=inputs)

    for conn, ga, ea, gb, eb, dominant, reason in CONNECTIONS:
        system.connect(conn, (GRAPH_NUMBERS[ga], ea), (GRAPH_NUMBERS[gb], eb),
                       dominant=dominant, reason=reason)

    # Inputs: 8 duty cycles, brake, 5 mass flows (14).
    volts = nominal_voltages()
    for name, low, high, nominal, text in DUTY_INPUTS.values():
        system.add_input(name, low, high, nominal, "1", text)
    system.add_input("brake_command", 0.0, 1.0, 0.0, "1",
                     "brake command; brake torque 3840 * u * f_sig(omega) N*m")
    hev.add_mass_flow_inputs(system, MASS_FLOW_INPUTS, volts, "HEV supp.")
    hev.set_sinks(system, AMBIENT_SINKS, ZERO_SINKS, ambient_degC)
    # Initial conditions (the HEV's rule): temperatures at ambient, SOC INITIAL_SOC,
    # speeds/currents/distance 0, voltages at the open-circuit operating point, VCS state 1
    # at its steady value.
    hev.set_initial_conditions(system, volts, INITIAL_SOC, ("inverter", "converter_1"),
                               ambient_degC)
    hev.add_design(system, DESIGN_VARIABLES, design_scalings())
    return system
