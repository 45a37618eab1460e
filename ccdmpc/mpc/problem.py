"""The centralized MPC of Eqs. (10)-(12) as one DPP-parameterized cvxpy problem.

Declared once per *structure* (model size and pattern, ``dt``, horizon, the prediction
model's algebraic set); every call only writes parameter values and re-solves.

Prediction (Eq. 11, rows scaled for conditioning)::

    E * (x_{j+1} - x_j) = Ahat x_j + Bhat u_j + Dhat_j,   j = 1..N_p

with ``E_i = 1`` on rows that are dynamic in the prediction model (``Ahat = dt C^-1 A``,
``Dhat_j = dt C^-1 (V x_s,j + W)``) and ``E_i = 0`` on algebraic rows (``0 = A x_j + B u_j +
V x_s,j + W``, each row divided by its largest coefficient). ``V_p x_s + W_p`` enters as one
offset parameter per stage, because a product of two parameters is not DPP.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ccdmpc.linearization.linearize import JacobianPattern, LinearModel
from ccdmpc.model.graph_model import GraphModel
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.mpc.spec import ControlSpec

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
    """

    success: bool
    status: str
    inputs: np.ndarray
    states: np.ndarray
    objective: float
    solve_s: float
    setup_s: float
    hold_means: np.ndarray | None = None  # mean state over each step, (horizon, n_x)


class CentralizedMPC:
    """Centralized MPC for one model structure.

    Parameters
    ----------
    model : GraphModel
        Supplies sizes, the Jacobian pattern and input bounds.
    spec : ControlSpec
        Tracked state, soft bounds and input ties.
    settings : MPCSettings
    prediction_algebraic : ndarray of bool
        States that are algebraic in the prediction model (plant algebraic plus reduced).
    """

    def __init__(self, model: GraphModel, spec: ControlSpec, settings: MPCSettings,
                 prediction_algebraic: np.ndarray) -> None:
        spec.validate(model)
        if settings.discretization == "exact_hold" and type(self) is CentralizedMPC:
            raise ValueError("discretization 'exact_hold' is the condensed ExactHoldMPC "
                             "(ccdmpc.mpc.backends.make_controller); CentralizedMPC is the "
                             "sparse Eq. (11) form (forward or backward Euler)")
        self.model, self.spec, self.settings = model, spec, settings
        n, m, N = model.n_states, model.n_inputs, settings.horizon
        alg = np.asarray(prediction_algebraic, dtype=bool)
        if alg.shape != (n,):
            raise ValueError(f"prediction_algebraic must have shape ({n},), got {alg.shape}")
        if not np.all(alg[model.algebraic_index]):
            raise ValueError("every plant-algebraic state must stay algebraic in prediction")
        self.prediction_algebraic = alg
        self.dyn = np.flatnonzero(~alg)
        self.alg = np.flatnonzero(alg)
        self.pattern = JacobianPattern.of(model)
        names = list(model.state_names)
        inputs = list(model.input_names)
        self.track = names.index(spec.tracked.state)
        self.tie_inputs = np.array([inputs.index(t.input) for t in spec.ties], dtype=int)
        self.tie_states = np.array([names.index(t.state) for t in spec.ties], dtype=int)
        self.free_inputs = np.array([k for k in range(m) if k not in set(self.tie_inputs)],
                                    dtype=int)
        self.bound_states = np.array([names.index(b.state) for b in spec.bounds], dtype=int)
        self.input_range = np.maximum(model.input_upper - model.input_lower, 1e-12)
        self.compile_count = 0
        self.retries = 0
        self._build(n, m, N)

    # -- declaration (once) ------------------------------------------------------------
    def _build(self, n: int, m: int, N: int) -> None:
        pat, spec = self.pattern, self.spec
        X = cp.Variable((n, N + 1), name="x")
        U = cp.Variable((m, N), name="u")
        self.X, self.U = X, U
        self.p_A = cp.Parameter((n, n), sparsity=(pat.rows_a, pat.cols_a), name="A_hat")
        self.p_D = cp.Parameter((n, N), name="D_hat")
        implicit = self.settings.discretization == "backward_euler"
        self.implicit = implicit
        self.p_x0 = cp.Parameter(n if implicit else self.dyn.size, name="x_initial")
        self.p_ref = cp.Parameter(N + 1, name="reference")
        self.p_weight = cp.Parameter(nonneg=True, name="tracking_weight")
        self.p_ulast = cp.Parameter(m, name="u_last")
        self.p_ulo = cp.Parameter((self.free_inputs.size, N), name="u_lower")
        self.p_uhi = cp.Parameter((self.free_inputs.size, N), name="u_upper")
        names_index = {name: i for i, name in enumerate(self.model.state_names)}
        E = np.zeros((n, 1))
        E[self.dyn] = 1.0
        # forward Euler: rhs at x_j (algebraic x_j consistent with u_j); backward Euler:
        # rhs at x_{j+1} (algebraic x_{j+1} consistent with u_j, x_0 the measured state)
        rhs = self.p_A @ (X[:, 1:] if implicit else X[:, :N]) + self.p_D
        if pat.rows_b.size:
            self.p_B = cp.Parameter((n, m), sparsity=(pat.rows_b, pat.cols_b), name="B_hat")
            rhs = rhs + self.p_B @ U
        else:
            self.p_B = None
        cons = [cp.multiply(E, X[:, 1:] - X[:, :N]) == rhs]
        if implicit:
            cons.append(X[:, 0] == self.p_x0)
        else:
            cons.append(X[self.dyn, 0] == self.p_x0)
            if self.alg.size:
                cons.append(X[self.alg, N] == X[self.alg, N - 1])
        if self.free_inputs.size:
            cons += [U[self.free_inputs, :] >= self.p_ulo, U[self.free_inputs, :] <= self.p_uhi]
        for k, tie in enumerate(spec.ties):
            cons.append(U[self.tie_inputs[k], :] == tie.offset
                        + tie.slope * X[self.tie_states[k], :N])
        # tracking-error variables keep the weighted term parameter-free (DPP) and avoid
        # expanding weight * (x - r)^2 into a large constant that costs objective precision
        error = cp.Variable(N + 1, name="tracking_error")
        cons.append(error == X[self.track, :] - self.p_ref)
        objective = self.p_weight * cp.sum_squares(error)
        self.regulated = np.array([names_index[r.state] for r in spec.regulated], dtype=int)
        if self.regulated.size:
            ref = np.array([[r.reference] for r in spec.regulated])
            w = np.sqrt(np.array([[r.weight * self.settings.shaping_scale]
                                 for r in spec.regulated]))
            reg_error = cp.Variable((self.regulated.size, N + 1), name="regulation_error")
            cons.append(reg_error == X[self.regulated, :] - ref)
            objective = objective + cp.sum_squares(cp.multiply(w, reg_error))
        if spec.bounds:
            S = cp.Variable((len(spec.bounds), N), nonneg=True, name="slack")
            lo = np.array([[b.lower] for b in spec.bounds])
            hi = np.array([[b.upper] for b in spec.bounds])
            xb = X[self.bound_states, 1:]
            cons += [xb >= lo - S, xb <= hi + S]
            w = np.sqrt(np.array([[b.weight] for b in spec.bounds]))
            objective = objective + cp.sum_squares(cp.multiply(w, S))
            self.S = S
        objective = objective + self._input_terms(U, m, N)
        self.price = np.zeros(self.model.n_edges)
        for label, price in spec.energy_prices.items():
            self.price[self.model.edge_names.index(label)] = price
        self.p_gx = self.p_gu = None
        if self.settings.energy_price_scale > 0 and np.any(self.price != 0):
            # ECMS-style energy term, linear in the predicted states and inputs
            self.p_gx = cp.Parameter(n, name="energy_price_states")
            self.p_gu = cp.Parameter(m, name="energy_price_inputs")
            stages = X[:, 1:] if self.implicit else X[:, :N]
            objective = objective + self.p_gx @ cp.sum(stages, axis=1) \
                + self.p_gu @ cp.sum(U, axis=1)
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("MPC problem is not DPP")
        self.compile_count = 1

    def prices_now(self, x_now: np.ndarray) -> np.ndarray:
        """Per-edge energy prices at this call (``ControlSpec.price_feedback`` applied)."""
        prices = self.price.copy()
        names = self.model.state_names
        for fb in self.spec.price_feedback:
            factor = fb.factor(float(x_now[names.index(fb.state)]))
            for label in fb.edges:
                prices[self.model.edge_names.index(label)] *= factor
        return prices

    @property
    def hold_stage_offset(self) -> int:
        """Plan stage whose algebraic states hold over step ``j`` is ``j + offset``."""
        return 1 if self.implicit else 0

    def _input_terms(self, U, m: int, N: int):
        """Input-change and input-effort penalties (range-normalized)."""
        terms = 0
        if self.settings.change_weight > 0 and m:
            scale = (1.0 / self.input_range)[:, None]
            previous = cp.hstack([cp.reshape(self.p_ulast, (m, 1), order="F"), U[:, : N - 1]])
            terms = terms + self.settings.change_weight * cp.sum_squares(
                cp.multiply(scale, U - previous))
        self.effort = np.zeros(m)
        for name, weight in self.spec.input_effort.items():
            self.effort[self.model.input_names.index(name)] = weight
        if self.settings.effort_weight > 0 and np.any(self.effort > 0):
            k = np.flatnonzero(self.effort > 0)
            lower = self.model.input_lower[k][:, None]
            scale = (np.sqrt(self.effort[k]) / self.input_range[k])[:, None]
            terms = terms + self.settings.effort_weight * cp.sum_squares(
                cp.multiply(scale, U[k, :] - lower))
        return terms

    # -- per call ----------------------------------------------------------------------
    #: Solver settings of every first attempt. cvxpy (``warm_start=True``, its default)
    #: reuses its cached Clarabel solver and *merges* the options of a call into the
    #: settings of the previous one, so each attempt passes every setting that any attempt
    #: changes: a retry's settings can never reach the next call. These are Clarabel's
    #: defaults.
    BASE_OPTIONS = {"CLARABEL": {"max_iter": 200, "tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8,
                                 "tol_feas": 1e-8, "tol_ktratio": 1e-6,
                                 "static_regularization_constant": 1e-8}}
    #: Clarabel settings of the one retry after a failed solve (relaxed tolerances, more
    #: iterations); an accepted retry is counted in ``retries``.
    RETRY_OPTIONS = {"CLARABEL": {"max_iter": 400, "tol_gap_abs": 1e-6, "tol_gap_rel": 1e-6,
                                  "tol_feas": 1e-6, "tol_ktratio": 1e-5,
                                  "static_regularization_constant": 1e-7}}

    def solver_attempts(self) -> list[dict]:
        """The option sets of a call's attempts, each complete (see ``BASE_OPTIONS``)."""
        base = dict(self.BASE_OPTIONS.get(self.settings.solver, {}))
        attempts = [base]
        if self.settings.solver in self.RETRY_OPTIONS:
            retry = self.RETRY_OPTIONS[self.settings.solver]
            if set(retry) != set(base):
                raise RuntimeError("retry and base solver options must name the same keys")
            attempts.append(dict(retry))
        return attempts

    def _solve_with_retry(self) -> str:
        status = "not solved"
        for k, options in enumerate(self.solver_attempts()):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)  # cvxpy's sparse .value
                    warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate"
                    self.problem.solve(solver=self.settings.solver, **options)
                status = self.problem.status
            except cp.error.SolverError as exc:
                status = f"solver error: {exc}"
            if status in SUCCESS_STATUSES:
                if k:
                    self.retries += 1
                return status
        return status

    def row_scaling(self, lin: LinearModel) -> np.ndarray:
        """Per-row factors: ``dt / C_i`` on dynamic rows, ``1 / max|coef|`` on algebraic."""
        dt = self.settings.dt_s
        r = np.zeros(self.model.n_states)
        r[self.dyn] = dt / lin.C[self.dyn]
        absmax = np.zeros(self.model.n_states)
        np.maximum.at(absmax, self.pattern.rows_a, np.abs(lin.a_values))
        if lin.b_values.size:
            np.maximum.at(absmax, self.pattern.rows_b, np.abs(lin.b_values))
        r[self.alg] = 1.0 / np.maximum(absmax[self.alg], 1e-300)
        return r

    def _set_call_parameters(self, reference, u_last) -> None:
        """The parameters every formulation sets alike: reference, phi_3 (the settings'
        ``tracking_weight``), last input and the input bounds of Eq. (11)."""
        N = self.settings.horizon
        self.p_ref.value = np.asarray(reference, float)
        self.p_weight.value = float(self.settings.tracking_weight)
        u_last = np.asarray(u_last, float)
        self.p_ulast.value = u_last
        lo, hi = self.input_bounds(u_last)
        self.p_ulo.value = np.tile(lo[self.free_inputs][:, None], (1, N))
        self.p_uhi.value = np.tile(hi[self.free_inputs][:, None], (1, N))

    def input_bounds(self, u_last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Input bounds intersected with the band around the last input (Eq. 11)."""
        lo, hi = self.model.input_lower, self.model.input_upper
        eps = self.settings.epsilon
        if self.settings.band == "additive":
            band_lo, band_hi = u_last - eps * self.input_range, u_last + eps * self.input_range
        elif self.settings.band == "relative":
            width = eps * np.maximum(np.abs(u_last), self.settings.band_floor * self.input_range)
            band_lo, band_hi = u_last - width, u_last + width
        else:
            a, b = (1 - eps) * u_last, (1 + eps) * u_last
            band_lo, band_hi = np.minimum(a, b), np.maximum(a, b)
        lower = np.clip(np.maximum(lo, band_lo), lo, hi)
        upper = np.clip(np.minimum(hi, band_hi), lo, hi)
        upper = np.maximum(upper, lower)
        return lower, upper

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
        N = self.settings.horizon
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
            np.asarray(x_now, float)[self.dyn]
        self._set_call_parameters(reference, u_last)
        if self.p_gx is not None:
            g_x, g_u, _ = self.model.edge_flow_gradient(lin.x, lin.u, lin.xs,
                                                        self.prices_now(x_now))
            scale = self.settings.price_weight * self.settings.dt_s
            self.p_gx.value = scale * g_x
            self.p_gu.value = scale * g_u
        setup = time.perf_counter() - t0
        status = self._solve_with_retry()
        stats = self.problem.solver_stats
        solve_s = float(stats.solve_time) if stats is not None and stats.solve_time else 0.0
        ok = status in SUCCESS_STATUSES and self.U.value is not None
        if not ok:
            nan_u = np.full((N, m), np.nan)
            nan_x = np.full((N + 1, n), np.nan)
            return MPCPlan(False, str(status), nan_u, nan_x, float("nan"), solve_s, setup)
        return MPCPlan(True, str(status), np.array(self.U.value.T), np.array(self.X.value.T),
                       float(self.problem.value), solve_s, setup)
