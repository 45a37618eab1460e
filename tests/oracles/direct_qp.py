"""Test oracle ``"direct_clarabel"``: the exact-hold MPC's QP assembled for Clarabel straight
from the declared problem data.

It reads only the model (names, input bounds, edge flows), the :class:`ControlSpec`, the
:class:`MPCSettings`, the prediction model's algebraic set and the call's linearization,
and shares no code with the production controllers: it eliminates the algebraic states
itself (``numpy.linalg.solve``), discretizes the held step with one matrix exponential of
Van Loan's matrix (``scipy.linalg.expm``), and writes its own input band, ties, soft bounds
(with ``S >= 0`` as a constraint), input terms and energy price. Clarabel solves

    min 1/2 z'Pz + q'z   s.t.  Az + s = b,  s in {0}^p x R+^q

over ``z = [x_1 .. x_N (dynamic states), u_0 .. u_{N-1}, S_1 .. S_N]`` (stage-major); the
objective reported includes every constant, as the controllers' does.
"""

from __future__ import annotations

import time

import clarabel
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ccdmpc.mpc.plan import MPCPlan

#: Clarabel settings of the oracle (tighter than the controllers').
ORACLE_OPTIONS = {"max_iter": 400, "tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12,
                  "tol_feas": 1e-11, "tol_ktratio": 1e-10}


def held_step(lin, dyn: np.ndarray, alg: np.ndarray, dt: float, offset: np.ndarray):
    """``(step, mean, (M, N, c))`` of one held step: ``x_{j+1} = step @ [x_j; u; 1]``,
    the step's mean dynamic state ``mean @ [x_j; u; 1]``, ``x_a = M x_d + N u + c``."""
    A, B = lin.A.toarray(), lin.B.toarray()
    n_d, m = dyn.size, B.shape[1]
    rhs = np.hstack([A[np.ix_(dyn, dyn)], B[dyn], offset[dyn, None]])
    alg_map = np.zeros((alg.size, n_d + m + 1))
    if alg.size:
        alg_map = -np.linalg.solve(A[np.ix_(alg, alg)],
                                   np.hstack([A[np.ix_(alg, dyn)], B[alg], offset[alg, None]]))
        rhs = rhs + A[np.ix_(dyn, alg)] @ alg_map
    k = n_d + m + 1
    van_loan = np.zeros((2 * k, 2 * k))
    van_loan[:n_d, :k] = dt * rhs / lin.C[dyn][:, None]
    van_loan[:k, k:] = dt * np.eye(k)
    expo = sla.expm(van_loan)
    return expo[:n_d, :k], expo[:n_d, k:] / dt, \
        (alg_map[:, :n_d], alg_map[:, n_d:n_d + m], alg_map[:, -1])


def band(model, settings, u_last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The input bounds of Eq. (11): the model's bounds within ``settings.band``."""
    lo, hi = model.input_lower, model.input_upper
    rng, eps = np.maximum(hi - lo, 1e-12), settings.epsilon
    if settings.band == "multiplicative":
        edges = np.sort(np.vstack([(1 - eps) * u_last, (1 + eps) * u_last]), axis=0)
    else:
        width = eps * rng if settings.band == "additive" else \
            eps * np.maximum(np.abs(u_last), settings.band_floor * rng)
        edges = np.vstack([u_last - width, u_last + width])
    lower = np.clip(np.maximum(lo, edges[0]), lo, hi)
    return lower, np.maximum(np.clip(np.minimum(hi, edges[1]), lo, hi), lower)


class _QP:
    """Collects the objective as squares ``weight (row @ z + const)^2`` plus a linear part
    ``q @ z + constant``, and the constraint rows."""

    def __init__(self, nz: int) -> None:
        self.squares, self.q, self.constant = [], np.zeros(nz), 0.0
        self.eq, self.eq_b, self.le, self.le_b = [], [], [], []

    def square(self, row: np.ndarray, const: float, weight: float) -> None:
        """Add ``weight (row @ z + const)^2``."""
        self.squares.append((row, const, weight))

    def objective(self, z: np.ndarray) -> float:
        """The objective at ``z``, each square evaluated as a square (no cancellation of
        the expanded constants)."""
        return sum(w * (row @ z + c) ** 2 for row, c, w in self.squares) \
            + float(self.q @ z) + self.constant

    def solve(self):
        """Clarabel's solution over ``[z, e]``: each square's residual ``e_k = row_k @ z +
        const_k`` is a variable of its own, so that no large constant is expanded into the
        objective (which would cost the solver its relative accuracy)."""
        nz, ne = self.q.size, len(self.squares)
        rows = np.array([row for row, _, _ in self.squares]).reshape(ne, nz)
        const = np.array([c for _, c, _ in self.squares])
        weight = np.array([w for _, _, w in self.squares])
        P = sp.diags(np.concatenate([np.zeros(nz), 2.0 * weight])).tocsc()
        q = np.concatenate([self.q, np.zeros(ne)])
        residuals = np.hstack([-rows, np.eye(ne)])
        eq = np.vstack([np.hstack([np.vstack(self.eq), np.zeros((len(self.eq), ne))]),
                        residuals])
        le = np.hstack([np.vstack(self.le), np.zeros((len(self.le), ne))])
        A = sp.csc_matrix(np.vstack([eq, le]))
        b = np.concatenate([np.ravel(self.eq_b), const, np.ravel(self.le_b)])
        cones = [clarabel.ZeroConeT(eq.shape[0]), clarabel.NonnegativeConeT(le.shape[0])]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for name, value in ORACLE_OPTIONS.items():
            setattr(settings, name, value)
        return clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()


class DirectClarabelMPC:
    """The oracle: same contract as the controllers
    (:class:`ccdmpc.mpc.backends.Controller`)."""

    hold_stage_offset = 1

    def __init__(self, model, spec, settings, prediction_algebraic: np.ndarray) -> None:
        self.model, self.spec, self.settings = model, spec, settings
        self.prediction_algebraic = np.asarray(prediction_algebraic, dtype=bool)
        self.compile_count, self.retries = 0, 0

    def solve(self, lin, x_now, u_last, reference, sinks) -> MPCPlan:
        """One call (see :meth:`ccdmpc.mpc.sparse_qp.CentralizedMPC.solve`)."""
        t0 = time.perf_counter()
        model, spec, st = self.model, self.spec, self.settings
        x_now, u_last = np.asarray(x_now, float), np.asarray(u_last, float)
        names, inputs = list(model.state_names), list(model.input_names)
        dyn = np.flatnonzero(~self.prediction_algebraic)
        alg = np.flatnonzero(self.prediction_algebraic)
        at = {int(i): k for k, i in enumerate(dyn)}
        n_d, m, N, nb = dyn.size, model.n_inputs, st.horizon, len(spec.bounds)
        step, mean, (M, Nm, c) = held_step(lin, dyn, alg, st.dt_s,
                                           lin.V @ np.asarray(sinks, float)[0] + lin.W)
        nz = N * (n_d + m + nb)
        qp = _QP(nz)

        def x_row(j, i):  # (row, const) of dynamic state i at stage j
            row = np.zeros(nz)
            if j == 0:
                return row, float(x_now[dyn[i]])
            row[(j - 1) * n_d + i] = 1.0
            return row, 0.0

        def u_row(j, k):
            row = np.zeros(nz)
            row[N * n_d + j * m + k] = 1.0
            return row

        def state_row(j, name):  # stage j >= 1, dynamic or algebraic (step's end)
            i = names.index(name)
            if i in at:
                return x_row(j, at[i])
            a = int(np.flatnonzero(alg == i)[0])
            row = sum(M[a, p] * x_row(j, p)[0] for p in range(n_d)) + \
                sum(Nm[a, k] * u_row(j - 1, k) for k in range(m))
            return row, float(c[a])

        for j in range(N):  # dynamics
            for i in range(n_d):
                row, const = x_row(j + 1, i)
                for p in range(n_d):
                    r, k0 = x_row(j, p)
                    row, const = row - step[i, p] * r, const + step[i, p] * k0
                row = row - sum(step[i, n_d + k] * u_row(j, k) for k in range(m))
                qp.eq.append(row)
                qp.eq_b.append(const + step[i, -1])
        tied = {inputs.index(t.input) for t in spec.ties}
        for tie in spec.ties:
            for j in range(N):
                row, const = x_row(j, at[names.index(tie.state)])
                qp.eq.append(u_row(j, inputs.index(tie.input)) - tie.slope * row)
                qp.eq_b.append(tie.offset + tie.slope * const)
        lower, upper = band(model, st, u_last)
        for k in sorted(set(range(m)) - tied):
            for j in range(N):
                qp.le += [u_row(j, k), -u_row(j, k)]
                qp.le_b += [upper[k], -lower[k]]
        for j in range(1, N + 1):
            row, const = state_row(j, spec.tracked.state)
            qp.square(row, const - reference[j], st.tracking_weight)
            for reg in spec.regulated:
                row, const = state_row(j, reg.state)
                qp.square(row, const - reg.reference, reg.weight * st.shaping_scale)
            for b, bound in enumerate(spec.bounds):
                s = np.zeros(nz)
                s[N * (n_d + m) + (j - 1) * nb + b] = 1.0
                row, const = state_row(j, bound.state)
                qp.le += [-row - s, row - s, -s]
                qp.le_b += [const - bound.lower, bound.upper - const, 0.0]
                qp.square(s, 0.0, bound.weight)
        self._input_terms(qp, u_row, u_last)
        self._energy_price(qp, lin, x_now, x_row, u_row, step, mean, (M, Nm, c), dyn, alg)
        setup = time.perf_counter() - t0
        sol = qp.solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return MPCPlan(False, str(sol.status), np.full((N, m), np.nan),
                           np.full((N + 1, model.n_states), np.nan), float("nan"),
                           float(sol.solve_time), setup)
        z = np.asarray(sol.x)[:nz]
        U = z[N * n_d:N * (n_d + m)].reshape(N, m)
        xd = np.vstack([x_now[dyn], z[:N * n_d].reshape(N, n_d)])
        states = np.tile(x_now, (N + 1, 1))
        states[1:, dyn] = xd[1:]
        states[1:, alg] = xd[1:] @ M.T + U @ Nm.T + c
        held = np.hstack([xd[:N], U, np.ones((N, 1))])
        means = np.zeros((N, x_now.size))
        means[:, dyn] = held @ mean.T
        means[:, alg] = means[:, dyn] @ M.T + U @ Nm.T + c
        return MPCPlan(True, str(sol.status), U, states, qp.objective(z),
                       float(sol.solve_time), setup, hold_means=means)

    def _input_terms(self, qp: _QP, u_row, u_last: np.ndarray) -> None:
        """Input-change and input-effort penalties, each normalized by the input's range."""
        model, st = self.model, self.settings
        rng = np.maximum(model.input_upper - model.input_lower, 1e-12)
        for k in range(model.n_inputs):
            for j in range(st.horizon):
                if st.change_weight > 0:
                    previous = (u_row(j - 1, k), 0.0) if j else (0.0, float(u_last[k]))
                    qp.square((u_row(j, k) - previous[0]) / rng[k], -previous[1] / rng[k],
                              st.change_weight)
                effort = self.spec.input_effort.get(model.input_names[k], 0.0)
                if st.effort_weight > 0 and effort > 0:
                    qp.square(u_row(j, k) / rng[k], -model.input_lower[k] / rng[k],
                              st.effort_weight * effort)

    def _energy_price(self, qp: _QP, lin, x_now, x_row, u_row, step, mean, alg_map, dyn,
                      alg) -> None:
        """The energy term: prices times the edge flows' gradient over each step's mean."""
        model, spec, st = self.model, self.spec, self.settings
        prices = np.zeros(model.n_edges)
        for label, price in spec.energy_prices.items():
            prices[model.edge_names.index(label)] = price
        if not (st.energy_price_scale > 0 and np.any(prices != 0)):
            return
        for fb in spec.price_feedback:
            factor = fb.factor(float(x_now[model.state_names.index(fb.state)]))
            for label in fb.edges:
                prices[model.edge_names.index(label)] *= factor
        g_x, g_u, _ = model.edge_flow_gradient(lin.x, lin.u, lin.xs, prices)
        M, Nm, c = alg_map
        n_d, m = dyn.size, model.n_inputs
        g_d = g_x[dyn] + M.T @ g_x[alg]  # the algebraic states' mean: M xbar + N u + c
        g_in = g_u + Nm.T @ g_x[alg]
        factor = st.price_weight * st.dt_s
        for j in range(st.horizon):
            rows = [x_row(j, p) for p in range(n_d)]
            x_part = sum(r[0] * w for r, w in zip(rows, g_d @ mean[:, :n_d], strict=True))
            x_const = float(np.array([r[1] for r in rows]) @ (g_d @ mean[:, :n_d]))
            u_part = sum((g_d @ mean[:, n_d + k] + g_in[k]) * u_row(j, k) for k in range(m))
            qp.q += factor * (x_part + u_part)
            qp.constant += factor * (x_const + g_d @ mean[:, -1] + g_x[alg] @ c)
