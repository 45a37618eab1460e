"""The MPC of Eqs. (11)-(12), declared once: every term's states, weights and bounds as numbers.

:class:`Formulation` is built once per controller from the model, the problem's
:class:`ccdmpc.mpc.spec.ControlSpec`, the :class:`ccdmpc.mpc.settings.MPCSettings` and the
prediction model's algebraic set. Over the stages ``j = 1 .. N_p`` the cost is

==========================  ================================================================
tracking                    ``tracking_weight |x_track - r_j|^2`` (phi_3, Eq. 12)
regulated states            ``regulated_weight_i (x_i - regulated_reference_i)^2``
soft bounds (Eq. 11)        ``bound_weight_b S_b^2``,
                            ``bound_lower_b - S_b <= x_b <= bound_upper_b + S_b``, ``S >= 0``
input change                ``change_weight |(u_j - u_{j-1}) / input_range|^2``,
                            ``u_0 = u_last``
input effort                ``effort_weight effort_k ((u_k - input_lower_k) /
                            input_range_k)^2``
energy price                ``price_factor (dF/dx x + dF/du u)``, ``F = prices_now(x_now) @
                            edge flows`` linearized at the call's point
==========================  ================================================================

subject to the prediction, the ties ``u[tie_inputs] = tie_offset + tie_slope x[tie_states]``
and the band :meth:`Formulation.input_bounds` on the free inputs. Where each term is
evaluated (at the stage's start, end or mean state) is the transcription's: the sparse
Eq. (11) form (:class:`ccdmpc.mpc.sparse_qp.CentralizedMPC`) and the condensed exact-hold
form (:class:`ccdmpc.mpc.condensed_qp.CondensedQP`) read their numbers from here, and a
solve path (:mod:`ccdmpc.mpc.cvxpy_path` or :mod:`ccdmpc.mpc.clarabel_path`) solves them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccdmpc.model.graph_model import GraphModel
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.mpc.spec import ControlSpec, PriceFeedback


@dataclass(frozen=True, eq=False)
class Formulation:
    """Every term of one controller's QP (module docstring), as numbers.

    Attributes
    ----------
    prediction_algebraic : ndarray of bool
        States algebraic in the prediction model; ``dyn`` and ``alg`` their complement and
        their indices.
    track : int
        The tracked state; ``tracking_weight`` is phi_3.
    regulated, regulated_reference, regulated_weight : ndarray
        Regulated states, their references and weights (``shaping_scale`` applied).
    bound_states, bound_lower, bound_upper, bound_weight : ndarray
        The soft state bounds.
    tie_inputs, tie_states, tie_offset, tie_slope : ndarray
        Tied inputs and their affine laws; ``free_inputs`` are the others.
    input_lower, input_upper, input_range : ndarray
        The model's input bounds and their ranges (at least 1e-12).
    band, epsilon, band_floor : str, float, float
        The band of Eq. (11) (:meth:`input_bounds`).
    change_weight : float
        The input-change penalty (scaled).
    effort, effort_weight : ndarray, float
        Relative effort weight per input and its scale (scaled).
    price : ndarray
        Energy price per edge; ``priced``: whether the energy term is in the cost;
        ``price_factor``: its scale times ``dt``.
    feedback : tuple
        ``(state index, PriceFeedback, edge indices)`` of each price feedback.
    """

    prediction_algebraic: np.ndarray
    dyn: np.ndarray
    alg: np.ndarray
    track: int
    tracking_weight: float
    regulated: np.ndarray
    regulated_reference: np.ndarray
    regulated_weight: np.ndarray
    bound_states: np.ndarray
    bound_lower: np.ndarray
    bound_upper: np.ndarray
    bound_weight: np.ndarray
    tie_inputs: np.ndarray
    tie_states: np.ndarray
    tie_offset: np.ndarray
    tie_slope: np.ndarray
    free_inputs: np.ndarray
    input_lower: np.ndarray
    input_upper: np.ndarray
    input_range: np.ndarray
    band: str
    epsilon: float
    band_floor: float
    change_weight: float
    effort: np.ndarray
    effort_weight: float
    price: np.ndarray
    priced: bool
    price_factor: float
    feedback: tuple[tuple[int, PriceFeedback, tuple[int, ...]], ...]

    @classmethod
    def of(cls, model: GraphModel, spec: ControlSpec, settings: MPCSettings,
           prediction_algebraic: np.ndarray) -> Formulation:
        """The formulation of ``spec`` and ``settings`` on ``model``'s prediction model.

        Raises
        ------
        ValueError
            If ``spec`` names what the model lacks, or ``prediction_algebraic`` has the
            wrong shape or leaves a plant-algebraic state dynamic.
        """
        spec.validate(model)
        n, m = model.n_states, model.n_inputs
        alg = np.asarray(prediction_algebraic, dtype=bool)
        if alg.shape != (n,):
            raise ValueError(f"prediction_algebraic must have shape ({n},), got {alg.shape}")
        if not np.all(alg[model.algebraic_index]):
            raise ValueError("every plant-algebraic state must stay algebraic in prediction")
        names, inputs = list(model.state_names), list(model.input_names)
        tie_inputs = np.array([inputs.index(t.input) for t in spec.ties], dtype=int)
        effort = np.zeros(m)
        for name, weight in spec.input_effort.items():
            effort[inputs.index(name)] = weight
        price = np.zeros(model.n_edges)
        for label, value in spec.energy_prices.items():
            price[model.edge_names.index(label)] = value
        return cls(
            prediction_algebraic=alg, dyn=np.flatnonzero(~alg), alg=np.flatnonzero(alg),
            track=names.index(spec.tracked.state), tracking_weight=settings.tracking_weight,
            regulated=np.array([names.index(r.state) for r in spec.regulated], dtype=int),
            regulated_reference=np.array([r.reference for r in spec.regulated], float),
            regulated_weight=np.array([r.weight * settings.shaping_scale
                                       for r in spec.regulated], float),
            bound_states=np.array([names.index(b.state) for b in spec.bounds], dtype=int),
            bound_lower=np.array([b.lower for b in spec.bounds], float),
            bound_upper=np.array([b.upper for b in spec.bounds], float),
            bound_weight=np.array([b.weight for b in spec.bounds], float),
            tie_inputs=tie_inputs,
            tie_states=np.array([names.index(t.state) for t in spec.ties], dtype=int),
            tie_offset=np.array([t.offset for t in spec.ties], float),
            tie_slope=np.array([t.slope for t in spec.ties], float),
            free_inputs=np.array([k for k in range(m) if k not in set(tie_inputs)], dtype=int),
            input_lower=model.input_lower, input_upper=model.input_upper,
            input_range=np.maximum(model.input_upper - model.input_lower, 1e-12),
            band=settings.band, epsilon=settings.epsilon, band_floor=settings.band_floor,
            change_weight=settings.change_weight, effort=effort,
            effort_weight=settings.effort_weight, price=price,
            priced=settings.energy_price_scale > 0 and bool(np.any(price != 0)),
            price_factor=settings.price_weight * settings.dt_s,
            feedback=tuple((names.index(fb.state), fb,
                            tuple(model.edge_names.index(e) for e in fb.edges))
                           for fb in spec.price_feedback))

    def prices_now(self, x_now: np.ndarray) -> np.ndarray:
        """Per-edge energy prices at this call (``ControlSpec.price_feedback`` applied)."""
        prices = self.price.copy()
        for state, fb, edges in self.feedback:
            factor = fb.factor(float(x_now[state]))
            for edge in edges:
                prices[edge] *= factor
        return prices

    def input_bounds(self, u_last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Input bounds intersected with the band around the last input (Eq. 11)."""
        lo, hi = self.input_lower, self.input_upper
        eps = self.epsilon
        if self.band == "additive":
            band_lo, band_hi = u_last - eps * self.input_range, u_last + eps * self.input_range
        elif self.band == "relative":
            width = eps * np.maximum(np.abs(u_last), self.band_floor * self.input_range)
            band_lo, band_hi = u_last - width, u_last + width
        else:
            a, b = (1 - eps) * u_last, (1 + eps) * u_last
            band_lo, band_hi = np.minimum(a, b), np.maximum(a, b)
        lower = np.clip(np.maximum(lo, band_lo), lo, hi)
        upper = np.clip(np.minimum(hi, band_hi), lo, hi)
        upper = np.maximum(upper, lower)
        return lower, upper
