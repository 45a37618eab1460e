"""How well each MPC plan predicted what the plant then did over its applied steps.

Per successful MPC call: the plan's change of the charge state over the steps actually
applied (``x_{a|k} - x_{0|k}``) and its mean battery current over them (the value at the
start of each step, which is what the forward-Euler prediction holds over that step),
against the plant's change over the same holds and its time-averaged current.
"""

from __future__ import annotations

import numpy as np


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    if a.size < 2 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


class PredictionCheck:
    """Collects predicted and actual charge change and battery current per MPC call.

    Parameters
    ----------
    charge_index, current_index : int or None
        State indices of the charge state (e.g. SOC) and the battery current.
    """

    def __init__(self, charge_index: int | None, current_index: int | None) -> None:
        self.charge, self.current = charge_index, current_index
        self.rows: list[tuple[float, float, float, float]] = []
        self._open: tuple[float, float] | None = None
        self._x_start: np.ndarray | None = None
        self._current_integral = 0.0
        self._duration = 0.0

    @property
    def active(self) -> bool:
        return self.charge is not None or self.current is not None

    def start_call(self, x_now: np.ndarray, planned_states: np.ndarray, applied: int,
                   offset: int = 0, hold_means: np.ndarray | None = None) -> None:
        """A plan was accepted: ``planned_states`` (N+1, n), ``applied`` steps to be held;
        step ``j``'s current is the plan's stage ``j + offset`` (1 for backward Euler), or
        its mean over the step where the plan gives ``hold_means`` (N, n)."""
        if not self.active:
            return
        soc = float(planned_states[applied, self.charge] - planned_states[0, self.charge]) \
            if self.charge is not None else float("nan")
        held = planned_states[offset:applied + offset] if hold_means is None \
            else hold_means[:applied]
        cur = float(np.mean(held[:, self.current])) \
            if self.current is not None else float("nan")
        self._open = (soc, cur)
        self._x_start = np.asarray(x_now, float).copy()
        self._current_integral, self._duration = 0.0, 0.0

    def add_hold(self, times: np.ndarray, states: np.ndarray, weights: np.ndarray) -> None:
        """One applied hold: its node ``times`` (from its start), full ``states`` and the
        nodes' quadrature ``weights``, s."""
        if self._open is not None and self.current is not None and len(times) > 1:
            current = np.asarray(states)[:, self.current]
            self._current_integral += float(np.asarray(weights) @ current)
        if self._open is not None and len(times) > 1:
            self._duration += float(times[-1] - times[0])

    def end_call(self, x_end: np.ndarray, complete: bool = True) -> None:
        """The call's applied holds are done (``complete`` False: dropped, e.g. a failure)."""
        if self._open is None:
            return
        if complete and self._duration > 0:
            soc = float(x_end[self.charge] - self._x_start[self.charge]) \
                if self.charge is not None else float("nan")
            cur = self._current_integral / self._duration
            self.rows.append((*self._open, soc, cur))
        self._open = None

    def result(self) -> dict:
        """The ``prediction_check`` record."""
        out = {"calls_checked": len(self.rows)}
        if not self.rows:
            return out
        data = np.array(self.rows)
        p_soc, p_cur, a_soc, a_cur = data.T
        if self.charge is not None:
            denominator = float(np.sum(np.abs(a_soc)))
            out["soc_delta_corr"] = _corr(p_soc, a_soc)
            out["soc_delta_bias_rel"] = (float(np.sum(p_soc - a_soc)) / denominator
                                         if denominator else float("nan"))
            out["soc_delta_predicted_sum"] = float(np.sum(p_soc))
            out["soc_delta_plant_sum"] = float(np.sum(a_soc))
        if self.current is not None:
            out["battery_current_corr"] = _corr(p_cur, a_cur)
            out["battery_current_rmse_A"] = float(np.sqrt(np.mean((p_cur - a_cur) ** 2)))
        return out
