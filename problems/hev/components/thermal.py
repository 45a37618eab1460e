"""Thermal management components of the HEV (supplement Tables 5-6)."""

from __future__ import annotations

from ccdmpc.graph import Component, Edge, External, Vertex

#: Transaxle-loop split coefficient, J/(kg K): Table 6 prints 1333; 3 x 1333 != 4000 (A11).
TRANSAXLE_SPLIT_CP = 4000.0 / 3.0
AIR_CP = 1008.0  # J/(kg K), Table 6
COOLANT_CP = 4000.0  # J/(kg K), Table 6


# FIX F3 (A3): the 15 edges whose alpha is a specific heat but whose type is printed as 1
# (air path e1-6, PE loop e1-4, cabin air path e1, e3, e4, cabin e1, e3) are type 7 with
# the circuit's mass flow u (kg/s): y = c_p * u * T_tail, as the battery and transaxle loops.
AIR_PATH = Component(
    kind="air_path",
    vertices=tuple(Vertex(i, f"air_temperature_{i}", 1, 77.8, "degC") for i in range(1, 6)),
    externals=(
        External(1, "inlet_air_temperature", "degC"),
        External(2, "outlet_air_temperature", "degC"),
        External(3, "radiator_1_temperature", "degC"),
        External(4, "radiator_2_temperature", "degC"),
        External(5, "unused_source_temperature", "degC"),
        External(6, "vcs_condenser_source", "W"),
        External(7, "fan_temperature", "degC"),
    ),
    edges=(
        Edge(1, "1s", 1, 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(2, 1, 2, 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(3, 2, 3, 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(4, 3, 4, 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(5, 4, 5, 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(6, 5, "2s", 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        # A8: zero-conductance placeholders; where connected the partner edge dominates.
        Edge(7, "3s", 1, 5, 0.0, unit="W/K"),
        Edge(8, "4s", 2, 5, 0.0, unit="W/K"),
        Edge(9, "5s", 3, 5, 0.0, unit="W/K"),
        Edge(10, "6s", 4, 5, 0.0, unit="W/K"),
        Edge(11, "7s", 5, 5, 0.0, unit="W/K"),
    ),
    description="Supplement Tables 5-6, air cooling path through the vehicle (F3).",
)

PE_LOOP = Component(
    kind="pe_loop",
    vertices=(
        Vertex(1, "coolant_temperature_1", 1, 1.34e3, "degC"),
        Vertex(2, "coolant_temperature_2", 1, 336.0, "degC"),
        Vertex(3, "coolant_temperature_3", 1, 671.0, "degC"),
        Vertex(4, "coolant_temperature_4", 1, 336.0, "degC"),
    ),
    externals=(
        External(1, "electronics_temperature", "degC"),
        External(2, "unused_sink_temperature", "degC"),
        External(3, "radiator_temperature", "degC"),
        External(4, "pump_temperature", "degC"),
    ),
    edges=(
        Edge(1, 1, 2, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(2, 2, 3, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(3, 3, 4, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(4, 4, 1, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(5, "1s", 1, 5, 905.0, unit="W/K"),
        Edge(6, 2, "2s", 5, 0.0, unit="W/K"),
        Edge(7, 3, "3s", 5, 151.0, unit="W/K"),
        Edge(8, "4s", 4, 5, 100.0, unit="W/K"),
    ),
    description="Supplement Tables 5-6, power-electronics liquid cooling loop (F3).",
)

CABIN = Component(
    kind="cabin",
    vertices=(Vertex(1, "air_temperature", 1, 3.84e3, "degC"),),
    externals=(
        External(1, "supply_air_temperature", "degC"),
        # A10: labelled "Temperature", but edge 2 (type 1, alpha = 1) injects x_2s watts:
        # read as a heat load in W, 0 in the paper's runs.
        External(2, "heat_load", "W"),
        External(3, "exhaust_air_temperature", "degC"),
    ),
    edges=(
        Edge(1, "1s", 1, 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(2, "2s", 1, 1, 1.0, unit="1"),
        Edge(3, 1, "3s", 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
    ),
    description="Supplement Tables 5-6, cabin (F3, A10).",
)

CABIN_AIR_PATH = Component(
    kind="cabin_air_path",
    vertices=(
        Vertex(1, "air_temperature_1", 1, 25.7, "degC"),
        Vertex(2, "air_temperature_2", 1, 25.7, "degC"),
    ),
    externals=(
        External(1, "evaporator_coolant_temperature", "degC"),
        External(2, "inlet_air_temperature", "degC"),
        External(3, "cabin_temperature", "degC"),
        External(4, "fan_temperature", "degC"),
    ),
    edges=(
        Edge(1, 1, 2, 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(2, 1, "1s", 5, 33.3, unit="W/K"),
        Edge(3, "2s", 1, 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(4, 2, "3s", 7, AIR_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(5, "4s", 2, 5, 1000.0, unit="W/K"),
    ),
    description="Supplement Tables 5-6, cabin inlet air path (F3).",
)

VCS = Component(
    kind="vcs",
    vertices=(
        # A5: the VCS states are powers (W): dx_1/dt = 1.64 V^2 - x_1 and x_2 = 0.85 x_1;
        # heat absorbed 4.16 x_2 (evaporator), rejected 5.16 x_2 (condenser), COP 4.16.
        Vertex(1, "compressor_power", 1, 1.0, "W"),
        Vertex(2, "refrigerant_power", 1, 0.0, "W"),
    ),
    externals=(
        External(1, "supply_voltage", "V"),
        External(2, "loss_sink_temperature", "degC"),
        External(3, "evaporator_coolant_temperature", "degC"),
        External(4, "condenser_air_temperature", "degC"),
    ),
    edges=(
        Edge(1, "1s", 1, 4, 1.64, unit="1/Ohm"),
        Edge(2, 1, 2, 1, 0.85),
        Edge(3, 1, "2s", 1, 0.15),
        Edge(4, "3s", 2, 2, 4.16),
        Edge(5, 2, "4s", 1, 5.16),
    ),
    description="Supplement Tables 5-6, vapor compression system (A5).",
)

BATTERY_LOOP = Component(
    kind="battery_loop",
    vertices=(
        Vertex(1, "coolant_temperature_1", 1, 555.0, "degC"),
        Vertex(2, "coolant_temperature_2", 1, 1.11e3, "degC"),
        Vertex(3, "coolant_temperature_3", 1, 278.0, "degC"),
    ),
    externals=(
        External(1, "chiller_temperature", "degC"),
        External(2, "battery_surface_temperature", "degC"),
        External(3, "pump_temperature", "degC"),
    ),
    edges=(
        Edge(1, 1, 2, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(2, 2, 3, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(3, 3, 1, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(4, 1, "1s", 5, 1000.0, unit="W/K"),
        Edge(5, "2s", 2, 5, 43.75, unit="W/K"),
        Edge(6, "3s", 3, 5, 1000.0, unit="W/K"),
    ),
    description="Supplement Tables 5-6, battery liquid cooling loop.",
)

VCS_LOOP = Component(
    kind="vcs_loop",
    vertices=tuple(Vertex(i, f"coolant_temperature_{i}", 1, 6.0e3, "degC")
                   for i in range(1, 4)),
    externals=(
        External(1, "evaporator_temperature", "degC"),
        External(2, "battery_loop_temperature", "degC"),
        External(3, "cabin_air_temperature", "degC"),
    ),
    edges=(
        # Type 1 with alpha = c_p * m = 400 W/K: the VCS loop has no pump, its flow is fixed.
        Edge(1, 1, 2, 1, 400.0, unit="W/K"),
        Edge(2, 2, 3, 1, 400.0, unit="W/K"),
        Edge(3, 3, 1, 1, 400.0, unit="W/K"),
        Edge(4, 1, "1s", 5, 1000.0, unit="W/K"),
        Edge(5, "2s", 2, 5, 1000.0, unit="W/K"),
        Edge(6, "3s", 3, 5, 1000.0, unit="W/K"),
    ),
    description="Supplement Tables 5-6, VCS liquid cooling loop.",
)

_S = TRANSAXLE_SPLIT_CP
TRANSAXLE_LOOP = Component(
    kind="transaxle_loop",
    vertices=(
        Vertex(1, "coolant_temperature_1", 1, 645.0, "degC"),
        Vertex(2, "coolant_temperature_2", 1, 1.29e3, "degC"),
        Vertex(3, "coolant_temperature_3", 1, 2.58e3, "degC"),
        Vertex(4, "coolant_temperature_4", 1, 3.87e3, "degC"),
        Vertex(5, "coolant_temperature_5", 1, 645.0, "degC"),
        Vertex(6, "coolant_temperature_6", 1, 645.0, "degC"),
        Vertex(7, "coolant_temperature_7", 1, 3.87e3, "degC"),
        Vertex(8, "coolant_temperature_8", 1, 645.0, "degC"),
    ),
    externals=(
        External(1, "planetary_gear_temperature", "degC"),
        External(2, "generator_temperature", "degC"),
        External(3, "motor_temperature", "degC"),
        External(4, "unused_sink_temperature", "degC"),
        External(5, "radiator_temperature", "degC"),
        External(6, "pump_temperature", "degC"),
    ),
    edges=(
        # FIX A11: Table 6 prints 1333 for the three-way split; 4000/3 keeps enthalpy exact.
        Edge(1, 1, 2, 7, _S, input="mass_flow", unit="J/(kg K)"),
        Edge(2, 1, 3, 7, _S, input="mass_flow", unit="J/(kg K)"),
        Edge(3, 1, 4, 7, _S, input="mass_flow", unit="J/(kg K)"),
        Edge(4, "1s", 2, 5, 1600.0, unit="W/K"),
        Edge(5, "2s", 3, 5, 53.33, unit="W/K"),
        Edge(6, "3s", 4, 5, 216.7, unit="W/K"),
        Edge(7, 2, 5, 7, _S, input="mass_flow", unit="J/(kg K)"),
        Edge(8, 3, 5, 7, _S, input="mass_flow", unit="J/(kg K)"),
        Edge(9, 4, 5, 7, _S, input="mass_flow", unit="J/(kg K)"),
        Edge(10, 5, 6, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(11, 6, "4s", 5, 0.0, unit="W/K"),
        Edge(12, 6, 7, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(13, 7, "5s", 5, 1.0, unit="W/K"),
        Edge(14, 7, 8, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(15, 8, 1, 7, COOLANT_CP, input="mass_flow", unit="J/(kg K)"),
        Edge(16, "6s", 8, 5, 1.0, unit="W/K"),
    ),
    description="Supplement Tables 5-6, transaxle liquid cooling loop (A11).",
)
