"""Reductions of the prediction model: the states made algebraic before the MPC predicts.

Setting chosen capacitances to zero turns fast states into algebraic ones.

* For forward Euler (paper Sec. III, :func:`choose_model_reduction`) the explicit map
  ``x+ = x + dt C^-1 (A x + ...)`` must be stable at the controller's step. The rule
  ``C_i / |A_ii| < dt`` is not enough (fast voltages get their speed through algebraic
  currents); the state that participates most in the worst unstable mode of the reduced
  Euler map is zeroed, one at a time.
* For the exact hold (:func:`choose_time_scale_reduction`) the modes faster than a time
  constant are made quasi-steady, by the rule the plant's reduction shares
  (:func:`ccdmpc.model.fast_modes.make_fast_modes_quasi_steady`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ccdmpc.linearization.linearize import LinearModel
from ccdmpc.model.elimination import by_participation, eliminated_block
from ccdmpc.model.fast_modes import make_fast_modes_quasi_steady


def reduced_euler_map(lin: LinearModel, algebraic: np.ndarray, dt: float):
    """``I + dt * C_d^-1 (A_dd - A_da A_aa^-1 A_ad)`` for the given algebraic set."""
    d = np.flatnonzero(~algebraic)
    a_dd = eliminated_block(lin.A.toarray(), d, np.flatnonzero(algebraic))
    return np.eye(d.size) + dt * a_dd / lin.C[d][:, None], d


def choose_model_reduction(lin: LinearModel, dt: float, plant_algebraic: np.ndarray,
                           keep_dynamic: tuple[int, ...] = (), tolerance: float = 1e-9,
                           max_zeroed: int | None = None) -> np.ndarray:
    """Boolean mask of states that are algebraic in the prediction model.

    Parameters
    ----------
    lin : LinearModel
        Linearization at a representative operating point.
    dt : float
        Controller step, s.
    plant_algebraic : ndarray of bool
        States that are algebraic already (zero capacitance in the plant).
    keep_dynamic : tuple of int
        States never to zero (e.g. the integrators the MPC must predict).
    """
    algebraic = np.array(plant_algebraic, dtype=bool)
    limit = max_zeroed if max_zeroed is not None else int((~algebraic).sum())
    for _ in range(limit):
        try:
            euler, d = reduced_euler_map(lin, algebraic, dt)
        except (sla.LinAlgError, ValueError):
            raise RuntimeError("model reduction made the algebraic block singular") from None
        values, left, right = sla.eig(euler, left=True, right=True)
        worst = int(np.argmax(np.abs(values)))
        if np.abs(values[worst]) <= 1.0 + tolerance:
            return algebraic
        _, order = by_participation(left[:, worst], right[:, worst])
        # prefer states that may be zeroed; the kept ones (tracked, bounded) only as a last
        # resort - a bounded state can be algebraic in the prediction too
        order = [k for k in order if d[k] not in keep_dynamic] + \
            [k for k in order if d[k] in keep_dynamic]
        A_full = lin.A.toarray()
        for k in order:
            trial = algebraic.copy()
            trial[d[k]] = True
            a = np.flatnonzero(trial)
            if np.linalg.cond(A_full[np.ix_(a, a)]) < 1e13:
                algebraic = trial
                break
        else:
            raise RuntimeError("model reduction found no state to zero")
    return algebraic


def reduced_continuous_matrix(lin: LinearModel, algebraic: np.ndarray) -> tuple[np.ndarray,
                                                                               np.ndarray]:
    """``C_d^-1 (A_dd - A_da A_aa^-1 A_ad)`` for the given algebraic set, and ``d``."""
    step, d = reduced_euler_map(lin, algebraic, 1.0)
    return step - np.eye(d.size), d


def choose_time_scale_reduction(lin: LinearModel, fastest_time_s: float,
                                plant_algebraic: np.ndarray,
                                keep_dynamic: tuple[int, ...] = ()) -> np.ndarray:
    """Algebraic mask of a prediction model with no mode faster than ``fastest_time_s``.

    One at a time, the state that participates most in the fastest remaining mode (of the
    algebraic-eliminated continuous linearization) is made quasi-steady
    (:func:`ccdmpc.model.fast_modes.make_fast_modes_quasi_steady`, here with states below a
    tenth of a mode's largest participation left alone and the algebraic block's condition
    number below 1e12); states in ``keep_dynamic`` never are. Slow modes, such as a lightly
    damped engine-generator oscillation, are kept: this is a time-scale separation, not a
    stability fix.
    """
    return make_fast_modes_quasi_steady(
        lambda algebraic: reduced_continuous_matrix(lin, algebraic), plant_algebraic,
        lin.A.toarray(), lambda value: abs(value) * fastest_time_s > 1.0,
        max_condition=1e12, participation_floor=0.1, skip=keep_dynamic)
