# A fork of code of SciPy 1.17 (scipy/integrate/_ivp/bdf.py: its step's control flow).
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

"""scipy's BDF step loop over one hold, compiled.

:func:`step_hold` is scipy 1.17's ``BDF._step_impl`` control flow line by line
(step-size and order selection, Newton iterations, Jacobian and LU reuse, the error
estimate, the dense output at the sample times) as one numba function, with
``solve_bdf_system`` as :func:`_solve_system`. It calls back into ccdmpc for the
right-hand side and the Jacobian (:mod:`ccdmpc.integrate.bdf_callbacks`) and factorizes the
Newton matrix by :mod:`ccdmpc.integrate.lu_plans`; :func:`ccdmpc.integrate.bdf_steps.run_steps`
runs it from a :class:`~ccdmpc.integrate.scipy_bdf_fork.start.BDFStart`.

Run as Python around the same kernels, this loop cost some 5 to 8 us a step, about 10 % of
a hold; compiled, the steps, states and counts came out bit-identical over the 120 holds
compared. Against scipy's own BDF the results agree to rounding, since the
kernels (:mod:`ccdmpc.integrate.scipy_bdf_fork.kernels`) sum in another order than BLAS
(``tests/test_compiled_plant.py``).
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.integrate._ivp.bdf import MAX_FACTOR, MIN_FACTOR, NEWTON_MAXITER

from ccdmpc.integrate.bdf_callbacks import call_jac, call_rhs
from ccdmpc.integrate.lu_plans import factor_planned, set_pattern
from ccdmpc.integrate.scipy_bdf_fork.kernels import (
    CONVERGED,
    DIVERGED,
    NOT_FINITE,
    accept,
    change_D,
    interpolate,
    newton_iteration,
    predict,
    scaled_error_norm,
)

#: Outcome codes of :func:`step_hold`.
OK, TOO_SMALL_STEP, TOO_MANY_STEPS = 0, 1, 2


@numba.njit(cache=True)
def _solve_system(t_new, y_predict, c, psi, lu_ints, lu_vals, scale, newton_tol, dy, counts,
                  kernel, use_kernel):
    """``solve_bdf_system``: (converged, iterations, y, d); ``counts[0]`` counts rhs."""
    n = y_predict.size
    y = y_predict.copy()
    d = np.zeros(n)
    dy_norm_old = -1.0
    converged = False
    k = 0
    for k in range(NEWTON_MAXITER):
        f = call_rhs(t_new, y, kernel, use_kernel)
        counts[0] += 1
        code, dy_norm = newton_iteration(lu_ints, lu_vals, f, c, psi, d, y, scale,
                                          newton_tol, dy_norm_old, k, dy)
        if code == NOT_FINITE or code == DIVERGED:
            break
        if code == CONVERGED:
            converged = True
            break
        dy_norm_old = dy_norm
    return converged, k + 1, y, d


@numba.njit(cache=True)
def step_hold(t, t_bound, y, D, h_abs, order, n_equal_steps, J, rtol, atol, alpha, gamma,
              error_const, max_step, newton_tol, sample_times, samples, step_times,
              step_states, counts, kernel, use_kernel, plans):
    """Steps from ``t`` to ``t_bound`` (forwards); returns (code, steps taken).

    ``counts`` = [rhs, jacobians, LU factorizations]; ``step_times`` / ``step_states``
    are filled row by row (sized for the maximum number of steps: more is a failure).
    ``plans`` are the Newton matrix's factorization plans (:mod:`ccdmpc.integrate.lu_plans`),
    kept between holds; ``kernel`` is the hold's compiled right-hand side, evaluated in
    the loop when ``use_kernel`` (:func:`ccdmpc.integrate.bdf_callbacks.call_rhs`).
    """
    n = y.size
    set_pattern(J, plans)
    y_predict, scale, psi, dy = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    lu_ints = np.zeros(0, dtype=np.int64)
    lu_vals = np.zeros(0)
    have_lu = False
    k_sample = 0
    while k_sample < sample_times.size and sample_times[k_sample] <= t:
        samples[k_sample] = y
        k_sample += 1
    n_steps = 0
    while t < t_bound:  # scipy: status "running" until t reaches t_bound
        if n_steps >= step_times.size:
            return TOO_MANY_STEPS, n_steps
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs > max_step:
            change_D(D, order, max_step / h_abs)
            h_abs = max_step
            n_equal_steps = 0
        elif h_abs < min_step:
            change_D(D, order, min_step / h_abs)
            h_abs = min_step
            n_equal_steps = 0
        current_jac = False
        step_accepted = False
        y_new = y
        d = y
        n_iter = 1
        error_norm = 0.0
        safety = 0.0
        t_new = t
        while not step_accepted:
            if h_abs < min_step:
                return TOO_SMALL_STEP, n_steps
            h = h_abs
            t_new = t + h
            if t_new - t_bound > 0:
                t_new = t_bound
                change_D(D, order, abs(t_new - t) / h_abs)
                n_equal_steps = 0
                have_lu = False
            h = t_new - t
            h_abs = abs(h)
            predict(D, order, gamma, alpha, atol, rtol, y_predict, scale, psi)
            converged = False
            c = h / alpha[order]
            while not converged:
                if not have_lu:
                    counts[2] += 1
                    lu_ints, lu_vals = factor_planned(J, c, plans)
                    have_lu = True
                converged, n_iter, y_new, d = _solve_system(
                    t_new, y_predict, c, psi, lu_ints, lu_vals, scale, newton_tol, dy, counts,
                    kernel, use_kernel)
                if not converged:
                    if current_jac:
                        break
                    J = call_jac(t_new, y_predict)
                    set_pattern(J, plans)
                    counts[1] += 1
                    have_lu = False
                    current_jac = True
            if not converged:
                factor = 0.5
                h_abs *= factor
                change_D(D, order, factor)
                n_equal_steps = 0
                have_lu = False
                continue
            safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + n_iter)
            error_norm = scaled_error_norm(d, y_new, atol, rtol, error_const[order], scale)
            if error_norm > 1:
                factor = max(MIN_FACTOR, safety * error_norm ** (-1 / (order + 1)))
                h_abs *= factor
                change_D(D, order, factor)
                n_equal_steps = 0
            else:
                step_accepted = True
        n_equal_steps += 1
        t = t_new
        y = y_new
        want = n_equal_steps >= order + 1
        error_m_norm, error_p_norm = accept(D, d, order, error_const, scale, want)
        if want:
            norms = (error_m_norm, error_norm, error_p_norm)
            best = -1.0
            best_i = 0
            for i in range(3):
                e = norms[i]
                f_i = np.inf if e == 0.0 else e ** (-1 / (order + i))
                if f_i > best:
                    best = f_i
                    best_i = i
            order += best_i - 1
            factor = min(MAX_FACTOR, safety * best)
            h_abs *= factor
            change_D(D, order, factor)
            n_equal_steps = 0
            have_lu = False
        step_times[n_steps] = t
        step_states[n_steps] = y
        n_steps += 1
        # the dense output as scipy's (and integrate's): from the solver's state after the
        # step, i.e. with the next step's order, size and rescaled differences
        if k_sample < sample_times.size and sample_times[k_sample] <= t:
            last = k_sample
            while last < sample_times.size and sample_times[last] <= t:
                last += 1
            interpolate(D[:order + 1], order, t, h_abs, sample_times[k_sample:last],
                        samples[k_sample:last])
            k_sample = last
    while k_sample < sample_times.size:
        samples[k_sample] = y
        k_sample += 1
    return OK, n_steps
