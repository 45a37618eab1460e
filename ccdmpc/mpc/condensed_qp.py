"""The condensed transcription of the exact-hold MPC: one DPP cvxpy problem over the inputs.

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
optimum is the same with two rows fewer per bound. Every number comes from the controller's
:class:`ccdmpc.mpc.formulation.Formulation`; the problem is declared once and solved through
:class:`ccdmpc.mpc.clarabel_path.ClarabelPath`.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from ccdmpc.mpc.condense import Condensed, Layout, condense
from ccdmpc.mpc.formulation import Formulation
from ccdmpc.mpc.hold_maps import HoldMaps


def output_layout(f: Formulation, m: int, N: int, names) -> Layout:
    """The condensed problem's layout: the ties' dynamic positions and, per output row
    (tracked, regulated, bounded), where its state sits.

    Raises
    ------
    ValueError
        If a tracked, bounded or tied state is algebraic (``names``: the state names).
    """
    pos = {int(i): k for k, i in enumerate(f.dyn)}
    for label, index in [("tracked", f.track)] + \
            [("bounded", int(i)) for i in f.bound_states] + \
            [("tied", int(i)) for i in f.tie_states]:
        if index not in pos:
            raise ValueError(f"exact_hold MPC: the {label} state "
                             f"{names[index]!r} is algebraic")
    alg_pos = {int(i): k for k, i in enumerate(f.alg)}
    outputs = [f.track, *f.regulated.tolist(), *f.bound_states.tolist()]
    return Layout(
        m=m, horizon=N, free=f.free_inputs, tied=f.tie_inputs,
        tie_pos=np.array([pos[int(i)] for i in f.tie_states], dtype=int),
        tie_slope=f.tie_slope, tie_offset=f.tie_offset,
        out_dyn=np.array([pos.get(int(i), -1) for i in outputs], dtype=int),
        out_alg=np.array([-1 if int(i) in pos else alg_pos[int(i)] for i in outputs],
                         dtype=int))


class CondensedQP:
    """The condensed problem (module docstring) of one formulation, declared once.

    Parameters
    ----------
    formulation : Formulation
    m, horizon : int
        Inputs per stage and ``N_p``.
    names : sequence of str
        State names (for the errors).

    Attributes
    ----------
    problem : cvxpy.Problem
        The declared problem; ``u`` its stacked inputs (stage-major).
    layout : Layout
    """

    def __init__(self, formulation: Formulation, m: int, horizon: int, names) -> None:
        f = self.formulation = formulation
        self.horizon = horizon
        self.layout = output_layout(f, m, horizon, names)
        self.n_quadratic = 1 + f.regulated.size  # tracked and regulated output rows
        self.n_out = self.n_quadratic + f.bound_states.size
        self.out_scale = np.concatenate([[np.sqrt(f.tracking_weight)],
                                         np.sqrt(f.regulated_weight),
                                         np.ones(f.bound_states.size)])
        self.problem = self._declare(m, horizon)
        if not self.problem.is_dpp():
            raise RuntimeError("exact_hold MPC problem is not DPP")

    def _declare(self, m: int, N: int) -> cp.Problem:
        f, nq, n_out = self.formulation, self.n_quadratic, self.n_out
        nb, nf = f.bound_states.size, f.free_inputs.size
        u = cp.Variable(m * N, name="u")  # stage-major: u_0, u_1, ...
        y = cp.Variable(n_out * N, name="outputs")  # stage-major: y_0, y_1, ...
        self.u = u
        self.p_out = [cp.Parameter((n_out, nf * (j + 1)), name=f"output_map_{j}")
                      for j in range(N)]
        self.p_out0 = [cp.Parameter(n_out, name=f"output_offset_{j}") for j in range(N)]
        cons = [y[j * n_out:(j + 1) * n_out]
                == self.p_out[j] @ u[self.layout.free_columns(j + 1)] + self.p_out0[j]
                for j in range(N)]
        cons += self._declare_ties(u, m, N)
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
            lo, hi = f.bound_lower, f.bound_upper
            for j in range(N):
                yb = y[j * n_out + nq:(j + 1) * n_out]
                cons += [yb + S[j * nb:(j + 1) * nb] >= lo, yb - S[j * nb:(j + 1) * nb] <= hi]
            objective = objective + cp.quad_form(S, np.diag(np.tile(f.bound_weight, N)))
        self.input_quadratic = input_quadratic(f, m, N)
        if np.any(self.input_quadratic[0]):
            objective = objective + cp.quad_form(u, self.input_quadratic[0])
        # every linear and constant term: energy price, the input terms' u_last parts
        self.p_lin = cp.Parameter(m * N, name="linear_cost")
        self.p_const = cp.Parameter(name="constant_cost")
        objective = objective + self.p_lin @ u + self.p_const
        return cp.Problem(cp.Minimize(objective), cons)

    def _declare_ties(self, u, m: int, N: int) -> list:
        """The tied inputs of each stage as maps of the free inputs before it."""
        tied, nf = self.formulation.tie_inputs, self.formulation.free_inputs.size
        self.p_tie, self.p_tie0 = [], []
        cons = []
        for j in range(N if tied.size else 0):
            self.p_tie0.append(cp.Parameter(tied.size, name=f"tied_offset_{j}"))
            rhs = self.p_tie0[j]
            if j:
                self.p_tie.append(cp.Parameter((tied.size, nf * j), name=f"tied_map_{j}"))
                rhs = self.p_tie[-1] @ u[self.layout.free_columns(j)] + rhs
            cons.append(u[j * m + tied] == rhs)
        return cons

    def condensed(self, maps: HoldMaps, x_dyn: np.ndarray, reference: np.ndarray,
                  price_dyn: np.ndarray | None, price_in: np.ndarray | None) -> Condensed:
        """One call's condensed maps (:func:`ccdmpc.mpc.condense.condense`) for the
        reference ``reference`` (shape ``(N + 1,)``) and the price rows (or None)."""
        N = self.horizon
        ref = np.zeros((N, self.n_out))
        ref[:, 0] = np.asarray(reference, float)[1:N + 1]
        ref[:, 1:self.n_quadratic] = self.formulation.regulated_reference
        return condense(self.layout, maps, x_dyn, self.out_scale, ref, price_dyn, price_in)

    def values(self, cond: Condensed, maps: HoldMaps, u_last: np.ndarray,
               price_alg: np.ndarray | None) -> dict:
        """Every parameter's value for one call's condensed maps; ``price_alg`` is the
        energy price's gradient over the algebraic states (None: no energy term)."""
        f, N = self.formulation, self.horizon
        values = {}
        for j in range(N):
            values[self.p_out[j]] = cond.out_map[j]
            values[self.p_out0[j]] = cond.out_off[j]
        for j, p in enumerate(self.p_tie0):
            values[p] = cond.tie_off[j]
        for j, p in enumerate(self.p_tie, start=1):
            values[p] = cond.tie_map[j]
        lo, hi = f.input_bounds(u_last)
        values[self.p_ulo] = np.tile(lo[f.free_inputs], N)
        values[self.p_uhi] = np.tile(hi[f.free_inputs], N)
        _, lin_of_last, const_of_last = self.input_quadratic
        linear = lin_of_last(u_last)
        constant = const_of_last(u_last)
        if price_alg is not None:
            factor = f.price_factor
            linear[self.layout.free_columns(N)] += factor * cond.price
            # the algebraic states' offset c enters the price as a constant
            constant += factor * (cond.price_off + N * float(price_alg @ maps.alg_map[2]))
        values[self.p_lin] = linear
        values[self.p_const] = np.array(constant)
        return values


def input_quadratic(f: Formulation, m: int, N: int):
    """The input-change and input-effort terms of the formulation as
    ``u' Q u + l(u_last) @ u + c(u_last)`` over the stacked inputs: ``(Q, l, c)``."""
    rng = f.input_range
    Q = np.zeros((m * N, m * N))
    rho = f.change_weight if m else 0.0
    if rho > 0:
        D = np.eye(N) - np.eye(N, k=-1)  # (u_j - u_{j-1}), u_{-1} = u_last
        Q += np.kron(D.T @ D, np.diag(rho / rng ** 2))
    eff = f.effort_weight * f.effort / rng ** 2 if f.effort_weight > 0 else np.zeros(m)
    Q += np.kron(np.eye(N), np.diag(eff))
    lower = f.input_lower

    def linear(u_last):
        out = np.tile(-2.0 * eff * lower, N)
        if rho > 0:
            out[:m] += -2.0 * rho * u_last / rng ** 2
        return out

    def constant(u_last):
        c = float(N * np.sum(eff * lower ** 2))
        return c + (float(rho * np.sum((u_last / rng) ** 2)) if rho > 0 else 0.0)

    return Q, linear, constant
