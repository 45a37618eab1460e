"""Connectors of the HEV (supplement Tables 7-8)."""

from __future__ import annotations

from ccdmpc.graph import Component, Edge, External, Vertex

VIRTUAL_INDUCTOR = Component(
    kind="virtual_inductor",
    vertices=(Vertex(1, "current", 2, 0.0, "A"),),
    externals=(External(1, "supply_voltage", "V"), External(2, "load_voltage", "V"),
               External(3, "loss_sink", "")),
    edges=(
        Edge(1, "1s", 1, 3, 1.0),
        Edge(2, 1, "2s", 3, 1.0),
        Edge(3, 1, "3s", 4, 1.0e-4, unit="Ohm"),
    ),
    description="Supplement Tables 7-8, virtual inductor.",
)

GEARBOX = Component(
    kind="gearbox",
    vertices=(Vertex(1, "torque", 2, 0.0, "N*m"),),
    externals=(External(1, "input_angular_velocity", "rad/s"),
               External(2, "output_angular_velocity", "rad/s"), External(3, "loss_sink", "")),
    edges=(
        Edge(1, "1s", 1, 3, 1.0),
        Edge(2, 1, "2s", 3, 1.0),
        Edge(3, 1, "3s", 4, 0.0),
    ),
    description="Supplement Tables 7-8, gearbox (rigid coupling, lossless).",
)

RADIATOR = Component(
    kind="radiator",
    vertices=(Vertex(1, "temperature", 1, 1.0, "degC"),),
    externals=(External(1, "coolant_temperature", "degC"), External(2, "air_temperature", "degC")),
    edges=(
        Edge(1, "1s", 1, 5, 1000.0, unit="W/K"),
        Edge(2, 1, "2s", 5, 1000.0, unit="W/K"),
    ),
    description="Supplement Tables 7-8, radiator.",
)

THERMAL_COMBINER = Component(
    kind="thermal_combiner",
    vertices=(Vertex(1, "temperature", 1, 884.9, "degC"),),
    externals=(External(1, "coolant_temperature", "degC"),)
    + tuple(External(k, f"device_temperature_{k - 1}", "degC") for k in range(2, 11)),
    edges=(Edge(1, 1, "1s", 5, 100.0, unit="W/K"),)
    + tuple(Edge(k, f"{k}s", 1, 5, 100.0, unit="W/K") for k in range(2, 11)),
    description="Supplement Tables 7-8, thermal combiner of the power electronics.",
)
