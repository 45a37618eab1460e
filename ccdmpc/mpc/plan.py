"""What one MPC call returns: :class:`MPCPlan`, and the solver statuses that carry one."""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

#: Statuses (cvxpy's names) whose solution is used.
SUCCESS_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


@dataclass(frozen=True)
class MPCPlan:
    """One MPC solution.

    Attributes
    ----------
    success : bool
    status : str
        cvxpy status (or the exception's text).
    inputs : ndarray, shape (horizon, n_u)
        ``u_{k+1|k} .. u_{k+Np|k}`` (NaN when the solve failed).
    states : ndarray, shape (horizon + 1, n_x)
        Predicted ``x_{k+1|k} .. x_{k+Np+1|k}``.
    objective : float
    solve_s, setup_s : float
        Solver time reported by the solver and wall time of the parameter update.
    hold_means : ndarray or None, shape (horizon, n_x)
        The mean state over each step, where the controller predicts it.
    """

    success: bool
    status: str
    inputs: np.ndarray
    states: np.ndarray
    objective: float
    solve_s: float
    setup_s: float
    hold_means: np.ndarray | None = None


def failed_plan(status: str, horizon: int, n_states: int, n_inputs: int, solve_s: float,
                setup_s: float) -> MPCPlan:
    """A plan of a failed solve: its status, NaN inputs, states and objective."""
    return MPCPlan(False, str(status), np.full((horizon, n_inputs), np.nan),
                   np.full((horizon + 1, n_states), np.nan), float("nan"), solve_s, setup_s)
