"""What a problem tells its controller and objectives: tracked states, bounds, input ties.

This is problem data (it lives with the system in ``problems/``); the MPC and the
objectives read it, so adding a component never means touching the MPC.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ccdmpc.model.energy import EnergyAccounting
from ccdmpc.model.graph_model import GraphModel


@dataclass(frozen=True)
class TrackedState:
    """A state that follows a reference derived from the drive cycle.

    Attributes
    ----------
    state : str
        State label, e.g. ``"wheels.wheel_angular_velocity"``.
    reference_per_cycle_unit : float
        Reference = cycle speed (m/s) times this (e.g. ``1 / 0.32`` rad/s per m/s).
    objective_weight : float
        Internal weight in ``Lambda_x`` of J_st (Eq. 5).
    """

    state: str
    reference_per_cycle_unit: float
    objective_weight: float


@dataclass(frozen=True)
class RegulatedState:
    """A state the MPC holds near a constant reference (an extra entry of Lambda_x,c).

    Not part of J_st: it shapes the controller only (e.g. a battery-current term that keeps
    the short-horizon MPC from wasting charge, which its speed-only cost cannot see).
    """

    state: str
    reference: float
    weight: float


@dataclass(frozen=True)
class StateBound:
    """A soft state constraint ``lower <= x <= upper`` with internal weight (Eqs. 6, 11)."""

    state: str
    lower: float
    upper: float
    weight: float
    name: str = ""


@dataclass(frozen=True)
class PriceFeedback:
    """Multiplies the energy price of ``edges`` by ``max(0, 1 + gain (reference - x))`` with
    ``x`` the measured ``state`` at each call (e.g. an adaptive-ECMS equivalence factor that
    rises as SOC falls: charge sustaining)."""

    state: str
    reference: float
    gain: float
    edges: tuple[str, ...]

    def factor(self, value: float) -> float:
        """The price multiplier at a measured ``value`` of :attr:`state`."""
        return max(0.0, 1.0 + self.gain * (self.reference - value))


@dataclass(frozen=True)
class PhysicalRange:
    """Values outside ``[lower, upper]`` are physically impossible (e.g. SOC outside [0, 1]):
    a run whose state leaves this range ends as failed and is never scored."""

    state: str
    lower: float
    upper: float
    name: str = ""


@dataclass(frozen=True)
class InputTie:
    """``Z1 u = Z2 x``: an input equals ``offset + slope * state`` (mass flow vs speed)."""

    input: str
    state: str
    offset: float
    slope: float


@dataclass(frozen=True)
class ControlSpec:
    """Everything controller- and objective-facing that a problem declares.

    Attributes
    ----------
    tracked : TrackedState
    bounds : tuple of StateBound
    regulated : tuple of RegulatedState
    ties : tuple of InputTie
    energy_edges : tuple of str
        Edge labels whose power enters J_en (Eq. 7), each with internal weight 1.
    size_weights : dict
        ``w_c`` of J_size (Eq. 8) per design-variable name (missing ones weigh 0).
    initial_inputs : dict
        Input values applied before the first MPC call (missing ones: nominal).
    input_effort : dict
        Relative effort weight per input name (e.g. brake and throttle, which only burn
        energy); the MPC penalizes ``w * ((u - u_min) / range)^2`` scaled by
        ``MPCSettings.input_effort_weight``. Inputs not named carry no effort cost.
    energy_prices : dict
        Edge label -> price per joule of its flow in the MPC's cost (an ECMS-style
        energy term: ``sum_j dt sum_e price_e y_e``, linearized at each call). Scaled by
        ``MPCSettings.energy_price_scale``; empty (or scale 0) is the paper's Eq. (12).
    prediction_dynamic : tuple of str
        States a model reduction of the prediction must keep dynamic (e.g. the slow
        engine-generator oscillation, whose states look fast at rest).
    energy : EnergyAccounting or None
        What the run's energy audit and prediction check name (None: every vertex
        audited, boundary flows unclassified, no prediction check).
    physical_ranges : tuple of PhysicalRange
        States that must stay physically possible; leaving a range fails the run.
    """

    tracked: TrackedState
    bounds: tuple[StateBound, ...] = ()
    regulated: tuple[RegulatedState, ...] = ()
    ties: tuple[InputTie, ...] = ()
    energy_edges: tuple[str, ...] = ()
    size_weights: dict[str, float] = field(default_factory=dict)
    initial_inputs: dict[str, float] = field(default_factory=dict)
    input_effort: dict[str, float] = field(default_factory=dict)
    energy_prices: dict[str, float] = field(default_factory=dict)
    prediction_dynamic: tuple[str, ...] = ()
    price_feedback: tuple[PriceFeedback, ...] = ()
    energy: EnergyAccounting | None = None
    physical_ranges: tuple[PhysicalRange, ...] = ()

    def validate(self, model: GraphModel) -> None:
        """Raise ``ValueError`` naming the first label the model does not have."""
        states = set(model.state_names)
        inputs = set(model.input_names)
        for label in [self.tracked.state] + [b.state for b in self.bounds] + \
                [t.state for t in self.ties] + [r.state for r in self.regulated] + \
                [p.state for p in self.physical_ranges] + \
                [f.state for f in self.price_feedback] + list(self.prediction_dynamic):
            if label not in states:
                raise ValueError(f"control spec names unknown state {label!r}")
        for label in [t.input for t in self.ties] + list(self.initial_inputs) + \
                list(self.input_effort):
            if label not in inputs:
                raise ValueError(f"control spec names unknown input {label!r}")
        for label in (*self.energy_edges, *self.energy_prices,
                      *(e for f in self.price_feedback for e in f.edges)):
            if label not in model.edge_names:
                raise ValueError(f"control spec names unknown or dropped edge {label!r}")
        if self.energy is not None:
            self.energy.validate(model)
        for name in self.size_weights:
            if name not in model.design_names:
                raise ValueError(f"control spec weighs unknown design variable {name!r}")
