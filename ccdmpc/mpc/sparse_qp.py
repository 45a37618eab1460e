"""The sparse Eq. (11) transcription of the MPC (forward and backward Euler), solved by cvxpy.

Declared once per *structure* (model size and pattern, ``dt``, horizon, the prediction
model's algebraic set) from the controller's :class:`ccdmpc.mpc.formulation.Formulation`:
one DPP-parameterized cvxpy problem; every call only writes parameter values and re-solves
(:mod:`ccdmpc.mpc.cvxpy_path`).

Prediction (Eq. 11, rows scaled for conditioning)::

    E * (x_{j+1} - x_j) = Ahat x_j + Bhat u_j + Dhat_j,   j = 1..N_p

with ``E_i = 1`` on rows that are dynamic in the prediction model (``Ahat = dt C^-1 A``,
``Dhat_j = dt C^-1 (V x_s,j + W)``) and ``E_i = 0`` on algebraic rows (``0 = A x_j + B u_j +
V x_s,j + W``, each row divided by its largest coefficient). ``V_p x_s + W_p`` enters as one
offset parameter per stage, because a product of two parameters is not DPP.
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ccdmpc.linearization.linearize import JacobianPattern, LinearModel
from ccdmpc.model.graph_model import GraphModel
from ccdmpc.mpc.cvxpy_path import solve_with_retry, solver_attempts
from ccdmpc.mpc.formulation import Formulation
from ccdmpc.mpc.plan import SUCCESS_STATUSES, MPCPlan, failed_plan
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.mpc.spec import ControlSpec


class CentralizedMPC:
    """Centralized MPC for one model structure, Eq. (11) in sparse form.

    Parameters
    ----------
    model : GraphModel
        Supplies sizes, the Jacobian pattern and input bounds.
    spec : ControlSpec
        Tracked state, soft bounds and input ties.
    settings : MPCSettings
        Its discretization is ``"forward_euler"`` or ``"backward_euler"``.
    prediction_algebraic : ndarray of bool
        States that are algebraic in the prediction model (plant algebraic plus reduced).

    Attributes
    ----------
    formulation : Formulation
        Every term's numbers.
    problem : cvxpy.Problem
        The declared problem; ``X``, ``U`` its state and input variables.
    """

    def __init__(self, model: GraphModel, spec: ControlSpec, settings: MPCSettings,
                 prediction_algebraic: np.ndarray) -> None:
        if settings.discretization == "exact_hold":
            raise ValueError("discretization 'exact_hold' is the condensed ExactHoldMPC "
                             "(ccdmpc.mpc.backends.make_controller); CentralizedMPC is the "
                             "sparse Eq. (11) form (forward or backward Euler)")
        self.model, self.spec, self.settings = model, spec, settings
        self.formulation = Formulation.of(model, spec, settings, prediction_algebraic)
        self.prediction_algebraic = self.formulation.prediction_algebraic
        self.pattern = JacobianPattern.of(model)
        self.implicit = settings.discretization == "backward_euler"
        self.compile_count = 0
        self.retries = 0
        self._build(model.n_states, model.n_inputs, settings.horizon)

    # -- declaration (once) ------------------------------------------------------------
    def _build(self, n: int, m: int, N: int) -> None:
        X = cp.Variable((n, N + 1), name="x")
        U = cp.Variable((m, N), name="u")
        self.X, self.U = X, U
        self._declare_parameters(n, m, N)
        cons = self._prediction_constraints(X, U, n, m, N)
        objective = self._cost(X, U, cons, m, N)
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("MPC problem is not DPP")
        self.compile_count = 1

    def _declare_parameters(self, n: int, m: int, N: int) -> None:
        """The parameters every call writes (the input map ``B_hat`` follows with the
        prediction, where the model has one)."""
        pat, nf = self.pattern, self.formulation.free_inputs.size
        self.p_A = cp.Parameter((n, n), sparsity=(pat.rows_a, pat.cols_a), name="A_hat")
        self.p_D = cp.Parameter((n, N), name="D_hat")
        self.p_x0 = cp.Parameter(n if self.implicit else self.formulation.dyn.size,
                                 name="x_initial")
        self.p_ref = cp.Parameter(N + 1, name="reference")
        self.p_weight = cp.Parameter(nonneg=True, name="tracking_weight")
        self.p_ulast = cp.Parameter(m, name="u_last")
        self.p_ulo = cp.Parameter((nf, N), name="u_lower")
        self.p_uhi = cp.Parameter((nf, N), name="u_upper")

    def _prediction_constraints(self, X, U, n: int, m: int, N: int) -> list:
        """Eq. (11)'s prediction, the initial state, the input band and the ties."""
        pat, f = self.pattern, self.formulation
        E = np.zeros((n, 1))
        E[f.dyn] = 1.0
        # forward Euler: rhs at x_j (algebraic x_j consistent with u_j); backward Euler:
        # rhs at x_{j+1} (algebraic x_{j+1} consistent with u_j, x_0 the measured state)
        rhs = self.p_A @ (X[:, 1:] if self.implicit else X[:, :N]) + self.p_D
        if pat.rows_b.size:
            self.p_B = cp.Parameter((n, m), sparsity=(pat.rows_b, pat.cols_b), name="B_hat")
            rhs = rhs + self.p_B @ U
        else:
            self.p_B = None
        cons = [cp.multiply(E, X[:, 1:] - X[:, :N]) == rhs]
        if self.implicit:
            cons.append(X[:, 0] == self.p_x0)
        else:
            cons.append(X[f.dyn, 0] == self.p_x0)
            if f.alg.size:
                cons.append(X[f.alg, N] == X[f.alg, N - 1])
        if f.free_inputs.size:
            cons += [U[f.free_inputs, :] >= self.p_ulo, U[f.free_inputs, :] <= self.p_uhi]
        for k in range(f.tie_inputs.size):
            cons.append(U[f.tie_inputs[k], :] == float(f.tie_offset[k])
                        + float(f.tie_slope[k]) * X[f.tie_states[k], :N])
        return cons

    def _cost(self, X, U, cons: list, m: int, N: int):
        """Eq. (12)'s cost and the added terms (appends their defining constraints)."""
        f = self.formulation
        # tracking-error variables keep the weighted term parameter-free (DPP) and avoid
        # expanding weight * (x - r)^2 into a large constant that costs objective precision
        error = cp.Variable(N + 1, name="tracking_error")
        cons.append(error == X[f.track, :] - self.p_ref)
        objective = self.p_weight * cp.sum_squares(error)
        if f.regulated.size:
            ref = f.regulated_reference[:, None]
            w = np.sqrt(f.regulated_weight[:, None])
            reg_error = cp.Variable((f.regulated.size, N + 1), name="regulation_error")
            cons.append(reg_error == X[f.regulated, :] - ref)
            objective = objective + cp.sum_squares(cp.multiply(w, reg_error))
        if f.bound_states.size:
            S = cp.Variable((f.bound_states.size, N), nonneg=True, name="slack")
            lo, hi = f.bound_lower[:, None], f.bound_upper[:, None]
            xb = X[f.bound_states, 1:]
            cons += [xb >= lo - S, xb <= hi + S]
            w = np.sqrt(f.bound_weight[:, None])
            objective = objective + cp.sum_squares(cp.multiply(w, S))
            self.S = S
        objective = objective + self._input_terms(U, m, N)
        self.p_gx = self.p_gu = None
        if f.priced:
            # ECMS-style energy term, linear in the predicted states and inputs
            self.p_gx = cp.Parameter(self.model.n_states, name="energy_price_states")
            self.p_gu = cp.Parameter(m, name="energy_price_inputs")
            stages = X[:, 1:] if self.implicit else X[:, :N]
            objective = objective + self.p_gx @ cp.sum(stages, axis=1) \
                + self.p_gu @ cp.sum(U, axis=1)
        return objective

    def _input_terms(self, U, m: int, N: int):
        """Input-change and input-effort penalties (range-normalized)."""
        f = self.formulation
        terms = 0
        if f.change_weight > 0 and m:
            scale = (1.0 / f.input_range)[:, None]
            previous = cp.hstack([cp.reshape(self.p_ulast, (m, 1), order="F"), U[:, : N - 1]])
            terms = terms + f.change_weight * cp.sum_squares(cp.multiply(scale, U - previous))
        if f.effort_weight > 0 and np.any(f.effort > 0):
            k = np.flatnonzero(f.effort > 0)
            lower = f.input_lower[k][:, None]
            scale = (np.sqrt(f.effort[k]) / f.input_range[k])[:, None]
            terms = terms + f.effort_weight * cp.sum_squares(
                cp.multiply(scale, U[k, :] - lower))
        return terms

    @property
    def hold_stage_offset(self) -> int:
        """Plan stage whose algebraic states hold over step ``j`` is ``j + offset``."""
        return 1 if self.implicit else 0

    # -- per call ----------------------------------------------------------------------
    def solver_attempts(self) -> list[dict]:
        """The option sets of a call's attempts, each complete
        (:func:`ccdmpc.mpc.cvxpy_path.solver_attempts`)."""
        return solver_attempts(self.settings.solver)

    def row_scaling(self, lin: LinearModel) -> np.ndarray:
        """Per-row factors: ``dt / C_i`` on dynamic rows, ``1 / max|coef|`` on algebraic."""
        dt, f = self.settings.dt_s, self.formulation
        r = np.zeros(self.model.n_states)
        r[f.dyn] = dt / lin.C[f.dyn]
        absmax = np.zeros(self.model.n_states)
        np.maximum.at(absmax, self.pattern.rows_a, np.abs(lin.a_values))
        if lin.b_values.size:
            np.maximum.at(absmax, self.pattern.rows_b, np.abs(lin.b_values))
        r[f.alg] = 1.0 / np.maximum(absmax[f.alg], 1e-300)
        return r

    def _set_prediction_parameters(self, lin: LinearModel, x_now: np.ndarray,
                                   sinks: np.ndarray) -> None:
        """The row-scaled linearization of Eq. (11) and the measured initial state."""
        r = self.row_scaling(lin)
        pat = self.pattern
        n, m = self.model.n_states, self.model.n_inputs
        self.p_A.value_sparse = sp.coo_array((r[pat.rows_a] * lin.a_values,
                                              (pat.rows_a, pat.cols_a)), shape=(n, n))
        if self.p_B is not None:
            self.p_B.value_sparse = sp.coo_array((r[pat.rows_b] * lin.b_values,
                                                  (pat.rows_b, pat.cols_b)), shape=(n, m))
        offsets = (lin.V @ np.asarray(sinks, float).T) + lin.W[:, None]
        self.p_D.value = r[:, None] * offsets
        self.p_x0.value = np.asarray(x_now, float) if self.implicit else \
            np.asarray(x_now, float)[self.formulation.dyn]

    def _set_cost_parameters(self, lin: LinearModel, x_now: np.ndarray, reference,
                             u_last) -> None:
        """Reference, phi_3, last input, the input bounds of Eq. (11) and the prices."""
        f, N = self.formulation, self.settings.horizon
        self.p_ref.value = np.asarray(reference, float)
        self.p_weight.value = float(f.tracking_weight)
        u_last = np.asarray(u_last, float)
        self.p_ulast.value = u_last
        lo, hi = f.input_bounds(u_last)
        self.p_ulo.value = np.tile(lo[f.free_inputs][:, None], (1, N))
        self.p_uhi.value = np.tile(hi[f.free_inputs][:, None], (1, N))
        if self.p_gx is not None:
            g_x, g_u, _ = self.model.edge_flow_gradient(lin.x, lin.u, lin.xs,
                                                        f.prices_now(x_now))
            self.p_gx.value = f.price_factor * g_x
            self.p_gu.value = f.price_factor * g_u

    def solve(self, lin: LinearModel, x_now: np.ndarray, u_last: np.ndarray,
              reference: np.ndarray, sinks: np.ndarray) -> MPCPlan:
        """Solve one MPC call (phi_3 is the settings' ``tracking_weight``).

        Parameters
        ----------
        lin : LinearModel
            Linearization at the current state and last input.
        x_now : ndarray
            Measured full state (its dynamic part initializes the prediction).
        u_last : ndarray
            ``u_{k|k}``, the input applied last.
        reference : ndarray, shape (horizon + 1,)
            Tracked-state reference at the predicted times.
        sinks : ndarray, shape (horizon, n_s)
            External states at the stage times.
        """
        t0 = time.perf_counter()
        self._set_prediction_parameters(lin, x_now, sinks)
        self._set_cost_parameters(lin, x_now, reference, u_last)
        setup = time.perf_counter() - t0
        status, attempt = solve_with_retry(self.problem, self.settings.solver,
                                           self.solver_attempts())
        if attempt > 0:
            self.retries += 1
        stats = self.problem.solver_stats
        solve_s = float(stats.solve_time) if stats is not None and stats.solve_time else 0.0
        N, n, m = self.settings.horizon, self.model.n_states, self.model.n_inputs
        if not (status in SUCCESS_STATUSES and self.U.value is not None):
            return failed_plan(status, N, n, m, solve_s, setup)
        return MPCPlan(True, str(status), np.array(self.U.value.T), np.array(self.X.value.T),
                       float(self.problem.value), solve_s, setup)
