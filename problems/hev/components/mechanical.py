"""Mechanical components of the HEV (supplement Tables 3-4)."""

from __future__ import annotations

from ccdmpc.graph import Component, Edge, External, Vertex

from .. import nonlinear as nl

MOTOR = Component(
    kind="motor",
    vertices=(
        Vertex(1, "current", 2, 0.05, "A"),  # c = L, H
        Vertex(2, "angular_velocity", 2, 0.05, "rad/s"),  # c = J, kg m^2
        Vertex(3, "temperature", 1, 3.0e4, "degC"),
    ),
    externals=(
        External(1, "voltage", "V"),
        External(2, "load_torque", "N*m"),
        External(3, "heat_sink_temperature", "degC"),
    ),
    edges=(
        Edge(1, "1s", 1, 3, 1.0),  # V * i
        Edge(2, 1, 2, 3, 0.15, unit="J/A"),  # k i omega
        Edge(3, 1, 3, 4, 0.01, unit="Ohm"),  # i^2 R
        Edge(4, 2, 3, 4, 0.0, unit="J s"),  # b omega^2
        Edge(5, 2, "2s", 3, 1.0),  # omega * tau_load
        Edge(6, 3, "3s", 5, 100.0, unit="W/K"),
    ),
    description="Supplement Tables 3-4, motor (Mot).",
)
PUMP = MOTOR.with_values(kind="pump", capacitances={3: 10.0},
                         alphas={2: 0.25, 3: 0.05, 4: 0.05, 6: 1000.0})
FAN = MOTOR.with_values(kind="fan", capacitances={3: 10.0},
                        alphas={2: 0.25, 3: 0.05, 4: 0.05, 6: 1000.0})
#: "Generators are also identical to motors in structure, but with component edges 1, 2,
#: and 5 in the reverse direction" (supplement Sec. II.B); Gen: c_3 = 1.33e4 J/K.
#: Edge 3's winding resistance reads the rectifier's duty (input slot "gate"): duty 0
#: disables the rectifier's gates and opens the generator's own circuit, as an inverter
#: with its gates off opens the machine (its off state; ASSUMPTIONS.md "Powertrain that
#: cannot cheat").
GENERATOR = MOTOR.with_values(kind="generator", capacitances={3: 1.33e4},
                              alphas={3: nl.generator_winding_alpha("gate")}) \
    .with_reversed_edges((1, 2, 5))

ENGINE = Component(
    kind="engine",
    vertices=(Vertex(1, "angular_velocity", 2, 0.18, "rad/s"),),
    externals=(External(1, "combustion_torque", "N*m"), External(2, "output_torque", "N*m"),
               External(3, "clutch_housing", "")),
    edges=(
        Edge(1, "1s", 1, 2, nl.engine_torque_alpha("throttle"), unit="N*m"),  # tau_e * omega
        Edge(2, 1, "2s", 3, 1.0),
        # ADDED (ASSUMPTIONS.md): a one-way clutch to the housing, b(omega) omega^2 with
        # b ~ 1e5 N*m*s below -0.05 rad/s and ~0 at rest and forwards: no reverse running.
        Edge(3, 1, "3s", 4, nl.one_way_clutch_alpha(), unit="N*m*s"),
    ),
    description="Supplement Tables 3-4, engine; tau_e(throttle, omega) from data (Fig. 4); "
    "one-way clutch added.",
)

PLANETARY_GEAR = Component(
    kind="planetary_gear",
    vertices=(
        Vertex(1, "sun_angular_velocity", 2, 0.0, "rad/s"),
        Vertex(2, "torque", 2, 0.0, "N*m"),
        # FIX A6 (label only): Table 3 calls vertex 3 "Carrier" and 4 "Ring"; the balance
        # at vertex 2 gives 3.53 w_4 = w_1 + 2.53 w_3 (Willis, vertex 4 = carrier), and the
        # engine drives vertex 4. Equations unchanged.
        Vertex(3, "ring_angular_velocity", 2, 0.0, "rad/s"),
        Vertex(4, "carrier_angular_velocity", 2, 0.0, "rad/s"),
        Vertex(5, "temperature", 1, 1.33e3, "degC"),
    ),
    externals=(
        External(1, "sun_torque", "N*m"),
        External(2, "ring_torque", "N*m"),
        External(3, "carrier_torque", "N*m"),
        External(4, "coolant_temperature", "degC"),
    ),
    edges=(
        Edge(1, 1, "1s", 3, 1.0),
        Edge(2, 2, 1, 3, 1.0),
        Edge(3, 1, 5, 4, 0.01, unit="J s"),
        Edge(4, 2, 3, 3, 2.53),
        Edge(5, 4, 2, 3, 3.53),
        Edge(6, "3s", 4, 3, 1.0),
        Edge(7, 4, 5, 4, 0.01, unit="J s"),
        Edge(8, "2s", 3, 3, 1.0),
        Edge(9, 3, 5, 4, 0.01, unit="J s"),
        Edge(10, 5, "4s", 5, 100.0, unit="W/K"),
        Edge(11, 2, 5, 4, 0.0),
    ),
    description="Supplement Tables 3-4, planetary gear (ring/sun ratio 2.53).",
)

TRANSMISSION = Component(
    kind="transmission",
    vertices=(
        Vertex(1, "shaft_angular_velocity", 2, 0.0, "rad/s"),
        Vertex(2, "motor_side_torque", 2, 0.0, "N*m"),
        Vertex(3, "ring_side_torque", 2, 0.0, "N*m"),
        Vertex(4, "wheel_side_torque", 2, 0.0, "N*m"),
    ),
    externals=(
        External(1, "motor_angular_velocity", "rad/s"),
        External(2, "ring_angular_velocity", "rad/s"),
        External(3, "wheel_angular_velocity", "rad/s"),
        External(4, "heat_sink_temperature", "degC"),
    ),
    edges=(
        Edge(1, 2, 1, 3, 3.58),
        Edge(2, 1, 3, 3, 1.0),
        Edge(3, 1, 4, 3, 1.0),
        Edge(4, "1s", 2, 3, 1.0),
        Edge(5, 3, "2s", 3, 0.714),
        Edge(6, 4, "3s", 3, 2.57),
        Edge(7, 2, "4s", 4, 1.0e-4, unit="1/(J s)"),
        Edge(8, 3, "4s", 4, 1.0e-4, unit="1/(J s)"),
        Edge(9, 4, "4s", 4, 1.0e-4, unit="1/(J s)"),
    ),
    description="Supplement Tables 3-4, transmission.",
)

WHEELS = Component(
    kind="wheels_and_chassis",
    vertices=(
        # 1 kg m^2, scaled by f_1 = 187 + 0.591 theta_c6 (design scaling, Eq. 9).
        Vertex(1, "wheel_angular_velocity", 2, 1.0, "rad/s"),
        Vertex(2, "distance_traveled", 2, 1.0, "m"),
    ),
    externals=(
        External(1, "drive_torque", "N*m"),
        External(2, "aero_heat_sink_temperature", "degC"),
        External(3, "rolling_heat_sink_temperature", "degC"),
        External(4, "grade_sink", ""),
        External(5, "brake_heat_sink_temperature", "degC"),
        External(6, "distance_source", ""),
        External(7, "driveline_loss_sink", ""),
    ),
    edges=(
        # FIX A9: Table 4 prints "1 kg-m^2" for a type-3 power coupling; alpha = 1.
        Edge(1, "1s", 1, 3, 1.0),
        Edge(2, 1, "2s", 6, nl.aero_drag_alpha()),  # f_w1 omega^3
        Edge(3, 1, "3s", 1, nl.rolling_resistance_alpha()),  # f_w2 omega, scaled by f_2
        Edge(4, 1, "4s", 1, nl.road_grade_alpha()),  # f_w3 omega, scaled by f_2 (0 if flat)
        Edge(5, 1, "5s", 7, nl.brake_alpha(), input="brake"),  # f_w4 u omega
        # FIX F1 (A1): Table 4 prints head "3" (no such vertex); f_w5 = 0.32 x_1 feeds the
        # distance vertex 2, so x_2 dx_2/dt = 0.32 x_1 x_2, i.e. dx_2/dt = r omega.
        Edge(6, "6s", 2, 2, nl.distance_alpha()),
        Edge(7, 1, "7s", 4, 0.3468, unit="J s"),
    ),
    description="Supplement Tables 3-4 and Eqs. (1)-(6), wheels and chassis (flat road).",
)
