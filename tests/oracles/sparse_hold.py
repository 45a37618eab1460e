"""Test oracle: the exact-hold MPC's QP in sparse form, the reference its condensed form is
tested against.

The same discretization (one call's :class:`ccdmpc.mpc.hold_maps.HoldMaps`), the same cost
and constraints as :class:`ccdmpc.mpc.exact_hold.ExactHoldMPC`, written literally: the
dynamic states of every stage are variables tied by ``x_{j+1} = Phi x_j + Gamma u_j + o``,
the tied inputs by ``u_j[tied] = offset + slope x_j[tie]``, the slacks are nonnegative, and
every cost term (tracking, regulation, soft bounds, input change and effort, energy price
over the step's mean state) is written on the states and inputs it names. Built from
numbers for each call (no parameters) and solved by cvxpy's ordinary path: slower than the
condensed form, and simple.
"""

from __future__ import annotations

import time
import warnings

import cvxpy as cp
import numpy as np

from ccdmpc.linearization.linearize import JacobianPattern, LinearModel
from ccdmpc.mpc.exact_hold import METHODS, exact_hold_attempts, predicted
from ccdmpc.mpc.formulation import Formulation
from ccdmpc.mpc.hold_maps import Eliminator, HoldMaps, hold_maps
from ccdmpc.mpc.plan import SUCCESS_STATUSES, MPCPlan, failed_plan


class SparseHoldMPC:
    """:class:`ccdmpc.mpc.exact_hold.ExactHoldMPC`'s QP in sparse form, declared and solved
    by cvxpy each call (``compile_count`` counts the declarations)."""

    hold_stage_offset = 1

    def __init__(self, model, spec, settings, prediction_algebraic: np.ndarray) -> None:
        self.model, self.spec, self.settings = model, spec, settings
        self.formulation = f = Formulation.of(model, spec, settings, prediction_algebraic)
        self.prediction_algebraic = f.prediction_algebraic
        self.eliminator = Eliminator(JacobianPattern.of(model), f.dyn, f.alg, model.n_inputs)
        self.compile_count, self.retries = 0, 0

    def predicted(self, maps: HoldMaps, x_now: np.ndarray, U: np.ndarray):
        """The prediction of inputs ``U`` (:func:`ccdmpc.mpc.exact_hold.predicted`)."""
        return predicted(maps, self.formulation.dyn, self.formulation.alg, x_now, U)

    def solve(self, lin: LinearModel, x_now: np.ndarray, u_last: np.ndarray,
              reference: np.ndarray, sinks: np.ndarray) -> MPCPlan:
        """One call (same contract as the controllers): each hold-map method in turn, each
        with the exact-hold option sets in turn."""
        t0 = time.perf_counter()
        x_now, u_last = np.asarray(x_now, float), np.asarray(u_last, float)
        r = lin.V @ np.asarray(sinks, float)[0] + lin.W
        plan, attempts = None, exact_hold_attempts(self.settings.solver)
        f = self.formulation
        for k, method in enumerate(METHODS):
            maps = hold_maps(lin, f.dyn, f.alg, self.settings.dt_s, r, method, self.eliminator)
            for a, options in enumerate(attempts):
                plan = solve_sparse_hold(self, maps, lin, x_now, u_last, reference, options,
                                         setup_s=time.perf_counter() - t0)
                self.compile_count += 1
                if plan.success:
                    self.retries += int(k > 0 or a > 0)
                    return plan
        return plan


def solve_sparse_hold(mpc, maps: HoldMaps, lin: LinearModel, x_now: np.ndarray,
                      u_last: np.ndarray, reference: np.ndarray, options: dict | None = None,
                      setup_s: float = 0.0) -> MPCPlan:
    """Solve the sparse form of ``mpc``'s QP for one call.

    Parameters
    ----------
    mpc : ExactHoldMPC or SparseHoldMPC
        Supplies the model, spec, settings, the formulation and the prediction of a plan.
    maps : HoldMaps
        The call's maps (the same ones the condensed form uses).
    lin, x_now, u_last, reference
        As for a controller's ``solve`` (phi_3 is ``mpc.settings.tracking_weight``).
    options : dict, optional
        Clarabel settings (e.g. tight tolerances).
    setup_s : float
        Setup time to report in the plan, s.

    Returns
    -------
    MPCPlan
        Its objective includes every constant; its states and step means are the
        prediction of its inputs.
    """
    spec, settings, model, fm = mpc.spec, mpc.settings, mpc.model, mpc.formulation
    N, m, n_d = settings.horizon, model.n_inputs, fm.dyn.size
    pos = {int(i): k for k, i in enumerate(fm.dyn)}
    alg_pos = {int(i): k for k, i in enumerate(fm.alg)}
    M, Nm, c = maps.alg_map
    mean = maps.mean
    X = cp.Variable((n_d, N + 1), name="x")
    U = cp.Variable((m, N), name="u")
    cons = [X[:, 0] == np.asarray(x_now, float)[fm.dyn]]
    cost = 0
    for j in range(N):
        held = cp.hstack([X[:, j], U[:, j], np.ones(1)])
        cons.append(X[:, j + 1] == maps.step @ held)
    for k, tie in enumerate(spec.ties):
        cons.append(U[int(fm.tie_inputs[k]), :] == tie.offset
                    + tie.slope * X[pos[int(fm.tie_states[k])], :N])
    lo, hi = fm.input_bounds(np.asarray(u_last, float))
    f = fm.free_inputs
    if f.size:
        cons += [U[f, :] >= np.tile(lo[f][:, None], (1, N)),
                 U[f, :] <= np.tile(hi[f][:, None], (1, N))]
    cost = cost + settings.tracking_weight * cp.sum_squares(
        X[pos[fm.track], 1:] - np.asarray(reference, float)[1:N + 1])
    for reg in spec.regulated:
        i = model.state_names.index(reg.state)
        if i in pos:
            value = X[pos[i], 1:]
        else:
            k = alg_pos[i]
            value = M[k] @ X[:, 1:] + Nm[k] @ U + c[k]
        cost = cost + reg.weight * settings.shaping_scale * cp.sum_squares(value - reg.reference)
    if spec.bounds:
        S = cp.Variable((len(spec.bounds), N), nonneg=True, name="slack")
        for b, bound in enumerate(spec.bounds):
            xb = X[pos[int(fm.bound_states[b])], 1:]
            cons += [xb >= bound.lower - S[b], xb <= bound.upper + S[b]]
            cost = cost + bound.weight * cp.sum_squares(S[b])
    rng = fm.input_range
    rho = settings.change_weight
    if rho > 0:
        previous = cp.hstack([np.asarray(u_last, float)[:, None], U[:, :N - 1]])
        cost = cost + rho * cp.sum_squares(cp.multiply((1.0 / rng)[:, None], U - previous))
    if settings.effort_weight > 0:
        for name, weight in spec.input_effort.items():
            k = model.input_names.index(name)
            cost = cost + settings.effort_weight * weight / rng[k] ** 2 \
                * cp.sum_squares(U[k, :] - model.input_lower[k])
    if fm.priced:
        g_x, g_u, _ = model.edge_flow_gradient(lin.x, lin.u, lin.xs, fm.prices_now(x_now))
        scale = settings.price_weight * settings.dt_s
        for j in range(N):
            xbar = mean @ cp.hstack([X[:, j], U[:, j], np.ones(1)])
            xa = M @ xbar + Nm @ U[:, j] + c  # the algebraic states' step mean
            cost = cost + scale * (g_x[fm.dyn] @ xbar + g_x[fm.alg] @ xa + g_u @ U[:, j])
    problem = cp.Problem(cp.Minimize(cost), cons)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": status tells
            problem.solve(solver=cp.CLARABEL, **(options or {}))
        status = problem.status
    except cp.error.SolverError as exc:
        status = f"solver error: {exc}"
    stats = problem.solver_stats
    solve_s = float(stats.solve_time) if stats is not None and stats.solve_time else 0.0
    if status not in SUCCESS_STATUSES or U.value is None:
        return failed_plan(status, N, model.n_states, m, solve_s, setup_s)
    inputs = np.array(U.value).T
    states, means = mpc.predicted(maps, np.asarray(x_now, float), inputs)
    return MPCPlan(True, str(status), inputs, states, float(problem.value), solve_s, setup_s,
                   hold_means=means)
