"""The MPC's QP assembled directly in Clarabel's form, without cvxpy.

Used to check the cvxpy formulation independently (same optimum within tolerance) and in
benchmarks. Clarabel solves ``min 1/2 z'Pz + q'z  s.t.  Az + s = b, s in K``.

Variable layout: ``z = [vec(X) (n, N+1) column-major, vec(U) (m, N), vec(S) (nb, N),
e (N+1)]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from ccdmpc.linearization.linearize import LinearModel
from ccdmpc.mpc.problem import CentralizedMPC


@dataclass(frozen=True)
class DirectSolution:
    """Solution of the directly assembled QP."""

    status: str
    objective: float
    inputs: np.ndarray  # (N, m)
    states: np.ndarray  # (N + 1, n)


def _sel(n_total: int, indices) -> sp.csr_matrix:
    indices = np.asarray(indices, dtype=int)
    return sp.csr_matrix((np.ones(indices.size), (np.arange(indices.size), indices)),
                         shape=(indices.size, n_total))


def solve_direct(mpc: CentralizedMPC, lin: LinearModel, x_now, u_last, reference, sinks,
                 tracking_weight: float) -> DirectSolution:
    """Assemble and solve the same QP as ``mpc.solve`` with Clarabel directly."""
    model, settings, spec = mpc.model, mpc.settings, mpc.spec
    n, m, N = model.n_states, model.n_inputs, settings.horizon
    nb = len(spec.bounds)
    nx, nu, ns, ne = n * (N + 1), m * N, nb * N, N + 1
    nz = nx + nu + ns + ne

    def xi(i, j):
        return j * n + i

    def ui(k, j):
        return nx + j * m + k

    def si(b, j):
        return nx + nu + j * nb + b

    def ei(j):
        return nx + nu + ns + j

    r = mpc.row_scaling(lin)
    A_hat = sp.csr_matrix(sp.diags(r) @ lin.A)
    B_hat = sp.csr_matrix(sp.diags(r) @ lin.B)
    offsets = r[:, None] * ((lin.V @ np.asarray(sinks, float).T) + lin.W[:, None])
    E = np.zeros(n)
    E[mpc.dyn] = 1.0

    eq_rows, eq_b = [], []
    # dynamics: E*(x_{j+1} - x_j) - A_hat x_j - B_hat u_j = D_j
    for j in range(N):
        block = sp.lil_matrix((n, nz))
        cols_next = [xi(i, j + 1) for i in range(n)]
        cols_now = [xi(i, j) for i in range(n)]
        block[:, cols_next] = sp.diags(E)
        block[:, cols_now] = -sp.diags(E) - A_hat
        block[:, [ui(k, j) for k in range(m)]] = -B_hat
        eq_rows.append(block.tocsr())
        eq_b.append(offsets[:, j])
    # initial dynamic states
    eq_rows.append(_sel(nz, [xi(i, 0) for i in mpc.dyn]))
    eq_b.append(np.asarray(x_now, float)[mpc.dyn])
    # terminal algebraic condition
    if mpc.alg.size:
        eq_rows.append(_sel(nz, [xi(i, N) for i in mpc.alg])
                       - _sel(nz, [xi(i, N - 1) for i in mpc.alg]))
        eq_b.append(np.zeros(mpc.alg.size))
    # input ties u = offset + slope x
    for k, tie in enumerate(spec.ties):
        for j in range(N):
            row = sp.lil_matrix((1, nz))
            row[0, ui(mpc.tie_inputs[k], j)] = 1.0
            row[0, xi(mpc.tie_states[k], j)] = -tie.slope
            eq_rows.append(row.tocsr())
            eq_b.append(np.array([tie.offset]))
    # tracking error e_j = x_track,j - ref_j
    for j in range(N + 1):
        row = sp.lil_matrix((1, nz))
        row[0, ei(j)] = 1.0
        row[0, xi(mpc.track, j)] = -1.0
        eq_rows.append(row.tocsr())
        eq_b.append(np.array([-reference[j]]))
    A_eq = sp.vstack(eq_rows).tocsc()
    b_eq = np.concatenate(eq_b)

    ineq_rows, ineq_b = [], []  # G z <= h
    lo, hi = mpc.input_bounds(np.asarray(u_last, float))
    for k in mpc.free_inputs:
        for j in range(N):
            ineq_rows.append(_sel(nz, [ui(k, j)]))
            ineq_b.append([hi[k]])
            ineq_rows.append(-_sel(nz, [ui(k, j)]))
            ineq_b.append([-lo[k]])
    for b, bound in enumerate(spec.bounds):
        for j in range(N):
            x_col, s_col = xi(mpc.bound_states[b], j + 1), si(b, j)
            ineq_rows.append(sp.csr_matrix(([-1.0, -1.0], ([0, 0], [x_col, s_col])),
                                           shape=(1, nz)))
            ineq_b.append([-bound.lower])
            ineq_rows.append(sp.csr_matrix(([1.0, -1.0], ([0, 0], [x_col, s_col])),
                                           shape=(1, nz)))
            ineq_b.append([bound.upper])
            ineq_rows.append(-_sel(nz, [s_col]))
            ineq_b.append([0.0])
    G = sp.vstack(ineq_rows).tocsc() if ineq_rows else sp.csc_matrix((0, nz))
    h = np.concatenate([np.asarray(v, float) for v in ineq_b]) if ineq_b else np.zeros(0)

    # objective: weight*||e||^2 + sum w_b ||S_b||^2 + rho ||(U - U_prev)/range||^2
    P = sp.lil_matrix((nz, nz))
    q = np.zeros(nz)
    for j in range(N + 1):
        P[ei(j), ei(j)] += 2.0 * tracking_weight
    for b, bound in enumerate(spec.bounds):
        for j in range(N):
            P[si(b, j), si(b, j)] += 2.0 * bound.weight
    rho = settings.input_change_weight
    if rho > 0 and m:
        scale = 1.0 / mpc.input_range
        for k in range(m):
            w = 2.0 * rho * scale[k] ** 2
            for j in range(N):
                P[ui(k, j), ui(k, j)] += w
                if j == 0:
                    q[ui(k, j)] += -w * u_last[k]
                else:
                    P[ui(k, j - 1), ui(k, j - 1)] += w
                    P[ui(k, j), ui(k, j - 1)] -= w
                    P[ui(k, j - 1), ui(k, j)] -= w
    for r_idx, reg in zip(mpc.regulated, spec.regulated, strict=True):
        for j in range(N + 1):
            col = xi(r_idx, j)
            P[col, col] += 2.0 * reg.weight
            q[col] += -2.0 * reg.weight * reg.reference
    constant_reg = sum(reg.weight * reg.reference ** 2 * (N + 1) for reg in spec.regulated)
    constant = rho * float(np.sum((np.asarray(u_last) / mpc.input_range) ** 2)) if rho else 0.0
    effort = settings.input_effort_weight
    if effort > 0:
        for k in np.flatnonzero(mpc.effort > 0):
            w = 2.0 * effort * mpc.effort[k] / mpc.input_range[k] ** 2
            for j in range(N):
                P[ui(k, j), ui(k, j)] += w
                q[ui(k, j)] += -w * model.input_lower[k]
            constant += N * effort * mpc.effort[k] * (model.input_lower[k]
                                                      / mpc.input_range[k]) ** 2

    A_all = sp.vstack([A_eq, G]).tocsc()
    b_all = np.concatenate([b_eq, h])
    cones = [clarabel.ZeroConeT(A_eq.shape[0])]
    if G.shape[0]:
        cones.append(clarabel.NonnegativeConeT(G.shape[0]))
    settings_c = clarabel.DefaultSettings()
    settings_c.verbose = False
    solver = clarabel.DefaultSolver(sp.triu(P.tocsc()).tocsc(), q, A_all, b_all, cones,
                                    settings_c)
    sol = solver.solve()
    z = np.array(sol.x)
    X = z[:nx].reshape(N + 1, n)
    U = z[nx:nx + nu].reshape(N, m)
    return DirectSolution(str(sol.status), float(sol.obj_val) + constant + constant_reg, U, X)
