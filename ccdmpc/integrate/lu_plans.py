"""BDF's Newton-matrix factorizations with their structure reused (numba).

:func:`factor_newton_matrix` scans its dense work array for each column's pivot and for
the nonzeros of each pivot row and column: about 16 of its 22 us
for the vehicle (89 x 89, 278 nonzeros, 755 after fill-in), the arithmetic being a few
thousand flops. A **plan** is the symbolic elimination of one nonzero pattern of ``J``
under one pivot sequence: per step, the rows that may hold the pivot and the pivot
row's and column's entries that may be nonzero, and the factors' structure. With a plan
the elimination visits only those entries, tests them as the dense code does and updates
each entry in the same order, so the factors are the same bit for bit (zeros may differ
in sign, which no later operation or test sees).

The pivots are still chosen from the values at every step. When they leave the plan at a
step, the elimination carries on with another plan of the same pattern that agrees up
to that step, or densely from there; afterwards the new pivot sequence becomes a plan
(the least recently used one is replaced). Over UDDS the vehicle's Jacobian had two
patterns and its factorizations about two dozen pivot sequences.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ccdmpc.model.sparse_lu import eliminate_from, factor_in_place, pack_factors, swap_rows

#: Plans kept per plant (pattern x pivot sequence).
SLOTS = 32


@numba.njit(cache=True, nogil=True, inline="always")
def newton_matrix_into(J, c, W):
    """``W = I - c J``."""
    n = J.shape[0]
    for i in range(n):
        for j in range(n):
            W[i, j] = -c * J[i, j]
        W[i, i] += 1.0


@numba.njit(cache=True, nogil=True)
def factor_newton_matrix(J, c):
    """``(ints, vals)``: the factors of ``I - c J`` by the dense elimination, scanning for
    every pivot and nonzero (:func:`ccdmpc.model.sparse_lu.factor_in_place`)."""
    n = J.shape[0]
    W = np.empty((n, n))
    newton_matrix_into(J, c, W)
    piv = np.empty(n, dtype=np.int64)
    factor_in_place(W, piv)
    return pack_factors(W, piv)


class Plans(NamedTuple):
    """The plans kept for one plant, with the current ``J``'s pattern.

    Per slot: the pattern's hash and entries, the pivot sequence, when it was last used
    (0: empty) and a pattern id shared by the plans of one pattern; per step of a slot
    (CSR rows): the candidate pivot rows (``cand``), the pivot row's columns (``cols``)
    and the column's rows (``rows``) that may be nonzero; per row: the factors'
    structure (``l``, ``u``). ``clock`` = [use counter, pattern ids given]; ``work`` the
    elimination's work array; ``current`` = ``[hash, slots of the current pattern...]``
    (:func:`set_pattern`).
    """

    hashes: np.ndarray
    patterns: np.ndarray
    pivots: np.ndarray
    used: np.ndarray
    clock: np.ndarray
    cand_ptr: np.ndarray
    cand_idx: np.ndarray
    cols_ptr: np.ndarray
    cols_idx: np.ndarray
    rows_ptr: np.ndarray
    rows_idx: np.ndarray
    l_ptr: np.ndarray
    l_idx: np.ndarray
    u_ptr: np.ndarray
    u_idx: np.ndarray
    work: np.ndarray
    current: np.ndarray
    pattern_ids: np.ndarray


def new_plans(n: int, slots: int = SLOTS) -> Plans:
    """Empty plans for ``n`` x ``n`` matrices (``slots`` of them; 0: always dense)."""
    size = max(n * n, 1)
    csr = [a for _ in range(5) for a in (np.zeros((slots, n + 1), np.int32),
                                         np.zeros((slots, size), np.int32))]
    return Plans(np.zeros(slots, np.int64), np.zeros((slots, n, n), np.uint8),
                 np.zeros((slots, n), np.int64), np.zeros(slots, np.int64),
                 np.zeros(2, np.int64), *csr, np.zeros((n, n)),
                 np.full(slots + 1, -1, np.int64), np.zeros(slots, np.int64))


@numba.njit(cache=True, nogil=True)
def _pattern_hash(J):
    h = np.uint64(1469598103934665603)
    n = J.shape[0]
    for i in range(n):
        for j in range(n):
            if J[i, j] != 0.0 or i == j:
                h = (h ^ np.uint64(i * n + j + 1)) * np.uint64(1099511628211)
    return np.int64(h & np.uint64(0x7FFFFFFFFFFFFFFF))


@numba.njit(cache=True, nogil=True)
def _same_pattern(J, pattern):
    n = J.shape[0]
    for i in range(n):
        for j in range(n):
            if ((J[i, j] != 0.0 or i == j) and pattern[i, j] == 0) or \
                    (J[i, j] == 0.0 and i != j and pattern[i, j] != 0):
                return False
    return True


@numba.njit(cache=True, nogil=True)
def set_pattern(J, plans):
    """Record ``J``'s pattern as the current one: its hash and the plans made for it."""
    hashes, patterns, used = plans.hashes, plans.patterns, plans.used
    current, ids = plans.current, plans.pattern_ids
    h = _pattern_hash(J)
    current[:] = -1
    current[0] = h
    m = 1
    same_id, other_id = -1, -1  # one exact comparison per stored pattern, not per plan
    for s in range(hashes.size):
        if used[s] == 0 or hashes[s] != h or ids[s] == other_id:
            continue
        if ids[s] != same_id:
            if not _same_pattern(J, patterns[s]):
                other_id = ids[s]
                continue
            same_id = ids[s]
        current[m] = s
        m += 1


@numba.njit(cache=True, nogil=True)
def _build(J, piv, plans):
    """Make the plan of the current pattern and ``piv`` (replacing the least recently used
    one)."""
    hashes, patterns, pivots = plans.hashes, plans.patterns, plans.pivots
    used, clock = plans.used, plans.clock
    cand_ptr, cand_idx = plans.cand_ptr, plans.cand_idx
    cols_ptr, cols_idx = plans.cols_ptr, plans.cols_idx
    rows_ptr, rows_idx, l_ptr, l_idx = plans.rows_ptr, plans.rows_idx, plans.l_ptr, plans.l_idx
    u_ptr, u_idx, current = plans.u_ptr, plans.u_idx, plans.current
    n = J.shape[0]
    if used.size == 0:  # no plans kept
        return
    s = 0
    for t in range(used.size):
        if used[t] < used[s]:
            s = t
    S = np.zeros((n, n), np.uint8)
    for i in range(n):
        for j in range(n):
            if J[i, j] != 0.0 or i == j:
                S[i, j] = 1
    patterns[s] = S
    hashes[s] = current[0]
    pivots[s] = piv
    same = -1  # another plan of this pattern gives its id
    for m in range(1, current.size):
        if current[m] >= 0 and current[m] != s:
            same = current[m]
            break
    if same >= 0:
        plans.pattern_ids[s] = plans.pattern_ids[same]
    else:
        clock[1] += 1
        plans.pattern_ids[s] = clock[1]
    nc = nr = nq = 0
    for k in range(n):
        cand_ptr[s, k] = nc
        for i in range(k + 1, n):
            if S[i, k]:
                cand_idx[s, nc] = i
                nc += 1
        p = piv[k]
        if p != k:
            for j in range(n):
                S[k, j], S[p, j] = S[p, j], S[k, j]
        cols_ptr[s, k] = nq
        for j in range(k + 1, n):
            if S[k, j]:
                cols_idx[s, nq] = j
                nq += 1
        rows_ptr[s, k] = nr
        for i in range(k + 1, n):
            if S[i, k]:
                rows_idx[s, nr] = i
                nr += 1
                for q in range(cols_ptr[s, k], nq):
                    S[i, cols_idx[s, q]] = 1
    cand_ptr[s, n], cols_ptr[s, n], rows_ptr[s, n] = nc, nq, nr
    nl = nu = 0
    for i in range(n):
        l_ptr[s, i], u_ptr[s, i] = nl, nu
        for j in range(i):
            if S[i, j]:
                l_idx[s, nl] = j
                nl += 1
        for j in range(i + 1, n):
            if S[i, j]:
                u_idx[s, nu] = j
                nu += 1
    l_ptr[s, n], u_ptr[s, n] = nl, nu
    clock[0] += 1
    used[s] = clock[0]
    # the current pattern's plans now include this one
    for m in range(1, current.size):
        if current[m] == s:
            return
        if current[m] < 0:
            current[m] = s
            return


@numba.njit(cache=True, nogil=True)
def _agreeing(plans, s, k, p):
    """Another plan of the current pattern with ``s``'s pivots before step ``k`` and ``p``
    at it, or -1."""
    pivots, current = plans.pivots, plans.current
    for m in range(1, current.size):
        t = current[m]
        if t < 0:
            break
        if t == s or pivots[t, k] != p:
            continue
        same = True
        for q in range(k):
            if pivots[t, q] != pivots[s, q]:
                same = False
                break
        if same:
            return t
    return -1


@numba.njit(cache=True, nogil=True)
def factor_planned(J, c, plans):
    """``(ints, vals)`` of ``I - c J``, equal to :func:`factor_newton_matrix`'s, with the
    plans of ``J``'s pattern (:func:`set_pattern` must have seen this ``J``)."""
    used, clock, current, W = plans.used, plans.clock, plans.current, plans.work
    cand_ptr, cand_idx = plans.cand_ptr, plans.cand_idx
    cols_ptr, cols_idx = plans.cols_ptr, plans.cols_idx
    rows_ptr, rows_idx, pivots = plans.rows_ptr, plans.rows_idx, plans.pivots
    n = J.shape[0]
    newton_matrix_into(J, c, W)
    s = current[1] if current.size > 1 else -1  # the most recently used plan first
    for m in range(2, current.size):
        t = current[m]
        if t < 0:
            break
        if used[t] > used[s]:
            s = t
    piv = np.empty(n, dtype=np.int64)
    cols = np.empty(n, dtype=np.int64)
    k = 0
    while s >= 0 and k < n:
        p = k
        best = abs(W[k, k])
        for e in range(cand_ptr[s, k], cand_ptr[s, k + 1]):
            i = cand_idx[s, e]
            v = abs(W[i, k])
            if v > best:
                best = v
                p = i
        if p != pivots[s, k]:
            s = _agreeing(plans, s, k, p)
            if s < 0:
                break
        piv[k] = p
        if p != k:
            swap_rows(W, k, p)
        d = W[k, k]
        if d != 0.0:
            m = 0
            for e in range(cols_ptr[s, k], cols_ptr[s, k + 1]):
                j = cols_idx[s, e]
                if W[k, j] != 0.0:
                    cols[m] = j
                    m += 1
            for e in range(rows_ptr[s, k], rows_ptr[s, k + 1]):
                i = rows_idx[s, e]
                if W[i, k] != 0.0:
                    f = W[i, k] / d
                    W[i, k] = f
                    for q in range(m):
                        W[i, cols[q]] -= f * W[k, cols[q]]
        k += 1
    if s >= 0:
        clock[0] += 1
        used[s] = clock[0]
        return _pack_planned(W, piv, plans, s)
    # no plan (left): the dense elimination from this step (its pivot search finds the
    # same pivot), then the pivot sequence becomes a plan
    eliminate_from(W, piv, k, cols)
    _build(J, piv, plans)
    return pack_factors(W, piv)


@numba.njit(cache=True, nogil=True)
def _pack_planned(W, piv, plans, s):
    """:func:`pack_factors` over the plan's structure (the same entries in the same
    order: the entries outside it are zero)."""
    l_ptr, l_idx, u_ptr, u_idx = plans.l_ptr, plans.l_idx, plans.u_ptr, plans.u_idx
    n = W.shape[0]
    ints = np.empty(2 * n + 2 + 2 * n * n, dtype=np.int64)
    vals = np.empty(2 * n * n + n)
    ints[:n] = piv
    lp, up = n, 2 * n + 1
    li, ui = 3 * n + 2, 3 * n + 2 + n * n
    nl = nu = 0
    ints[lp] = ints[up] = 0
    for i in range(n):
        for e in range(l_ptr[s, i], l_ptr[s, i + 1]):
            j = l_idx[s, e]
            if W[i, j] != 0.0:
                ints[li + nl] = j
                vals[nl] = W[i, j]
                nl += 1
        for e in range(u_ptr[s, i], u_ptr[s, i + 1]):
            j = u_idx[s, e]
            if W[i, j] != 0.0:
                ints[ui + nu] = j
                vals[n * n + nu] = W[i, j]
                nu += 1
        ints[lp + i + 1] = nl
        ints[up + i + 1] = nu
        vals[2 * n * n + i] = W[i, i]
    return ints, vals


__all__ = ["SLOTS", "Plans", "factor_planned", "new_plans", "set_pattern"]
