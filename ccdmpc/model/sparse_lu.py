"""LU factorization that skips structural zeros, with ``getrf``'s pivots (numba).

The plant's matrices are sparse: the algebraic block of its Jacobian, and BDF's Newton
matrix ``I - c J`` (296 nonzeros of 89 x 89 for the vehicle, its LU about 900), which BDF
factorizes whenever the step size or order changes (some twenty times a hold). Dense
LAPACK ``getrf`` does not use the sparsity; :func:`factor_in_place` runs the same
partial-pivoting elimination (the pivot of each column is the first entry of largest
magnitude, as ``getrf`` chooses) on a dense work array but updates only the nonzeros of
each pivot row, and :func:`pack_factors` keeps the factors' nonzeros row by row, so a solve
(:func:`solve_factored`) costs about the factors' nonzeros instead of ``n^2``.

The model's compiled kernels factorize the algebraic block with it
(:mod:`ccdmpc.model.compiled`); the integrator factorizes the Newton matrix with it, and
runs the same elimination without the scans, from the structure of earlier ones
(:mod:`ccdmpc.integrate.lu_plans`: the same factors).

Storage: ``ints = [piv (n) | l_ptr (n + 1) | u_ptr (n + 1) | l_idx (n^2) | u_idx (n^2)]``
and ``vals = [l_val (n^2) | u_val (n^2) | diagonal (n)]``.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def dense_pivot(W, k):
    """``getrf``'s pivot of column ``k``: the first row ``>= k`` of largest magnitude."""
    p = k
    best = abs(W[k, k])
    for i in range(k + 1, W.shape[0]):
        v = abs(W[i, k])
        if v > best:
            best = v
            p = i
    return p


@numba.njit(cache=True, nogil=True, inline="always")
def swap_rows(W, k, p):
    """Exchange rows ``k`` and ``p`` of ``W``."""
    for j in range(W.shape[1]):
        W[k, j], W[p, j] = W[p, j], W[k, j]


@numba.njit(cache=True, nogil=True, inline="always")
def dense_eliminate(W, k, d, cols):
    """Step ``k`` below the pivot ``d``: the multipliers into column ``k``, and each row
    with a nonzero there less its multiple of the pivot row's nonzeros (``cols`` scratch)."""
    n = W.shape[0]
    m = 0
    for j in range(k + 1, n):
        if W[k, j] != 0.0:
            cols[m] = j
            m += 1
    for i in range(k + 1, n):
        if W[i, k] != 0.0:
            f = W[i, k] / d
            W[i, k] = f
            for q in range(m):
                W[i, cols[q]] -= f * W[k, cols[q]]


@numba.njit(cache=True, nogil=True)
def factor_in_place(W, piv):
    """LU of ``W`` in place with partial pivoting, ``getrf``'s choices (the first entry of
    largest magnitude in each column; 0-based pivots into ``piv``), updating only the
    nonzeros of each pivot row and column."""
    eliminate_from(W, piv, 0, np.empty(W.shape[0], dtype=np.int64))


@numba.njit(cache=True, nogil=True)
def eliminate_from(W, piv, k0, cols):
    """Steps ``k0`` to the end of :func:`factor_in_place` (``cols`` scratch)."""
    for k in range(k0, W.shape[0]):
        p = dense_pivot(W, k)
        piv[k] = p
        if p != k:
            swap_rows(W, k, p)
        d = W[k, k]
        if d == 0.0:
            continue
        dense_eliminate(W, k, d, cols)


@numba.njit(cache=True, nogil=True)
def pack_factors(W, piv):
    """``(ints, vals)`` (the module text's layout) of a ``getrf`` factorization: ``W`` holds
    L's strict lower part and U (as ``scipy.linalg.lu_factor`` returns it), ``piv`` its
    0-based pivots. Only the nonzeros are kept, row by row."""
    n = W.shape[0]
    ints = np.empty(2 * n + 2 + 2 * n * n, dtype=np.int64)
    vals = np.empty(2 * n * n + n)
    ints[:n] = piv
    l_ptr = ints[n:2 * n + 1]
    u_ptr = ints[2 * n + 1:3 * n + 2]
    l_idx = ints[3 * n + 2:3 * n + 2 + n * n]
    u_idx = ints[3 * n + 2 + n * n:]
    l_val = vals[:n * n]
    u_val = vals[n * n:2 * n * n]
    diag = vals[2 * n * n:]
    nl = nu = 0
    l_ptr[0] = u_ptr[0] = 0
    for i in range(n):
        for j in range(i):
            if W[i, j] != 0.0:
                l_idx[nl] = j
                l_val[nl] = W[i, j]
                nl += 1
        for j in range(i + 1, n):
            if W[i, j] != 0.0:
                u_idx[nu] = j
                u_val[nu] = W[i, j]
                nu += 1
        l_ptr[i + 1] = nl
        u_ptr[i + 1] = nu
        diag[i] = W[i, i]
    return ints, vals


@numba.njit(cache=True, nogil=True, inline="always")
def solve_factored(ints, vals, b):
    """Solve ``A x = b`` in place with the factors of ``A`` (:func:`pack_factors`)."""
    n = b.size
    for i in range(n):
        p = ints[i]
        if p != i:
            b[i], b[p] = b[p], b[i]
    l0, u0 = n, 2 * n + 1
    li, ui = 3 * n + 2, 3 * n + 2 + n * n
    for i in range(n):
        s = b[i]
        for e in range(ints[l0 + i], ints[l0 + i + 1]):
            s -= vals[e] * b[ints[li + e]]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for e in range(ints[u0 + i], ints[u0 + i + 1]):
            s -= vals[n * n + e] * b[ints[ui + e]]
        b[i] = s / vals[2 * n * n + i]
