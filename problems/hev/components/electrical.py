"""Electrical components of the HEV (supplement Tables 1-2)."""

from __future__ import annotations

from ccdmpc.graph import Component, Edge, External, Vertex

from .. import nonlinear as nl

BATTERY = Component(
    kind="battery",
    vertices=(
        Vertex(1, "state_of_charge", 3, nl.battery_soc_capacitance(), "1"),
        Vertex(2, "rc_voltage_1", 2, 3.35e5, "V"),
        Vertex(3, "rc_voltage_2", 2, 9.21e6, "V"),
        Vertex(4, "core_temperature", 1, 4765.2, "degC"),
        Vertex(5, "surface_temperature", 1, 342.0, "degC"),
        Vertex(6, "current", 2, 0.0, "A"),
    ),
    externals=(
        # FIX F2 (A2): Table 1 labels 1s "Temperature"; edge 8 is the terminal power i*V and
        # C1 merges 1s with the HV-bus voltage, so it is a voltage.
        External(1, "hv_bus_voltage", "V"),
        External(2, "coolant_temperature", "degC"),
    ),
    edges=(
        Edge(1, 1, 6, 2, nl.battery_source_alpha(), unit="V"),  # 76 V_oc(SOC) * i
        Edge(2, 6, 2, 3, 76.0, unit="1"),  # 76 i v_1
        Edge(3, 6, 3, 3, 76.0, unit="1"),  # 76 i v_2
        Edge(4, 6, 4, 4, 0.754, unit="Ohm"),  # i^2 R_s -> core
        Edge(5, 2, 4, 4, 2.02e4, unit="1/Ohm"),  # v_1^2 / R_1 -> core
        Edge(6, 3, 4, 4, 1.10e4, unit="1/Ohm"),  # v_2^2 / R_2 -> core
        Edge(7, 4, 5, 5, 39.2, unit="W/K"),  # core -> surface
        Edge(8, 6, "1s", 3, 1.0, unit="1"),  # terminal power i * V_bus
        Edge(9, 5, "2s", 5, 1.0, unit="W/K"),  # surface -> coolant (dropped by C48, A7)
    ),
    description="Supplement Tables 1-2, battery: 76 cells in series, per-string parameters; "
    "theta_c6 strings in parallel scale it (Sec. IV).",
)

HV_BUS = Component(
    kind="hv_bus",
    vertices=(
        Vertex(1, "bus_voltage", 2, 1.0, "V"),
        Vertex(2, "rectifier_branch_current", 2, 0.0, "A"),
        Vertex(3, "inverter_branch_current", 2, 0.0, "A"),
        Vertex(4, "converter_branch_current", 2, 0.0, "A"),
    ),
    externals=(
        External(1, "battery_current", "A"),
        External(2, "rectifier_voltage", "V"),
        External(3, "inverter_voltage", "V"),
        External(4, "converter_voltage", "V"),
        External(5, "heat_sink_temperature", "degC"),
    ),
    edges=(
        Edge(1, "1s", 1, 3, 1.0),
        Edge(2, 2, 1, 3, 1.0),
        Edge(3, 1, 3, 3, 1.0),
        Edge(4, 1, 4, 3, 1.0),
        Edge(5, "2s", 2, 3, 1.0),
        Edge(6, 3, "3s", 3, 1.0),
        Edge(7, 4, "4s", 3, 1.0),
        Edge(8, 1, "5s", 4, 1.0e-4, unit="1/Ohm"),
        Edge(9, 2, "5s", 4, 1.0e-4, unit="Ohm"),
        Edge(10, 3, "5s", 4, 1.0e-4, unit="Ohm"),
        Edge(11, 4, "5s", 4, 1.0e-4, unit="Ohm"),
    ),
    description="Supplement Tables 1-2, high-voltage bus.",
)

LV_BUS = Component(
    kind="lv_bus",
    vertices=(
        Vertex(1, "bus_voltage", 2, 1.0, "V"),
        Vertex(2, "supply_current", 2, 0.0, "A"),
    ),
    externals=(
        External(1, "supply_voltage", "V"),
        External(2, "load_current_1", "A"),
        External(3, "load_current_2", "A"),
        External(4, "load_current_3", "A"),
        External(5, "load_current_4", "A"),
        External(6, "load_current_5", "A"),
        External(7, "heat_sink_temperature", "degC"),
        External(8, "load_current_6", "A"),
    ),
    edges=(
        Edge(1, "1s", 2, 3, 1.0),
        Edge(2, 2, 1, 3, 1.0),
        Edge(3, 1, "2s", 3, 1.0),
        Edge(4, 1, "3s", 3, 1.0),
        Edge(5, 1, "4s", 3, 1.0),
        Edge(6, 1, "5s", 3, 1.0),
        Edge(7, 1, "6s", 3, 1.0),
        Edge(8, 1, "7s", 4, 1.0e-4, unit="1/Ohm"),
        Edge(9, 2, "7s", 4, 1.0e-4, unit="Ohm"),
        Edge(10, 1, "8s", 3, 1.0),
    ),
    description="Supplement Tables 1-2, low-voltage bus.",
)

#: Inverter / rectifier / DC-DC converter (Tables 1-2), with the converter's thermal
#: capacitance; the variants below change only that value (and, for the rectifier, the
#: direction of edges 1, 2, 4, 6). Vertex 1 is the high side (V_3 ~ duty * V_1).
CONVERTER = Component(
    kind="converter",
    vertices=(
        Vertex(1, "high_side_voltage", 2, 0.05, "V"),
        Vertex(2, "switch_current", 2, 0.0, "A"),
        Vertex(3, "low_side_voltage", 2, 0.05, "V"),
        Vertex(4, "temperature", 1, 2950.0, "degC"),
    ),
    externals=(
        External(1, "high_side_current", "A"),
        External(2, "low_side_current", "A"),
        External(3, "heat_sink_temperature", "degC"),
    ),
    edges=(
        Edge(1, "1s", 1, 3, 1.0),
        Edge(2, 1, 2, 8, 1.0, input="duty"),  # duty * V_1 * i
        Edge(3, 1, 4, 4, 1.0e-4, unit="1/Ohm"),
        Edge(4, 2, 3, 3, 1.0),
        Edge(5, 2, 4, 4, 0.0050, unit="Ohm"),
        Edge(6, 3, "2s", 3, 1.0),
        Edge(7, 3, 4, 4, 1.0e-4, unit="1/Ohm"),
        Edge(8, 4, "3s", 5, 100.0, unit="W/K"),
    ),
    description="Supplement Tables 1-2, DC-DC converter (Conv: c_4 = 2950 J/K).",
)
INVERTER = CONVERTER.with_values(kind="inverter", capacitances={4: 8849.0})
#: "Rectifiers are identical to inverters and converters, but with component edges 1, 2, 4,
#: and 6 in the reverse direction" (supplement Sec. II.A); Rec: c_4 = 6055 J/K.
#: Its gates act on the generator's winding (GENERATOR below), not on edge 5.
RECTIFIER = INVERTER.with_values(kind="rectifier", capacitances={4: 6055.0}) \
    .with_reversed_edges((1, 2, 4, 6))
