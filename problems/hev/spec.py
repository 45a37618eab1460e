"""The HEV's :class:`ccdmpc.mpc.ControlSpec`, built from :mod:`problems.hev.control`."""

from __future__ import annotations

from ccdmpc.model.energy import EnergyAccounting
from ccdmpc.mpc.spec import (
    ControlSpec,
    InputTie,
    PhysicalRange,
    PriceFeedback,
    RegulatedState,
    StateBound,
    TrackedState,
)

from . import control

#: Bounded states shown in the validation figure (paper Fig. 4: SOC, battery and planetary
#: gear temperatures).
FIGURE_STATES = ("battery.state_of_charge", "battery.surface_temperature",
                 "planetary_gear.temperature")

#: MPC weight on (battery current / A)^2, reference 0 (an entry of Lambda_x,c that the paper
#: leaves open). The paper's MPC cost sees only speed and soft bounds;
#: over a 4-step horizon it cannot see the charge it wastes (motoring the engine through the
#: generator, braking against the motor), and SOC then runs far below its bound. 100 A costs
#: as much as a 1 rad/s speed error at phi_3 = 100. Chosen on 200 s UDDS runs: 1e-3 let SOC
#: fall to 0.35, 1e-2 held it at 0.40 with a similar tracking error (see ASSUMPTIONS.md).
BATTERY_CURRENT_WEIGHT = 1e-2
#: MPC weight on (generator current / A)^2, reference 0. Without it nothing in the cost pins
#: the engine-generator pair while the engine makes no net power: the unfuelled engine is a
#: free flywheel whose speed the cost is indifferent to, so the MPC moved it by hundreds of
#: rad/s through the rectifier duty (about 19 A per 0.001 of duty) on differences of
#: rounding. Over 400 s of UDDS (second design), rerunning the plant at rtol 1e-6 instead of
#: 1e-5 then moved J_en by 8-11 %; with this term, 1e-2 (a 100 A current costing like a
#: 1 rad/s speed error at phi_3 = 100), by less than 0.01 % (ASSUMPTIONS.md section 13).
GENERATOR_CURRENT_WEIGHT = 1e-2
#: MPC reference and weight for SOC (charge sustaining; another open entry of Lambda_x,c).
#: Off by default: 1e5 (an SOC error of 0.1 costing like a 3 rad/s speed error) held SOC
#: slightly better over 400 s but made the full UDDS worse (1.84 vs 1.46 mph mean error,
#: SOC still below 0 at the end); the short horizon cannot sustain charge this way.
SOC_REFERENCE = 0.5
SOC_WEIGHT = 0.0

_NAMES = {
    "battery.surface_temperature": "battery surface temperature",
    "motor.temperature": "motor temperature",
    "generator.temperature": "generator temperature",
    "planetary_gear.temperature": "planetary gear temperature",
    "battery.state_of_charge": "SOC",
}


def control_spec() -> ControlSpec:
    """Tracked wheel speed, the Sec. V.A soft bounds, mass-flow ties, J_en edges, w_c."""
    bounds = tuple(
        StateBound(label, lo, hi, weight, _NAMES.get(label, label.replace(".", " ")))
        for label, (lo, hi, weight) in control.STATE_CONSTRAINTS.items()
    )
    ties = tuple(InputTie(name, state, offset, slope)
                 for name, (state, offset, slope) in control.MASS_FLOW_TIES.items())
    return ControlSpec(
        tracked=TrackedState(control.SPEED_STATE, 1.0 / control.WHEEL_RADIUS_M,
                             control.SPEED_TRACKING_WEIGHT),
        bounds=bounds,
        regulated=tuple(r for r in (
            RegulatedState("battery.current", 0.0, BATTERY_CURRENT_WEIGHT),
            RegulatedState("generator.current", 0.0, GENERATOR_CURRENT_WEIGHT),
            RegulatedState("battery.state_of_charge", SOC_REFERENCE, SOC_WEIGHT)) if r.weight > 0),
        ties=ties,
        energy_edges=tuple(f"{inst}.e{num}" for inst, num in control.ENERGY_EDGES),
        size_weights=dict(control.SIZE_WEIGHTS),
        initial_inputs={name: offset for name, (_, offset, _) in control.MASS_FLOW_TIES.items()},
        # brake and throttle only spend energy: a small effort cost stops the MPC from
        # braking against the motor (the paper's cost leaves that tie open)
        input_effort={"brake_command": 1.0, "engine_throttle": 1.0},
        energy_prices=energy_prices(),
        prediction_dynamic=PREDICTION_DYNAMIC,
        price_feedback=(PriceFeedback(control.SOC_STATE, SOC_REFERENCE, SOC_PRICE_GAIN,
                                      tuple(f"battery.e{n}" for _, n in
                                            [e for e in control.ENERGY_EDGES
                                             if e[0] == "battery"])),)
        if SOC_PRICE_GAIN > 0 else (),
        energy=energy_accounting(),
        physical_ranges=tuple(PhysicalRange(state, lo, hi, name)
                              for state, (lo, hi, name) in control.PHYSICAL_RANGES.items()),
    )


#: MPC price of the energy J_en measures (Sec. V.A: battery edges 4-6 and 8, engine edge 1),
#: per joule: ENERGY_PRICE for engine shaft energy, EQUIVALENCE_FACTOR times it for the
#: battery's (an ECMS equivalence factor: a joule taken from the battery must later be
#: replaced through the engine, generator and charging losses). At 2.0 the base design's
#: SOC stays above its soft bound over UDDS (at 1.5 it reaches 0.290), but the sampled
#: designs' closed loops turn rough (ASSUMPTIONS.md section 14), so the factor is 1.5.
ENERGY_PRICE = 1e-2
EQUIVALENCE_FACTOR = 1.5
#: Adaptive equivalence (charge sustaining): battery prices times max(0, 1 + gain (0.5 -
#: SOC)), so 2x at SOC 0.3 and 0 at SOC 0.7. A gain of 10 kept the base design's SOC above
#: its bound too, but tolerance reruns of the sampled designs then moved J_st by a 90th
#: percentile of 4.75 % instead of 2.43 % (ASSUMPTIONS.md section 14), so the gain is 5.
SOC_PRICE_GAIN = 5.0


#: The engine-generator oscillation (period about 2.35 s, damping about 0.1 when the
#: rectifier conducts) must stay in the prediction model; at rest, with the rectifier's
#: gates off, its states look fast and a time-scale reduction would drop them.
PREDICTION_DYNAMIC = ("engine.angular_velocity", "generator.angular_velocity",
                      "generator.current")


#: Friction-brake energy priced like engine energy, times this: a joule braked is a joule
#: regenerative braking (or less traction) could have saved.
BRAKE_PRICE_FACTOR = 2.0


def energy_prices() -> dict[str, float]:
    """Edge label -> MPC price per joule (see ENERGY_PRICE, EQUIVALENCE_FACTOR,
    BRAKE_PRICE_FACTOR)."""
    prices = {}
    for inst, num in control.ENERGY_EDGES:
        factor = EQUIVALENCE_FACTOR if inst == "battery" else 1.0
        prices[f"{inst}.e{num}"] = ENERGY_PRICE * factor
    if BRAKE_PRICE_FACTOR > 0:
        for label in control.BRAKE_EDGES:
            prices[label] = ENERGY_PRICE * BRAKE_PRICE_FACTOR
    return prices


def energy_accounting() -> EnergyAccounting:
    """What the energy audit and the prediction check name (problems/hev/control.py)."""
    return accounting_of(control, control.GENERATOR_EDGES)


def accounting_of(names, generator_edges: tuple[str, ...]) -> EnergyAccounting:
    """The :class:`EnergyAccounting` of a vehicle whose control module ``names`` declares
    the HEV's constants (NON_ENERGY_STATES, ENERGY_SOURCES, ENERGY_LOSSES, INTERNAL_LOSSES,
    BRAKE_EDGES, DRIVELINE_EDGES, SPEED_STATE, BATTERY_CURRENT_STATE, SOC_STATE)."""
    return EnergyAccounting(
        non_energy_states=names.NON_ENERGY_STATES, sources=names.ENERGY_SOURCES,
        losses=names.ENERGY_LOSSES, internal_losses=names.INTERNAL_LOSSES,
        brake_edges=names.BRAKE_EDGES, driveline_edges=names.DRIVELINE_EDGES,
        wheel_state=names.SPEED_STATE, generator_edges=generator_edges,
        battery_current_state=names.BATTERY_CURRENT_STATE, charge_state=names.SOC_STATE)
