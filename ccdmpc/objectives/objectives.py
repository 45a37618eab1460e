"""Objectives of Eqs. (4)-(8), accumulated while a closed loop runs.

* ``J_st = 1e-7 sum_j ||x_j - r_j||^2_Lambda_x`` over samples ``t_j = j dt_e``;
* ``J_sc = 1e-10 sum_j ||s_j||^2_Lambda_s`` with ``s`` the *violation* of each bound (the
  text's ``max(|x - x_min|, |x - x_max|)`` would be positive inside the bounds too; the
  paper's J_sc = 0 for designs that "do not violate" shows it means the violation);
* ``J_en = 1e-7 sum_edges integral(Lambda_p y dt)`` (trapezoid rule);
* ``J_size = 1e-1 w_c . theta_c``;
* ``J_tot = sum_i w_i J_i^m``: ``m = 1`` is what the paper's tables report, ``m = 4`` what
  its GA minimizes (compromise programming).

``dt_e`` is not stated in the paper. With the tracked wheel speed in rad/s, weight 100 and
the paper's 1.2-1.4 mph mean errors, ``J_st ~ 10`` (Table 3) needs ``dt_e ~ 0.01 s``; that is
the default. J_en's integrand is sampled more coarsely (it is smooth within each input hold,
and every hold boundary is a sample).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

ST_SCALE, SC_SCALE, EN_SCALE, SIZE_SCALE = 1e-7, 1e-10, 1e-7, 1e-1


@dataclass(frozen=True)
class ObjectiveSettings:
    """Sampling and weights of the objectives.

    Attributes
    ----------
    sample_interval_s : float
        ``dt_e`` for J_st and J_sc, s.
    energy_sample_interval_s : float
        Trapezoid step for J_en, s (a multiple of ``sample_interval_s`` is sensible).
    w_st, w_sc, w_en, w_size : float
        Outer weights of Eq. (4) (paper: 0.5 each).
    """

    sample_interval_s: float = 0.01
    energy_sample_interval_s: float = 0.1
    w_st: float = 0.5
    w_sc: float = 0.5
    w_en: float = 0.5
    w_size: float = 0.5

    def __post_init__(self) -> None:
        for name in ("sample_interval_s", "energy_sample_interval_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        for name in ("w_st", "w_sc", "w_en", "w_size"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0")


def size_objective(design: Mapping[str, float], size_weights: Mapping[str, float]) -> float:
    """``J_size = 0.1 * sum_c w_c theta_c`` (Eq. 8)."""
    return SIZE_SCALE * float(sum(w * design[name] for name, w in size_weights.items()))


def total_objective(values: Mapping[str, float], settings: ObjectiveSettings,
                    exponent: int) -> float:
    """``J_tot = w_st J_st^m + w_sc J_sc^m + w_en J_en^m + w_size J_size^m`` (Eq. 4)."""
    return (settings.w_st * values["J_st"] ** exponent
            + settings.w_sc * values["J_sc"] ** exponent
            + settings.w_en * values["J_en"] ** exponent
            + settings.w_size * values["J_size"] ** exponent)


class ObjectiveAccumulator:
    """Streaming sums of the objective terms and the validation metrics.

    Parameters
    ----------
    tracking_weight : float
        ``Lambda_x`` entry of the tracked state.
    bound_lower, bound_upper, bound_weights : ndarray
        Soft bounds and their ``Lambda_s`` entries.
    """

    def __init__(self, tracking_weight: float, bound_lower, bound_upper, bound_weights) -> None:
        self.tracking_weight = float(tracking_weight)
        self.lower = np.asarray(bound_lower, float)
        self.upper = np.asarray(bound_upper, float)
        self.weights = np.asarray(bound_weights, float)
        self.tracking_sum = 0.0
        self.slack_sum = 0.0
        self.abs_error_sum = 0.0
        self.n_samples = 0
        self.max_violation = np.zeros(self.lower.size)
        self.energy_J = 0.0
        self._last_energy: tuple[float, float] | None = None

    def add_samples(self, tracking_error, bounded_states) -> None:
        """Add samples: ``tracking_error`` (n,), ``bounded_states`` (n, n_bounds)."""
        e = np.asarray(tracking_error, float)
        if e.size == 0:
            return
        xb = np.asarray(bounded_states, float).reshape(e.size, self.lower.size)
        self.tracking_sum += self.tracking_weight * float(np.sum(e * e))
        self.abs_error_sum += float(np.sum(np.abs(e)))
        self.n_samples += e.size
        violation = np.maximum(np.maximum(self.lower - xb, xb - self.upper), 0.0)
        self.slack_sum += float(np.sum(self.weights * violation * violation))
        if violation.size:
            self.max_violation = np.maximum(self.max_violation, violation.max(axis=0))

    def add_power(self, times, power) -> None:
        """Add samples of the weighted power sum for the trapezoid integral of J_en."""
        t = np.asarray(times, float)
        p = np.asarray(power, float)
        if t.size == 0:
            return
        if self._last_energy is not None:
            t = np.concatenate([[self._last_energy[0]], t])
            p = np.concatenate([[self._last_energy[1]], p])
        if t.size > 1:
            self.energy_J += float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))
        self._last_energy = (float(t[-1]), float(p[-1]))

    def values(self) -> dict[str, float]:
        """J_st, J_sc, J_en (J_size is a design quantity, see :func:`size_objective`)."""
        return {"J_st": ST_SCALE * self.tracking_sum, "J_sc": SC_SCALE * self.slack_sum,
                "J_en": EN_SCALE * self.energy_J}

    @property
    def mean_abs_error(self) -> float:
        """Mean absolute tracking error over the samples (in the tracked state's unit)."""
        return self.abs_error_sum / self.n_samples if self.n_samples else float("nan")
