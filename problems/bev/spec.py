"""The BEV's :class:`ccdmpc.mpc.ControlSpec`, built from :mod:`.control`.

Every term beyond the paper's Eq. (12) (speed tracking and soft bounds) is listed with its
reason; where the HEV's value (``ccdmpc_problems.hev.spec``) is kept, the comment says so.
The measurements that chose the values: ``problems/bev/ASSUMPTIONS.md`` section 6.
"""

from __future__ import annotations

from ccdmpc.model.energy import EnergyAccounting
from ccdmpc.mpc.spec import (
    ControlSpec,
    InputTie,
    PhysicalRange,
    RegulatedState,
    StateBound,
    TrackedState,
)
from ccdmpc_problems.hev import spec as hev_spec

from . import control

#: MPC weight on (battery current / A)^2, reference 0 (an entry of Lambda_x,c): the HEV's
#: 1e-2 (100 A costs as a 1 rad/s speed error at phi_3 = 100). With the battery the only
#: source it smooths the current and keeps the MPC from braking against the motor: at 0,
#: the first 60 s of UDDS braked 3x more energy and J_st was 28 % larger; 3e-2 tracked a
#: little better at phi_3 = 100 but worse at phi_3 = 10 (ASSUMPTIONS.md section 6).
BATTERY_CURRENT_WEIGHT = hev_spec.BATTERY_CURRENT_WEIGHT

#: Relative effort weight of the friction brake, ((u - u_min) / range)^2 times
#: MPCSettings.input_effort_weight: the HEV's 1.0. The brake only spends energy; this
#: tie-breaker keeps a cost on it whatever the prices (over the first 120 s of UDDS the
#: brake price settles the tie alone: J_st moves in the 6th digit without it).
BRAKE_EFFORT = 1.0

#: MPC price per joule of the battery's J_en edges (e4-e6 losses, e8 terminal power):
#: the HEV's engine price 1e-2 (1 kJ costs as a 0.32 rad/s speed error at phi_3 = 100).
#: No equivalence factor: no other source replaces the battery's energy. Without prices the
#: first 60 s of UDDS braked 30x more energy and J_en was 31 % larger.
ENERGY_PRICE = hev_spec.ENERGY_PRICE
#: Friction-brake energy priced at this times ENERGY_PRICE (the HEV's 2): a joule braked
#: is a joule regeneration could have returned to the battery (without it: 4.5x the brake
#: energy over the first 60 s).
BRAKE_PRICE_FACTOR = hev_spec.BRAKE_PRICE_FACTOR

_NAMES = {
    "battery.surface_temperature": "battery surface temperature",
    "motor.temperature": "motor temperature",
    "battery.state_of_charge": "SOC",
}


def energy_prices() -> dict[str, float]:
    """Edge label -> MPC price per joule (ENERGY_PRICE, BRAKE_PRICE_FACTOR)."""
    prices = {f"{inst}.e{num}": ENERGY_PRICE for inst, num in control.ENERGY_EDGES}
    for label in control.BRAKE_EDGES:
        prices[label] = ENERGY_PRICE * BRAKE_PRICE_FACTOR
    return prices


def energy_accounting() -> EnergyAccounting:
    """What the energy audit and the prediction check name (:mod:`.control`)."""
    return hev_spec.accounting_of(control, generator_edges=())


def control_spec() -> ControlSpec:
    """Tracked wheel speed, soft bounds, mass-flow ties, J_en edges, w_c and the shaping."""
    bounds = tuple(
        StateBound(label, lo, hi, weight, _NAMES.get(label, label.replace(".", " ")))
        for label, (lo, hi, weight) in control.STATE_CONSTRAINTS.items())
    ties = tuple(InputTie(name, state, offset, slope)
                 for name, (state, offset, slope) in control.MASS_FLOW_TIES.items())
    return ControlSpec(
        # the cycle's speed as wheel speed, J_st weight 100 (the HEV's, Sec. V.A)
        tracked=TrackedState(control.SPEED_STATE, 1.0 / control.WHEEL_RADIUS_M,
                             control.SPEED_TRACKING_WEIGHT),
        bounds=bounds,
        regulated=tuple(r for r in (
            RegulatedState(control.BATTERY_CURRENT_STATE, 0.0, BATTERY_CURRENT_WEIGHT),)
            if r.weight > 0),
        ties=ties,
        energy_edges=tuple(f"{inst}.e{num}" for inst, num in control.ENERGY_EDGES),
        size_weights=dict(control.SIZE_WEIGHTS),
        # the HEV's: mass flows start at their ties' offsets (the machines are at rest)
        initial_inputs={name: offset for name, (_, offset, _) in control.MASS_FLOW_TIES.items()},
        input_effort={"brake_command": BRAKE_EFFORT},
        energy_prices=energy_prices(),
        energy=energy_accounting(),
        physical_ranges=tuple(PhysicalRange(state, lo, hi, name)
                              for state, (lo, hi, name) in control.PHYSICAL_RANGES.items()),
    )
