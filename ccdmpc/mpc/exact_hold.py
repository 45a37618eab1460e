"""The MPC over an exact zero-order-hold prediction, condensed (``discretization =
"exact_hold"``).

At each call the linearization ``C x' = A x + B u + r`` (``r = V x_s + W``) is reduced to its
dynamic states and discretized exactly for a held input (:mod:`ccdmpc.mpc.hold_maps`: one
step and the step's mean state, for the energy price and the hold-mean battery current).
Unlike Eq. (10)'s forward Euler (stable only for dt < 2 zeta / omega: 0.075 s for an
engine-generator mode of period 2.35 s and damping 0.1, which the reduction then removes) or
backward Euler (which damps that mode by 0.34 per 1 s step where the plant damps it by
0.76), the exact step keeps every mode at every dt.

The prediction is condensed onto the free inputs (:mod:`ccdmpc.mpc.condense`: states and
tied inputs substituted forward). The QP's decision variables are the stacked inputs ``u``,
per stage the *outputs* ``y_j`` (tracked and regulated states as weighted errors, bounded
states) and the bound slacks ``S``:

    min  |y_track|^2 + |y_reg|^2 + sum w_b S^2 + input change and effort terms + price @ v
    s.t. y_j = K_j u[free inputs of stages <= j] + k_j           (causal: K_j grows with j)
         u_j[tied] = L_j u[free inputs of stages < j] + l_j
         u_lower <= u_j[free] <= u_upper,   y_b + S >= lower,   y_b - S <= upper

``K_j, k_j, L_j, l_j``, the price and the input bounds are DPP parameters; the tracking
weight phi_3 is folded into ``K_j`` so that the quadratic objective is constant. ``S >= 0``
is not imposed: it holds at the optimum (``S = max(0, lower - y_b, y_b - upper)``), so the
optimum is the same with two rows fewer per bound. Declared once; each call computes numbers
and goes through :class:`ccdmpc.mpc.clarabel_path.ClarabelPath` (cvxpy's own parameter-to-data map,
one persistent Clarabel solver).
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np

from ccdmpc.linearization.linearize import LinearModel
from ccdmpc.mpc.clarabel_path import ClarabelPath
from ccdmpc.mpc.condense import Layout, condense
from ccdmpc.mpc.hold_maps import Eliminator, HoldMaps, exact_hold_maps, hold_maps
from ccdmpc.mpc.problem import CentralizedMPC, MPCPlan

__all__ = ["ExactHoldMPC", "exact_hold_maps"]

#: The maps of each attempt, in order (see :func:`ccdmpc.mpc.hold_maps.hold_maps`).
METHODS = ("exact", "clipped", "backward_euler")


class ExactHoldMPC(CentralizedMPC):
    """Eqs. (11)-(12) over the exact held-input prediction, condensed (module docstring).

    Parameters are those of :class:`CentralizedMPC`. The tracked, bounded and tied states
    must be dynamic in the prediction model; regulated states may be algebraic.

    Attributes
    ----------
    last_timing : dict
        Wall times (s) of the last call's parts: ``gradient`` (the energy price's gradient
        of the edge flows at the linearization point), ``maps``, ``condense``, ``update``
        (parameter values, cvxpy's parameter-to-data map and Clarabel's data update),
        ``solve`` (Clarabel's own), ``retrieve``; and ``iterations``, Clarabel's iterations
        summed over its attempts.
    """

    @property
    def hold_stage_offset(self) -> int:
        return 1

    def solver_attempts(self) -> list[dict]:
        """Clarabel's option sets, in order: without iterative refinement (a third less
        time an iteration here; its rare numerical failure is retried), then
        :attr:`BASE_OPTIONS` with refinement, then the relaxed retry. Each set is complete:
        one persistent solver runs them all."""
        base, *rest = super().solver_attempts()
        fast = {**base, "iterative_refinement_enable": False}
        return [fast] + [{**options, "iterative_refinement_enable": True}
                         for options in (base, *rest)]

    def _build(self, n: int, m: int, N: int) -> None:
        if self.settings.solver != "CLARABEL":
            raise ValueError("the exact_hold MPC solves with Clarabel (its Clarabel path), "
                             f"not {self.settings.solver!r}")
        self._declare_prediction(m, N)
        self._declare_qp(m, N)

    def _declare_prediction(self, m: int, N: int) -> None:
        """What every exact-hold form shares: the checks, the output layout, the energy
        prices and the algebraic eliminator."""
        spec, names = self.spec, list(self.model.state_names)
        self.implicit = True
        pos = {int(i): k for k, i in enumerate(self.dyn)}
        for label, index in [("tracked", self.track)] + \
                [("bounded", int(i)) for i in self.bound_states] + \
                [("tied", int(i)) for i in self.tie_states]:
            if index not in pos:
                raise ValueError(f"exact_hold MPC: the {label} state "
                                 f"{names[index]!r} is algebraic")
        self.regulated = np.array([names.index(r.state) for r in spec.regulated], dtype=int)
        alg_pos = {int(i): k for k, i in enumerate(self.alg)}
        outputs = [self.track, *self.regulated.tolist(), *self.bound_states.tolist()]
        self.layout = Layout(
            m=m, horizon=N, free=self.free_inputs, tied=self.tie_inputs,
            tie_pos=np.array([pos[int(i)] for i in self.tie_states], dtype=int),
            tie_slope=np.array([t.slope for t in spec.ties], float),
            tie_offset=np.array([t.offset for t in spec.ties], float),
            out_dyn=np.array([pos.get(int(i), -1) for i in outputs], dtype=int),
            out_alg=np.array([-1 if int(i) in pos else alg_pos[int(i)] for i in outputs],
                             dtype=int))
        nb, nq = len(spec.bounds), 1 + self.regulated.size
        self.n_out = nq + nb
        self.reg_scale = np.sqrt([r.weight * self.settings.shaping_scale
                                 for r in spec.regulated])
        self.reg_ref = np.array([r.reference for r in spec.regulated], float)
        self.price = np.zeros(self.model.n_edges)
        for label, price in spec.energy_prices.items():
            self.price[self.model.edge_names.index(label)] = price
        self.priced = self.settings.energy_price_scale > 0 and bool(np.any(self.price != 0))
        self.eliminator = Eliminator(self.pattern, self.dyn, self.alg, m)
        self.last_timing: dict = {}

    def _declare_qp(self, m: int, N: int) -> None:
        """The condensed QP (module docstring), declared once, and its Clarabel path."""
        spec = self.spec
        nb, nq = len(spec.bounds), 1 + self.regulated.size
        nf, n_out = self.free_inputs.size, self.n_out
        u = cp.Variable(m * N, name="u")  # stage-major: u_0, u_1, ...
        y = cp.Variable(n_out * N, name="outputs")  # stage-major: y_0, y_1, ...
        self.u_var = u
        self.p_out = [cp.Parameter((n_out, nf * (j + 1)), name=f"output_map_{j}")
                      for j in range(N)]
        self.p_out0 = [cp.Parameter(n_out, name=f"output_offset_{j}") for j in range(N)]
        cons = [y[j * n_out:(j + 1) * n_out]
                == self.p_out[j] @ u[self.layout.free_columns(j + 1)] + self.p_out0[j]
                for j in range(N)]
        self.p_tie, self.p_tie0 = [], []
        for j in range(N if self.tie_inputs.size else 0):
            self.p_tie0.append(cp.Parameter(self.tie_inputs.size, name=f"tied_offset_{j}"))
            rhs = self.p_tie0[j]
            if j:
                self.p_tie.append(cp.Parameter((self.tie_inputs.size, nf * j),
                                               name=f"tied_map_{j}"))
                rhs = self.p_tie[-1] @ u[self.layout.free_columns(j)] + rhs
            cons.append(u[j * m + self.tie_inputs] == rhs)
        self.p_ulo = cp.Parameter(nf * N, name="u_lower")
        self.p_uhi = cp.Parameter(nf * N, name="u_upper")
        if nf:
            free = self.layout.free_columns(N)
            cons += [u[free] >= self.p_ulo, u[free] <= self.p_uhi]
        weights = np.zeros(n_out)
        weights[:nq] = 1.0  # tracked and regulated outputs carry their weights already
        objective = cp.quad_form(y, np.diag(np.tile(weights, N)))
        if nb:
            S = cp.Variable(nb * N, name="slack")
            lo = np.array([b.lower for b in spec.bounds])
            hi = np.array([b.upper for b in spec.bounds])
            for j in range(N):
                yb = y[j * n_out + nq:(j + 1) * n_out]
                cons += [yb + S[j * nb:(j + 1) * nb] >= lo, yb - S[j * nb:(j + 1) * nb] <= hi]
            objective = objective + cp.quad_form(
                S, np.diag(np.tile([b.weight for b in spec.bounds], N)))
        self.input_quadratic = input_quadratic(self, m, N)
        if np.any(self.input_quadratic[0]):
            objective = objective + cp.quad_form(u, self.input_quadratic[0])
        # every linear and constant term: energy price, the input terms' u_last parts
        self.p_lin = cp.Parameter(m * N, name="linear_cost")
        self.p_const = cp.Parameter(name="constant_cost")
        objective = objective + self.p_lin @ u + self.p_const
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("exact_hold MPC problem is not DPP")
        self.compile_count = 1
        self.clarabel = ClarabelPath(self.problem, self.solver_attempts()[0])

    def parameter_values(self, maps: HoldMaps, lin: LinearModel, x_now: np.ndarray,
                         u_last: np.ndarray, reference: np.ndarray) -> dict:
        """Every parameter's value for one call's maps."""
        M, Nm, _ = maps.alg_map
        N, dt = self.settings.horizon, self.settings.dt_s
        scale = np.concatenate([[np.sqrt(self.settings.tracking_weight)], self.reg_scale,
                                np.ones(len(self.spec.bounds))])
        ref = np.zeros((N, self.n_out))
        ref[:, 0] = np.asarray(reference, float)[1:N + 1]
        ref[:, 1:1 + self.regulated.size] = self.reg_ref
        g_d = g_in = None
        t0 = time.perf_counter()
        if self.priced:
            g_x, g_u, _ = self.model.edge_flow_gradient(lin.x, lin.u, lin.xs,
                                                        self.prices_now(x_now))
            g_alg = g_x[self.alg]
            g_d = g_x[self.dyn] + M.T @ g_x[self.alg]
            g_in = g_u + Nm.T @ g_x[self.alg]
        t1 = time.perf_counter()
        self._gradient_s = t1 - t0
        cond = condense(self.layout, maps, x_now[self.dyn], scale, ref, g_d, g_in)
        self._condense_s = time.perf_counter() - t1
        values = {}
        for j in range(N):
            values[self.p_out[j]] = cond.out_map[j]
            values[self.p_out0[j]] = cond.out_off[j]
        for j, p in enumerate(self.p_tie0):
            values[p] = cond.tie_off[j]
        for j, p in enumerate(self.p_tie, start=1):
            values[p] = cond.tie_map[j]
        lo, hi = self.input_bounds(u_last)
        values[self.p_ulo] = np.tile(lo[self.free_inputs], N)
        values[self.p_uhi] = np.tile(hi[self.free_inputs], N)
        _, lin_of_last, const_of_last = self.input_quadratic
        linear = lin_of_last(u_last)
        constant = const_of_last(u_last)
        if self.priced:
            factor = self.settings.price_weight * dt
            linear[self.layout.free_columns(N)] += factor * cond.price
            # the algebraic states' offset c enters the price as a constant
            constant += factor * (cond.price_off + N * float(g_alg @ maps.alg_map[2]))
        values[self.p_lin] = linear
        values[self.p_const] = np.array(constant)
        return values

    def solve(self, lin: LinearModel, x_now: np.ndarray, u_last: np.ndarray,
              reference: np.ndarray, sinks: np.ndarray) -> MPCPlan:
        """One call (same contract as :meth:`CentralizedMPC.solve`); the plan also carries
        each step's mean state (``hold_means``)."""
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
            maps = hold_maps(lin, self.dyn, self.alg, self.settings.dt_s, r, method,
                             self.eliminator)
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
            result = self.clarabel.solve(values, [self.u_var], options)
            timing["update"] += result.update_s
            timing["solve"] += result.solve_s
            timing["iterations"] += result.iterations
            if self.u_var in result.values:
                if k:
                    self.retries += 1
                break
        if self.u_var not in result.values:
            return MPCPlan(False, result.status, np.full((N, m), np.nan),
                           np.full((N + 1, n), np.nan), float("nan"), result.solve_s, setup)
        t0 = time.perf_counter()
        U = np.asarray(result.values[self.u_var]).reshape(N, m)
        states, means = self.predicted(maps, x_now, U)
        timing["retrieve"] += result.retrieve_s + time.perf_counter() - t0
        return MPCPlan(True, result.status, U, states, result.objective, timing["solve"],
                       setup, hold_means=means)

    def predicted(self, maps: HoldMaps, x_now: np.ndarray, U: np.ndarray):
        """Predicted full states ``(N + 1, n)`` and step means ``(N, n)`` of inputs ``U``."""
        M, Nm, c = maps.alg_map
        N, n_d = U.shape[0], self.dyn.size
        xd = np.empty((N + 1, n_d))
        xd[0] = x_now[self.dyn]
        held = np.hstack([U, np.ones((N, 1))])
        drive = held @ maps.step[:, n_d:].T
        for j in range(N):
            xd[j + 1] = maps.step[:, :n_d] @ xd[j] + drive[j]
        mean_d = maps.mean_right(xd[:N].T).T + held @ maps.mean_input.T
        states = np.tile(x_now, (N + 1, 1))
        states[1:, self.dyn] = xd[1:]
        states[1:, self.alg] = xd[1:] @ M.T + U @ Nm.T + c
        means = np.zeros((N, x_now.size))
        means[:, self.dyn] = mean_d
        means[:, self.alg] = mean_d @ M.T + U @ Nm.T + c
        return states, means


def input_quadratic(mpc: CentralizedMPC, m: int, N: int):
    """The input-change and input-effort terms of :meth:`CentralizedMPC._input_terms` as
    ``u' Q u + l(u_last) @ u + c(u_last)`` over the stacked inputs: ``(Q, l, c)``."""
    settings, model = mpc.settings, mpc.model
    rng = mpc.input_range
    Q = np.zeros((m * N, m * N))
    rho = settings.change_weight if m else 0.0
    if rho > 0:
        D = np.eye(N) - np.eye(N, k=-1)  # (u_j - u_{j-1}), u_{-1} = u_last
        Q += np.kron(D.T @ D, np.diag(rho / rng ** 2))
    mpc.effort = np.zeros(m)
    for name, weight in mpc.spec.input_effort.items():
        mpc.effort[model.input_names.index(name)] = weight
    eff = settings.effort_weight * mpc.effort / rng ** 2 \
        if settings.effort_weight > 0 else np.zeros(m)
    Q += np.kron(np.eye(N), np.diag(eff))
    lower = model.input_lower

    def linear(u_last):
        out = np.tile(-2.0 * eff * lower, N)
        if rho > 0:
            out[:m] += -2.0 * rho * u_last / rng ** 2
        return out

    def constant(u_last):
        c = float(N * np.sum(eff * lower ** 2))
        return c + (float(rho * np.sum((u_last / rng) ** 2)) if rho > 0 else 0.0)

    return Q, linear, constant
