# A fork of code of SciPy 1.17 (scipy/integrate/_ivp/bdf.py: the arithmetic of its step).
# SciPy's licence:
#
# Copyright (c) 2001-2002 Enthought, Inc. 2003, SciPy Developers.
# All rights reserved.
#
# Redistribution and use in source and binary forms, with or without
# modification, are permitted provided that the following conditions
# are met:
#
# 1. Redistributions of source code must retain the above copyright
#    notice, this list of conditions and the following disclaimer.
#
# 2. Redistributions in binary form must reproduce the above
#    copyright notice, this list of conditions and the following
#    disclaimer in the documentation and/or other materials provided
#    with the distribution.
#
# 3. Neither the name of the copyright holder nor the names of its
#    contributors may be used to endorse or promote products derived
#    from this software without specific prior written permission.
#
# THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS
# "AS IS" AND ANY EXPRESS OR IMPLIED WARRANTIES, INCLUDING, BUT NOT
# LIMITED TO, THE IMPLIED WARRANTIES OF MERCHANTABILITY AND FITNESS FOR
# A PARTICULAR PURPOSE ARE DISCLAIMED. IN NO EVENT SHALL THE COPYRIGHT
# OWNER OR CONTRIBUTORS BE LIABLE FOR ANY DIRECT, INDIRECT, INCIDENTAL,
# SPECIAL, EXEMPLARY, OR CONSEQUENTIAL DAMAGES (INCLUDING, BUT NOT
# LIMITED TO, PROCUREMENT OF SUBSTITUTE GOODS OR SERVICES; LOSS OF USE,
# DATA, OR PROFITS; OR BUSINESS INTERRUPTION) HOWEVER CAUSED AND ON ANY
# THEORY OF LIABILITY, WHETHER IN CONTRACT, STRICT LIABILITY, OR TORT
# (INCLUDING NEGLIGENCE OR OTHERWISE) ARISING IN ANY WAY OUT OF THE USE
# OF THIS SOFTWARE, EVEN IF ADVISED OF THE POSSIBILITY OF SUCH DAMAGE.

"""The numba kernels of scipy's BDF step: scipy 1.17's ``_step_impl``,
``solve_bdf_system``, ``compute_R``, ``change_D`` and ``BdfDenseOutput`` arithmetic, used by
:func:`ccdmpc.integrate.scipy_bdf_fork.steps.step_hold`.

Each kernel is one piece of scipy's array arithmetic, written as loops; ``I - c J`` is
factorized by :mod:`ccdmpc.model.sparse_lu` (``getrf``'s pivoting, structural zeros
skipped). Results agree with scipy's to rounding (sums are taken in another order than
BLAS takes them).
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.integrate._ivp.bdf import MAX_ORDER, NEWTON_MAXITER

from ccdmpc.model.sparse_lu import solve_factored

CONTINUE, CONVERGED, DIVERGED, NOT_FINITE = 0, 1, 2, 3


@numba.njit(cache=True, nogil=True)
def norm(x):
    s = 0.0
    for v in x:
        s += v * v
    return np.sqrt(s) / np.sqrt(x.size)


@numba.njit(cache=True, nogil=True)
def compute_R(order, factor):
    """``compute_R``: the matrix that changes the differences array."""
    k = order + 1
    M = np.zeros((k, k))
    for j in range(k):
        M[0, j] = 1.0
    for i in range(1, k):
        for j in range(1, k):
            M[i, j] = (i - 1 - factor * j) / i
    for i in range(1, k):
        for j in range(k):
            M[i, j] *= M[i - 1, j]
    return M


@numba.njit(cache=True, nogil=True)
def change_D(D, order, factor):
    """``change_D``: rescale the differences ``D`` to a step ``factor`` times larger."""
    k = order + 1
    R = compute_R(order, factor)
    U = compute_R(order, 1.0)
    RU = np.zeros((k, k))
    for i in range(k):
        for m in range(k):
            for j in range(k):
                RU[i, j] += R[i, m] * U[m, j]
    n = D.shape[1]
    new = np.zeros((k, n))
    for i in range(k):
        for m in range(k):
            w = RU[m, i]
            if w != 0.0:
                for q in range(n):
                    new[i, q] += w * D[m, q]
    D[:k] = new


@numba.njit(cache=True, nogil=True)
def predict(D, order, gamma, alpha, atol, rtol, y_predict, scale, psi):
    n = D.shape[1]
    for q in range(n):
        s = 0.0
        for i in range(order + 1):
            s += D[i, q]
        y_predict[q] = s
        scale[q] = atol[q] + rtol * abs(s)
        p = 0.0
        for i in range(1, order + 1):
            p += D[i, q] * gamma[i]
        psi[q] = p / alpha[order]


@numba.njit(cache=True, nogil=True)
def newton_iteration(lu_ints, lu_vals, f, c, psi, d, y, scale, tol, dy_norm_old, k, dy):
    """One iteration of ``solve_bdf_system``; returns its outcome and ``dy_norm``."""
    n = y.size
    for q in range(n):
        if not np.isfinite(f[q]):
            return NOT_FINITE, 0.0
    for q in range(n):
        dy[q] = c * f[q] - psi[q] - d[q]
    solve_factored(lu_ints, lu_vals, dy)
    s = 0.0
    for q in range(n):
        v = dy[q] / scale[q]
        s += v * v
    dy_norm = np.sqrt(s) / np.sqrt(n)
    has_rate = dy_norm_old >= 0.0
    rate = dy_norm / dy_norm_old if has_rate else 0.0
    if has_rate and (rate >= 1.0 or rate ** (NEWTON_MAXITER - k) / (1.0 - rate) * dy_norm
                     > tol):
        return DIVERGED, dy_norm
    for q in range(n):
        y[q] += dy[q]
        d[q] += dy[q]
    if dy_norm == 0.0 or (has_rate and rate / (1.0 - rate) * dy_norm < tol):
        return CONVERGED, dy_norm
    return CONTINUE, dy_norm


@numba.njit(cache=True, nogil=True)
def scaled_error_norm(d, y_new, atol, rtol, error_const, scale):
    n = d.size
    s = 0.0
    for q in range(n):
        scale[q] = atol[q] + rtol * abs(y_new[q])
        v = error_const * d[q] / scale[q]
        s += v * v
    return np.sqrt(s) / np.sqrt(n)


@numba.njit(cache=True, nogil=True)
def accept(D, d, order, error_const, scale, want_norms):
    """Update the differences with the accepted step; the neighbouring orders' error
    norms (``inf`` where undefined) when ``want_norms``."""
    D[order + 2] = d - D[order + 1]
    D[order + 1] = d
    for i in range(order, -1, -1):
        D[i] += D[i + 1]
    m = p = np.inf
    if want_norms:
        if order > 1:
            m = norm(error_const[order - 1] * D[order] / scale)
        if order < MAX_ORDER:
            p = norm(error_const[order + 1] * D[order + 2] / scale)
    return m, p


@numba.njit(cache=True, nogil=True)
def interpolate(D, order, t, h, times, out):
    """BDF's dense output (``BdfDenseOutput``) at ``times``, rows of ``out``."""
    n = D.shape[1]
    for r in range(times.size):
        p = 1.0
        for q in range(n):
            out[r, q] = D[0, q]
        for i in range(order):
            p *= (times[r] - (t - h * i)) / (h * (1 + i))
            for q in range(n):
                out[r, q] += D[i + 1, q] * p
