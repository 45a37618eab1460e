"""The streaming sums a closed loop accumulates for the objectives (and its validation
figures): tracking error and bound violations at the objective samples, the energy
integral."""

from __future__ import annotations

import numpy as np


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

    @property
    def mean_abs_error(self) -> float:
        """Mean absolute tracking error over the samples (in the tracked state's unit)."""
        return self.abs_error_sum / self.n_samples if self.n_samples else float("nan")
