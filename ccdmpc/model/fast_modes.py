"""Time-scale separation: the states of a linearization's too-fast modes made quasi-steady.

One rule serves the plant's reduction (:func:`ccdmpc.model.quasi_steady.choose_quasi_steady`)
and the MPC's prediction model (:func:`ccdmpc.mpc.reduction.choose_time_scale_reduction`).
While a mode of the algebraic-eliminated linearization is too fast, the state that
participates most in the fastest such mode (and may be zeroed) becomes algebraic; the
enlarged algebraic block must stay well conditioned. Each caller supplies what differs: its
reduced matrix, what "too fast" means, its condition limit, the participation below which a
mode's states are left alone, the states never to zero and an optional test of each trial.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
import scipy.linalg as sla

from ccdmpc.model.elimination import by_participation

#: ``algebraic mask -> (reduced matrix, dynamic indices)``.
Reduced = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def make_fast_modes_quasi_steady(reduced: Reduced, algebraic: np.ndarray, A: np.ndarray,
                                 too_fast: Callable[[complex], bool],
                                 max_condition: float, participation_floor: float,
                                 skip: Iterable[int] = (),
                                 accept: Callable[[np.ndarray], bool] | None = None
                                 ) -> np.ndarray:
    """The algebraic mask once no removable mode is too fast.

    Parameters
    ----------
    reduced : callable
        ``mask -> (F, d)``: the reduced continuous matrix over the dynamic states ``d`` of
        an algebraic mask.
    algebraic : ndarray of bool
        The states that are algebraic to begin with (not changed).
    A : ndarray
        The dense Jacobian whose algebraic block must stay solvable.
    too_fast : callable
        ``eigenvalue -> bool``: whether the mode is to be removed.
    max_condition : float
        A trial is refused unless the condition number of its algebraic block is below this.
    participation_floor : float
        A mode's states below this fraction of its largest participation are never zeroed
        (the mode is then left alone).
    skip : iterable of int
        States never to zero.
    accept : callable, optional
        ``F -> bool`` of a trial's reduced matrix; a refused state is skipped from then on.
    """
    algebraic = np.array(algebraic, dtype=bool)
    skipped = {int(i) for i in skip}
    F, d = reduced(algebraic)
    while d.size:
        values, left, right = sla.eig(F, left=True, right=True)
        chosen = None
        for mode in [int(i) for i in np.argsort(-np.abs(values)) if too_fast(values[i])]:
            chosen = _first_to_zero(reduced, algebraic, A, left[:, mode], right[:, mode], d,
                                    max_condition, participation_floor, skipped, accept)
            if chosen is not None:
                break
        if chosen is None:
            return algebraic
        algebraic, F, d = chosen
    return algebraic


def _first_to_zero(reduced, algebraic, A, left, right, d, max_condition,
                   participation_floor, skipped, accept):
    """``(mask, F, d)`` with the first acceptable state of one mode zeroed, or None."""
    participation, order = by_participation(left, right)
    for k in order:
        if participation[k] < participation_floor * participation.max():
            return None  # the mode's own states are all kept: leave the mode alone
        state = int(d[k])
        if state in skipped:
            continue
        trial = algebraic.copy()
        trial[state] = True
        a = np.flatnonzero(trial)
        if not np.linalg.cond(A[np.ix_(a, a)]) < max_condition:
            continue
        trial_F, trial_d = reduced(trial)
        if accept is not None and not accept(trial_F):
            skipped.add(state)
            continue
        return trial, trial_F, trial_d
    return None
