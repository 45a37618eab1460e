"""The MPC over an exact zero-order-hold prediction, condensed (``discretization =
"exact_hold"``).

At each call the linearization ``C x' = A x + B u + r`` (``r = V x_s + W``) is reduced to its
dynamic states and discretized exactly for a held input (:mod:`ccdmpc.mpc.hold_maps`: one
step and the step's mean state, for the energy price and the hold-mean battery current).
Unlike Eq. (10)'s forward Euler (stable only for dt < 2 zeta / omega: 0.075 s for an
engine-generator mode of period 2.35 s and damping 0.1, which the reduction then removes) or
backward Euler (which damps that mode by 0.34 per 1 s step where the plant damps it by
0.76), the exact step keeps every mode at every dt.

The controller's :class:`ccdmpc.mpc.formulation.Formulation` is transcribed once into the
condensed problem (:class:`ccdmpc.mpc.condensed_qp.CondensedQP`); each call computes its
numbers and solves through :class:`ccdmpc.mpc.clarabel_path.ClarabelPath` (cvxpy's own
parameter-to-data map, one persistent Clarabel solver). A failed solve is retried with the
relaxed settings, then with the hold maps of :data:`METHODS` in turn.
"""

from __future__ import annotations

import time

import numpy as np

from ccdmpc.linearization.linearize import JacobianPattern, LinearModel
from ccdmpc.model.graph_model import GraphModel
from ccdmpc.mpc.clarabel_path import ClarabelPath
from ccdmpc.mpc.condensed_qp import CondensedQP
from ccdmpc.mpc.cvxpy_path import solver_attempts
from ccdmpc.mpc.formulation import Formulation
from ccdmpc.mpc.hold_maps import Eliminator, HoldMaps, exact_hold_maps, hold_maps
from ccdmpc.mpc.plan import MPCPlan, failed_plan
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.mpc.spec import ControlSpec

__all__ = ["ExactHoldMPC", "exact_hold_attempts", "exact_hold_maps", "predicted"]

#: The maps of each attempt, in order (see :func:`ccdmpc.mpc.hold_maps.hold_maps`).
METHODS = ("exact", "clipped", "backward_euler")


def exact_hold_attempts(solver: str) -> list[dict]:
    """Clarabel's option sets, in order: without iterative refinement (a third less time an
    iteration here; its rare numerical failure is retried), then the base settings
    (:data:`ccdmpc.mpc.cvxpy_path.BASE_OPTIONS`) with refinement, then the relaxed retry.
    Each set is complete: one persistent solver runs them all."""
    base, *rest = solver_attempts(solver)
    fast = {**base, "iterative_refinement_enable": False}
    return [fast] + [{**options, "iterative_refinement_enable": True}
                     for options in (base, *rest)]


def predicted(maps: HoldMaps, dyn: np.ndarray, alg: np.ndarray, x_now: np.ndarray,
              U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Predicted full states ``(N + 1, n)`` and step means ``(N, n)`` of inputs ``U`` from
    ``x_now`` (``dyn``, ``alg``: the prediction model's dynamic and algebraic states)."""
    M, Nm, c = maps.alg_map
    N, n_d = U.shape[0], dyn.size
    xd = np.empty((N + 1, n_d))
    xd[0] = x_now[dyn]
    held = np.hstack([U, np.ones((N, 1))])
    drive = held @ maps.step[:, n_d:].T
    for j in range(N):
        xd[j + 1] = maps.step[:, :n_d] @ xd[j] + drive[j]
    mean_d = maps.mean_right(xd[:N].T).T + held @ maps.mean_input.T
    states = np.tile(x_now, (N + 1, 1))
    states[1:, dyn] = xd[1:]
    states[1:, alg] = xd[1:] @ M.T + U @ Nm.T + c
    means = np.zeros((N, x_now.size))
    means[:, dyn] = mean_d
    means[:, alg] = mean_d @ M.T + U @ Nm.T + c
    return states, means


class ExactHoldMPC:
    """Eqs. (11)-(12) over the exact held-input prediction, condensed (module docstring).

    Parameters
    ----------
    model : GraphModel
        Supplies sizes, the Jacobian pattern and input bounds.
    spec : ControlSpec
        Tracked state, soft bounds and input ties.
    settings : MPCSettings
        Its solver is Clarabel.
    prediction_algebraic : ndarray of bool
        States that are algebraic in the prediction model. The tracked, bounded and tied
        states must be dynamic there; regulated states may be algebraic.

    Attributes
    ----------
    formulation : Formulation
        Every term's numbers.
    qp : CondensedQP
        The declared problem (``qp.problem``, its inputs ``qp.u``).
    clarabel : ClarabelPath
        The solve path.
    last_timing : dict
        Wall times (s) of the last call's parts: ``gradient`` (the energy price's gradient
        of the edge flows at the linearization point), ``maps``, ``condense``, ``update``
        (parameter values, cvxpy's parameter-to-data map and Clarabel's data update),
        ``solve`` (Clarabel's own), ``retrieve``; and ``iterations``, Clarabel's iterations
        summed over its attempts.
    """

    hold_stage_offset = 1

    def __init__(self, model: GraphModel, spec: ControlSpec, settings: MPCSettings,
                 prediction_algebraic: np.ndarray) -> None:
        self.model, self.spec, self.settings = model, spec, settings
        self.formulation = f = Formulation.of(model, spec, settings, prediction_algebraic)
        self.prediction_algebraic = f.prediction_algebraic
        self.compile_count = 0
        self.retries = 0
        if settings.solver != "CLARABEL":
            raise ValueError("the exact_hold MPC solves with Clarabel (its Clarabel path), "
                             f"not {settings.solver!r}")
        self.qp = CondensedQP(f, model.n_inputs, settings.horizon, model.state_names)
        self.eliminator = Eliminator(JacobianPattern.of(model), f.dyn, f.alg, model.n_inputs)
        self.last_timing: dict = {}
        self.compile_count = 1
        self.clarabel = ClarabelPath(self.qp.problem, self.solver_attempts()[0])

    def solver_attempts(self) -> list[dict]:
        """The option sets of a call's attempts (:func:`exact_hold_attempts`)."""
        return exact_hold_attempts(self.settings.solver)

    def parameter_values(self, maps: HoldMaps, lin: LinearModel, x_now: np.ndarray,
                         u_last: np.ndarray, reference: np.ndarray) -> dict:
        """Every parameter's value for one call's maps."""
        M, Nm, _ = maps.alg_map
        f = self.formulation
        g_d = g_in = g_alg = None
        t0 = time.perf_counter()
        if f.priced:
            g_x, g_u, _ = self.model.edge_flow_gradient(lin.x, lin.u, lin.xs,
                                                        f.prices_now(x_now))
            g_alg = g_x[f.alg]
            g_d = g_x[f.dyn] + M.T @ g_x[f.alg]
            g_in = g_u + Nm.T @ g_x[f.alg]
        t1 = time.perf_counter()
        self._gradient_s = t1 - t0
        cond = self.qp.condensed(maps, x_now[f.dyn], reference, g_d, g_in)
        self._condense_s = time.perf_counter() - t1
        return self.qp.values(cond, maps, u_last, g_alg)

    def solve(self, lin: LinearModel, x_now: np.ndarray, u_last: np.ndarray,
              reference: np.ndarray, sinks: np.ndarray) -> MPCPlan:
        """One call (same contract as :meth:`ccdmpc.mpc.sparse_qp.CentralizedMPC.solve`); the
        plan also carries each step's mean state (``hold_means``)."""
        t_call = time.perf_counter()
        x_now = np.asarray(x_now, float)
        u_last = np.asarray(u_last, float)
        r = lin.V @ np.asarray(sinks, float)[0] + lin.W
        timing = dict.fromkeys(("gradient", "maps", "condense", "update", "solve",
                                "retrieve"), 0.0)
        timing["iterations"] = 0
        self.last_timing = timing
        plan = None
        for method in METHODS:
            t0 = time.perf_counter()
            maps = hold_maps(lin, self.formulation.dyn, self.formulation.alg,
                             self.settings.dt_s, r, method, self.eliminator)
            t1 = time.perf_counter()
            values = self.parameter_values(maps, lin, x_now, u_last, reference)
            timing["maps"] += t1 - t0
            timing["gradient"] += self._gradient_s
            timing["condense"] += self._condense_s
            timing["update"] += time.perf_counter() - t1 - self._condense_s - self._gradient_s
            plan = self._solve_values(maps, values, x_now, t_call, timing)
            if plan.success:
                if method != METHODS[0]:
                    self.retries += 1
                return plan
        return plan

    def _solve_values(self, maps, values: dict, x_now: np.ndarray, t_call: float,
                      timing: dict) -> MPCPlan:
        """Solve for one set of parameter values (base settings, then the retry's)."""
        N, n, m = self.settings.horizon, self.model.n_states, self.model.n_inputs
        setup = time.perf_counter() - t_call
        result = None
        for k, options in enumerate(self.solver_attempts()):
            result = self.clarabel.solve(values, [self.qp.u], options)
            timing["update"] += result.update_s
            timing["solve"] += result.solve_s
            timing["iterations"] += result.iterations
            if self.qp.u in result.values:
                if k:
                    self.retries += 1
                break
        if self.qp.u not in result.values:
            return failed_plan(result.status, N, n, m, result.solve_s, setup)
        t0 = time.perf_counter()
        U = np.asarray(result.values[self.qp.u]).reshape(N, m)
        states, means = self.predicted(maps, x_now, U)
        timing["retrieve"] += result.retrieve_s + time.perf_counter() - t0
        return MPCPlan(True, result.status, U, states, result.objective, timing["solve"],
                       setup, hold_means=means)

    def predicted(self, maps: HoldMaps, x_now: np.ndarray, U: np.ndarray):
        """Predicted full states ``(N + 1, n)`` and step means ``(N, n)`` of inputs ``U``
        (:func:`predicted`)."""
        return predicted(maps, self.formulation.dyn, self.formulation.alg, x_now, U)
