"""Numerics the reductions share: the algebraic states' elimination and the ranking of a
mode's states by participation."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla


def eliminated_block(A: np.ndarray, dyn: np.ndarray, alg: np.ndarray) -> np.ndarray:
    """``A_dd - A_da A_aa^-1 A_ad`` (dense ``A``; ``dyn``, ``alg`` the index sets): the
    dynamic block with the algebraic rows solved for their states."""
    a_dd = A[np.ix_(dyn, dyn)]
    if alg.size:
        a_dd = a_dd - A[np.ix_(dyn, alg)] @ sla.solve(A[np.ix_(alg, alg)], A[np.ix_(alg, dyn)])
    return a_dd


def by_participation(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """One mode's participation factors ``|l_k r_k|`` (its left and right eigenvectors) and
    the states' positions by falling participation."""
    participation = np.abs(left * right)
    return participation, [int(k) for k in np.argsort(participation)[::-1]]
