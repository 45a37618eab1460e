"""Compiled kernels of the plant's right-hand side, Jacobian and dense flows (numba).

One right-hand side of ``C(x) dx_d/dt = f(x)`` with the algebraic states eliminated is one
call of :func:`rhs_kernel`: the residual pass over the vertex-edge contributions
(:mod:`ccdmpc.model.contributions`), one Newton step on the algebraic states with the
factorization of their (input-dependent, state-independent) Jacobian, the residual pass
again with the acceptance test of :meth:`GraphModel.solve_algebraic`, and the division by
the capacitances. Only the nonlinear edge parameters stay in Python (they are the
problem's own functions); when the test fails the caller falls back to the Python Newton.

:func:`jacobian_kernel` assembles ``df/dx`` densely from the same contributions (each
contribution's polynomial gives its partials in ``t`` and ``h``), eliminates the
algebraic states by a Schur complement that skips structural zeros, and applies the
capacitances. :func:`full_states_and_flows` is the right-hand side's solve for many points
at once (the energy audit's nodes), with every edge flow there.

Structure arrays are packed (``ints``: rows, edges, tails, heads, inputs per contribution;
``floats``: sign and the six coefficients) to keep numba's per-call dispatch short.
"""

from __future__ import annotations

import numba
import numpy as np

from ccdmpc.model.sparse_lu import factor_in_place, pack_factors, solve_factored

#: Header of the per-hold index array: its sizes, then the dynamic and algebraic indices
#: and the algebraic factorization's pivots.
N_STATES, N_EDGES, N_INPUTS, N_ALGEBRAIC, N_ALGEBRAIC_CONTRIBUTIONS, HEADER = 0, 1, 2, 3, 4, 5


@numba.njit(cache=True, nogil=True, inline="always")
def _term_sum(floats, c, t, h):
    return (floats[c, 1] + floats[c, 2] * t + floats[c, 3] * h + floats[c, 4] * t * h
            + floats[c, 5] * t * t + floats[c, 6] * t * t * t)


@numba.njit(cache=True, nogil=True)
def _residual(z, u, a, ints, floats, first, last, f, scale):
    """Add contributions ``first .. last-1`` to ``f`` and (with ``scale``) their magnitudes.

    The same sum as ``residual_and_scale``, row by row in the same order. ``scale`` of
    size 0 skips the magnitudes.
    """
    with_scale = scale.size > 0
    for c in range(first, last):
        t = z[ints[2, c]]
        h = z[ints[3, c]]
        k = ints[4, c]
        weight = a[ints[1, c]] * (u[k] if k >= 0 else 1.0)
        t0 = floats[c, 1]
        t1 = floats[c, 2] * t
        t2 = floats[c, 3] * h
        t3 = floats[c, 4] * t * h
        t4 = floats[c, 5] * t * t
        t5 = floats[c, 6] * t * t * t
        r = ints[0, c]
        f[r] += floats[c, 0] * weight * (t0 + t1 + t2 + t3 + t4 + t5)
        if with_scale:
            scale[r] += abs(weight) * (abs(t0) + abs(t1) + abs(t2) + abs(t3) + abs(t4)
                                       + abs(t5))


@numba.njit(cache=True, nogil=True)
def _lu_solve(lu, piv, b):
    """Solve in place with a ``getrf`` factorization (0-based pivots, as ``lu_factor``)."""
    n = b.size
    for i in range(n):
        p = piv[i]
        if p != i:
            b[i], b[p] = b[p], b[i]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= lu[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= lu[i, j] * b[j]
        b[i] = s / lu[i, i]


@numba.njit(cache=True, nogil=True)
def _solve_point(z, u, a, ints, floats, alg, n_ac, lu, piv, tol, f, scale, step):
    """One Newton step on the algebraic entries of ``z`` (in place) and its acceptance.

    Contributions ``0 .. n_ac-1`` are those of the algebraic rows. On return ``f`` is the
    residual at the new point (every row), ``scale`` the algebraic rows' magnitudes.
    """
    f[:] = 0.0
    _residual(z, u, a, ints, floats, 0, n_ac, f, scale[:0])
    for i in range(alg.size):
        step[i] = f[alg[i]]
    _lu_solve(lu, piv, step)
    for i in range(alg.size):
        z[alg[i]] -= step[i]
    f[:] = 0.0
    scale[:] = 0.0
    _residual(z, u, a, ints, floats, 0, n_ac, f, scale)
    for i in range(alg.size):
        r = alg[i]
        if not abs(f[r]) <= tol * scale[r] + 1e-300:
            return False
    _residual(z, u, a, ints, floats, n_ac, ints.shape[1], f, scale[:0])
    return True


@numba.njit(cache=True, nogil=True)
def rhs_kernel(xd, z, P, idx, ints, floats, tol, work, dx):
    """``dx_d/dt`` at the dynamic states ``xd``; ``z = [x, x_s]`` holds the algebraic
    guess (solved in place).

    ``P`` packs this hold's ``psi * alpha`` per edge, capacitances per state, inputs and
    the algebraic LU (row-major); ``idx`` the sizes (``HEADER``), the dynamic and algebraic
    indices and the pivots. ``work`` (``3 n_states``) returns ``f`` in its first third.
    Returns False when the one-step solve fails its acceptance test (``dx`` unwritten).
    """
    n, ne, nu, na = idx[N_STATES], idx[N_EDGES], idx[N_INPUTS], idx[N_ALGEBRAIC]
    nd = n - na
    dyn = idx[HEADER:HEADER + nd]
    alg = idx[HEADER + nd:HEADER + n]
    piv = idx[HEADER + n:HEADER + n + na]
    a = P[:ne]
    c = P[ne:ne + n]
    u = P[ne + n:ne + n + nu]
    lu = P[ne + n + nu:ne + n + nu + na * na].reshape((na, na))
    for i in range(nd):
        z[dyn[i]] = xd[i]
    f = work[:n]
    scale = work[n:2 * n]
    step = work[2 * n:2 * n + na]
    if not _solve_point(z, u, a, ints, floats, alg, idx[N_ALGEBRAIC_CONTRIBUTIONS], lu, piv,
                        tol, f, scale, step):
        return False
    for i in range(nd):
        dx[i] = f[dyn[i]] / c[dyn[i]]
    return True


@numba.njit(cache=True, nogil=True, inline="always")
def _weight(floats, a, u, ints, k):
    """Contribution ``k``'s sign times its edge's ``psi * alpha`` times its input (if any)."""
    inp = ints[4, k]
    return floats[k, 0] * a[ints[1, k]] * (u[inp] if inp >= 0 else 1.0)


@numba.njit(cache=True, nogil=True, inline="always")
def _partials(floats, k, t, h):
    """The partials of contribution ``k``'s polynomial in its tail ``t`` and head ``h``."""
    return (floats[k, 2] + floats[k, 4] * h + 2.0 * floats[k, 5] * t
            + 3.0 * floats[k, 6] * t * t, floats[k, 3] + floats[k, 4] * t)


@numba.njit(cache=True, nogil=True)
def algebraic_jacobian(z, u, a, ints, floats, n_ac, alg_pos, out):
    """``df_a/dx_a`` at ``z`` into ``out`` (``alg_pos``: a state's algebraic position or -1;
    contributions ``0 .. n_ac-1`` are the algebraic rows')."""
    out[:, :] = 0.0
    n = alg_pos.size
    for k in range(n_ac):
        r = alg_pos[ints[0, k]]
        tail, head = ints[2, k], ints[3, k]
        w = _weight(floats, a, u, ints, k)
        d_tail, d_head = _partials(floats, k, z[tail], z[head])
        if tail < n and alg_pos[tail] >= 0:
            out[r, alg_pos[tail]] += w * d_tail
        if head < n and alg_pos[head] >= 0:
            out[r, alg_pos[head]] += w * d_head


@numba.njit(cache=True, nogil=True)
def jacobian_kernel(z, u, a, c, dc, f, ints, floats, g_rows, g_cols, g_contrib, g_values,
                    dyn, alg, ad_columns, da_rows, da_cols, jx, out):
    """Dense ``d(dx_d/dt)/dx_d`` at the consistent ``z`` with residual ``f``.

    ``g_*``: the nonlinear edge parameters' terms, ``g_values[k]`` being ``psi_j`` times
    the parameter's partial in state ``g_cols[k]``, for contribution ``g_contrib[k]`` of
    row ``g_rows[k]``. ``ad_columns``: the dynamic states (positions) with a structural
    entry in an algebraic row; ``da_rows``, ``da_cols``: positions of the structural
    entries of the dynamic rows in the algebraic columns. ``jx`` is ``(n, n)`` scratch,
    zero outside the structure (only structural entries are reset); ``out`` is
    ``(n_d, n_d)``. Returns False when an input term, a capacitance or a solve is not
    finite or the algebraic block is singular.
    """
    n = jx.shape[0]
    m = ints.shape[1]
    for k in range(m):
        r = ints[0, k]
        if ints[2, k] < n:
            jx[r, ints[2, k]] = 0.0
        if ints[3, k] < n:
            jx[r, ints[3, k]] = 0.0
    for q in range(g_rows.size):
        jx[g_rows[q], g_cols[q]] = 0.0
    total = 0.0  # of every assembled term: not finite when one is not
    for k in range(m):
        r, tail, head = ints[0, k], ints[2, k], ints[3, k]
        w = _weight(floats, a, u, ints, k)
        d_tail, d_head = _partials(floats, k, z[tail], z[head])
        if tail < n:
            v = w * d_tail
            jx[r, tail] += v
            total += v
        if head < n:
            v = w * d_head
            jx[r, head] += v
            total += v
    for q in range(g_rows.size):
        k = g_contrib[q]
        inp = ints[4, k]
        p = _term_sum(floats, k, z[ints[2, k]], z[ints[3, k]])
        v = floats[k, 0] * (u[inp] if inp >= 0 else 1.0) * p * g_values[q]
        jx[g_rows[q], g_cols[q]] += v
        total += v
    nd, na = dyn.size, alg.size
    # rows scaled by 1 / c as they are gathered (the Schur terms below are scaled alike)
    inv = np.empty(nd)
    finite = np.isfinite(total)
    for i in range(nd):
        inv[i] = 1.0 / c[dyn[i]]
        finite = finite and np.isfinite(inv[i]) and np.isfinite(f[dyn[i]] * dc[dyn[i]])
        row = dyn[i]
        for j in range(nd):
            out[i, j] = jx[row, dyn[j]] * inv[i]
    if na:
        aa = np.empty((na, na))
        for i in range(na):
            for j in range(na):
                aa[i, j] = jx[alg[i], alg[j]]
        piv = np.empty(na, dtype=np.int64)
        factor_in_place(aa, piv)
        # the factors' nonzeros, row by row (the algebraic block is very sparse)
        lu_ints, lu_vals = pack_factors(aa, piv)
        for i in range(na):
            finite = finite and aa[i, i] != 0.0
        if not finite:
            return False
        da_val = np.empty(da_rows.size)
        for e in range(da_rows.size):
            da_val[e] = jx[dyn[da_rows[e]], alg[da_cols[e]]] * inv[da_rows[e]]
        col = np.empty(na)
        for q in range(ad_columns.size):
            j = ad_columns[q]
            for i in range(na):
                col[i] = jx[alg[i], dyn[j]]
            solve_factored(lu_ints, lu_vals, col)
            for i in range(na):
                finite = finite and np.isfinite(col[i])
            for e in range(da_rows.size):
                out[da_rows[e], j] -= da_val[e] * col[da_cols[e]]
    for i in range(nd):
        out[i, i] -= f[dyn[i]] * inv[i] * dc[dyn[i]] * inv[i]
    return finite


@numba.njit(cache=True, nogil=True)
def full_states_and_flows(Z, u, A, ints, floats, alg, n_ac, lu_ints, lu_vals, tol, e_tails,
                          e_heads, e_inputs, e_coef, n_states, flows):
    """Solve the algebraic entries of each row of ``Z`` in place and fill its edge flows.

    ``A[k]`` holds ``psi * alpha`` at point ``k``; the factorization comes packed by
    :func:`ccdmpc.model.sparse_lu.pack_factors`. The same one-step solve and acceptance test as
    :func:`rhs_kernel` (the dynamic rows' residual is not needed here). Returns a mask of
    the rows that passed (the others are left to the caller).
    """
    ok = np.zeros(Z.shape[0], dtype=np.bool_)
    f = np.zeros(n_states)
    scale = np.zeros(n_states)
    step = np.empty(alg.size)
    for p in range(Z.shape[0]):
        z = Z[p]
        a = A[p]
        for i in range(alg.size):
            f[alg[i]] = 0.0
        _residual(z, u, a, ints, floats, 0, n_ac, f, scale[:0])
        for i in range(alg.size):
            step[i] = f[alg[i]]
        solve_factored(lu_ints, lu_vals, step)
        for i in range(alg.size):
            z[alg[i]] -= step[i]
            f[alg[i]] = 0.0
            scale[alg[i]] = 0.0
        _residual(z, u, a, ints, floats, 0, n_ac, f, scale)
        good = True
        for i in range(alg.size):
            r = alg[i]
            if not abs(f[r]) <= tol * scale[r] + 1e-300:
                good = False
        if not good:
            continue
        ok[p] = True
        for j in range(e_tails.size):
            t = z[e_tails[j]]
            h = z[e_heads[j]]
            k = e_inputs[j]
            weight = a[j] * (u[k] if k >= 0 else 1.0)
            flows[p, j] = weight * (e_coef[j, 0] + e_coef[j, 1] * t + e_coef[j, 2] * h
                                    + e_coef[j, 3] * t * h + e_coef[j, 4] * t * t
                                    + e_coef[j, 5] * t * t * t)
    return ok
