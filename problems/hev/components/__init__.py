"""Component graphs of the HEV model, transcribed from supplement Tables 1-8.

One :class:`ccdmpc.graph.Component` per component *type*; variants with other values or
reversed edges are derived with ``with_values`` / ``with_reversed_edges`` exactly as the
supplement describes them. Every number is the table's; each deviation is marked
``# FIX`` (with its audit ID, F1-F3 or A1-A14) and listed in
``problems/hev/ASSUMPTIONS.md``, which defines the IDs.

Units: states in degC (temperatures), V, A, rad/s, N*m, m, 1 (SOC) and W (VCS states);
each ``c_i`` makes ``C_i dx/dt`` a power in W and each ``alpha_j`` makes ``y_j`` a power.
Temperatures are in degC: every thermal edge is linear in temperature (types 1, 5, 7), so
the choice of the zero only shifts enthalpy by a constant (see ASSUMPTIONS.md).

The tables are split as the supplement orders them: :mod:`.electrical` (Tables 1-2),
:mod:`.mechanical` (Tables 3-4), :mod:`.thermal` (Tables 5-6) and :mod:`.connectors`
(Tables 7-8).
"""

from __future__ import annotations

from ccdmpc.graph import Component

from .connectors import (  # noqa: F401 (the package's names)
    GEARBOX,
    RADIATOR,
    THERMAL_COMBINER,
    VIRTUAL_INDUCTOR,
)
from .electrical import (  # noqa: F401 (the package's names)
    BATTERY,
    CONVERTER,
    HV_BUS,
    INVERTER,
    LV_BUS,
    RECTIFIER,
)
from .mechanical import (  # noqa: F401 (the package's names)
    ENGINE,
    FAN,
    GENERATOR,
    MOTOR,
    PLANETARY_GEAR,
    PUMP,
    TRANSMISSION,
    WHEELS,
)
from .thermal import (  # noqa: F401 (the package's names)
    AIR_CP,
    AIR_PATH,
    BATTERY_LOOP,
    CABIN,
    CABIN_AIR_PATH,
    COOLANT_CP,
    PE_LOOP,
    TRANSAXLE_LOOP,
    TRANSAXLE_SPLIT_CP,
    VCS,
    VCS_LOOP,
)

#: Every component type, by kind.
COMPONENTS: dict[str, Component] = {
    c.kind: c
    for c in (
        BATTERY, HV_BUS, LV_BUS, INVERTER, RECTIFIER, CONVERTER, MOTOR, GENERATOR, PUMP, FAN,
        ENGINE, PLANETARY_GEAR, TRANSMISSION, WHEELS, AIR_PATH, PE_LOOP, CABIN,
        CABIN_AIR_PATH, VCS, BATTERY_LOOP, VCS_LOOP, TRANSAXLE_LOOP, VIRTUAL_INDUCTOR,
        GEARBOX, RADIATOR, THERMAL_COMBINER,
    )
}
