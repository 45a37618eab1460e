"""scipy's BDF with its per-step arithmetic compiled: the same method, cheaper steps.

A plant hold can take a hundred BDF steps (a lightly damped electrical oscillation that
the input jumps excite limits the step size), and scipy's ``BDF._step_impl`` spends some
60 us of Python and small-array numpy per step around the right-hand sides.

:class:`CompiledBDF` keeps scipy's solver object, its start (initial step, first
Jacobian) and its control logic line by line (scipy 1.17's ``_step_impl``,
``solve_bdf_system`` and ``change_D``), and moves the array arithmetic of each step and of
each Newton iteration into numba kernels; ``I - c J`` is factorized by
:mod:`ccdmpc.model.sparse_lu` (``getrf``'s pivoting, structural zeros skipped). The
results agree with scipy's to rounding (sums are taken in another order than BLAS takes
them), so an accepted step can in rare cases differ when a decision falls within rounding
of its threshold.

:func:`integrate` drives the solver over one hold and evaluates the dense output only at
the requested sample times (no interpolant object per step).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.integrate import BDF
from scipy.integrate._ivp.bdf import MAX_FACTOR, MAX_ORDER, MIN_FACTOR, NEWTON_MAXITER
from scipy.linalg import lapack

from ccdmpc.model.sparse_lu import factor_newton_matrix, solve_factored

_CONTINUE, _CONVERGED, _DIVERGED, _NOT_FINITE = 0, 1, 2, 3


@numba.njit(cache=True, nogil=True)
def _norm(x):
    s = 0.0
    for v in x:
        s += v * v
    return np.sqrt(s) / np.sqrt(x.size)


@numba.njit(cache=True, nogil=True)
def _compute_R(order, factor):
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
def _change_D(D, order, factor):
    """``change_D``: rescale the differences ``D`` to a step ``factor`` times larger."""
    k = order + 1
    R = _compute_R(order, factor)
    U = _compute_R(order, 1.0)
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
def _predict(D, order, gamma, alpha, atol, rtol, y_predict, scale, psi):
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
def _newton_iteration(lu_ints, lu_vals, f, c, psi, d, y, scale, tol, dy_norm_old, k, dy):
    """One iteration of ``solve_bdf_system``; returns its outcome and ``dy_norm``."""
    n = y.size
    for q in range(n):
        if not np.isfinite(f[q]):
            return _NOT_FINITE, 0.0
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
        return _DIVERGED, dy_norm
    for q in range(n):
        y[q] += dy[q]
        d[q] += dy[q]
    if dy_norm == 0.0 or (has_rate and rate / (1.0 - rate) * dy_norm < tol):
        return _CONVERGED, dy_norm
    return _CONTINUE, dy_norm


@numba.njit(cache=True, nogil=True)
def _error_norm(d, y_new, atol, rtol, error_const, scale):
    n = d.size
    s = 0.0
    for q in range(n):
        scale[q] = atol[q] + rtol * abs(y_new[q])
        v = error_const * d[q] / scale[q]
        s += v * v
    return np.sqrt(s) / np.sqrt(n)


@numba.njit(cache=True, nogil=True)
def _accept(D, d, order, error_const, scale, want_norms):
    """Update the differences with the accepted step; the neighbouring orders' error
    norms (``inf`` where undefined) when ``want_norms``."""
    D[order + 2] = d - D[order + 1]
    D[order + 1] = d
    for i in range(order, -1, -1):
        D[i] += D[i + 1]
    m = p = np.inf
    if want_norms:
        if order > 1:
            m = _norm(error_const[order - 1] * D[order] / scale)
        if order < MAX_ORDER:
            p = _norm(error_const[order + 1] * D[order + 2] / scale)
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


_getrf, _getrs = lapack.dgetrf, lapack.dgetrs


class LapackBDF(BDF):
    """scipy's BDF with its dense LU factorization and solves called straight through LAPACK.

    Same method, same steps, same numbers: only scipy's Python wrappers around ``getrf`` /
    ``getrs`` (argument checks, array-API conversion), about half of each solve's time for
    an 89-state system, are skipped. Used only with dense Jacobians.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)

        def lu(A):
            self.nlu += 1
            lu_, piv, _ = _getrf(A, overwrite_a=True)
            return lu_, piv

        def solve_lu(LU, b):
            return _getrs(LU[0], LU[1], b, overwrite_b=True)[0]

        self.lu = lu
        self.solve_lu = solve_lu


class CompiledBDF(LapackBDF):
    """:class:`LapackBDF` whose ``_step_impl`` runs its arithmetic in numba kernels.

    ``rhs`` (optional) is the bare right-hand side, called without scipy's wrappers;
    ``nfev`` still counts every call.
    """

    def __init__(self, fun, t0, y0, t_bound, rhs=None, **kwargs) -> None:
        super().__init__(fun, t0, y0, t_bound, **kwargs)
        self._rhs = rhs
        n = self.n
        self._y_predict, self._scale, self._psi = np.empty(n), np.empty(n), np.empty(n)
        self._dy = np.empty(n)
        self._atol = np.broadcast_to(np.asarray(self.atol, dtype=float), (n,)).copy()

    def _call_rhs(self, t, y):
        if self._rhs is None:
            return self.fun(t, y)
        self.nfev += 1
        return self._rhs(t, y)

    def _solve_system(self, t_new, y_predict, c, psi, LU, scale):
        y = y_predict.copy()
        d = np.zeros(self.n)
        dy_norm_old = -1.0
        converged = False
        k = 0
        for k in range(NEWTON_MAXITER):  # noqa: B007 (k is the iteration count after)
            f = self._call_rhs(t_new, y)
            code, dy_norm = _newton_iteration(LU[0], LU[1], f, c, psi, d, y, scale,
                                              self.newton_tol, dy_norm_old, k, self._dy)
            if code == _NOT_FINITE or code == _DIVERGED:
                break
            if code == _CONVERGED:
                converged = True
                break
            dy_norm_old = dy_norm
        return converged, k + 1, y, d

    def _step_impl(self):  # noqa: C901 (scipy's control flow, kept line by line)
        t = self.t
        D = self.D
        max_step = self.max_step
        min_step = 10 * abs(math.nextafter(t, self.direction * math.inf) - t)
        if self.h_abs > max_step:
            h_abs = max_step
            _change_D(D, self.order, max_step / self.h_abs)
            self.n_equal_steps = 0
        elif self.h_abs < min_step:
            h_abs = min_step
            _change_D(D, self.order, min_step / self.h_abs)
            self.n_equal_steps = 0
        else:
            h_abs = self.h_abs
        rtol = self.rtol
        order = self.order
        alpha, gamma, error_const = self.alpha, self.gamma, self.error_const
        J = self.J
        LU = self.LU
        current_jac = self.jac is None
        y_predict, scale, psi = self._y_predict, self._scale, self._psi
        step_accepted = False
        while not step_accepted:
            if h_abs < min_step:
                return False, self.TOO_SMALL_STEP
            h = h_abs * self.direction
            t_new = t + h
            if self.direction * (t_new - self.t_bound) > 0:
                t_new = self.t_bound
                _change_D(D, order, abs(t_new - t) / h_abs)
                self.n_equal_steps = 0
                LU = None
            h = t_new - t
            h_abs = abs(h)
            _predict(D, order, gamma, alpha, self._atol, rtol, y_predict, scale, psi)
            converged = False
            c = h / alpha[order]
            while not converged:
                if LU is None:
                    self.nlu += 1
                    LU = factor_newton_matrix(J, c)
                converged, n_iter, y_new, d = self._solve_system(t_new, y_predict, c, psi, LU,
                                                                 scale)
                if not converged:
                    if current_jac:
                        break
                    J = self.jac(t_new, y_predict)
                    LU = None
                    current_jac = True
            if not converged:
                factor = 0.5
                h_abs *= factor
                _change_D(D, order, factor)
                self.n_equal_steps = 0
                LU = None
                continue
            safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + n_iter)
            error_norm = _error_norm(d, y_new, self._atol, rtol, error_const[order], scale)
            if error_norm > 1:
                factor = max(MIN_FACTOR, safety * error_norm ** (-1 / (order + 1)))
                h_abs *= factor
                _change_D(D, order, factor)
                self.n_equal_steps = 0
            else:
                step_accepted = True
        self.n_equal_steps += 1
        self.t = t_new
        self.y = y_new
        self.h_abs = h_abs
        self.J = J
        self.LU = LU
        want = self.n_equal_steps >= order + 1
        error_m_norm, error_p_norm = _accept(D, d, order, error_const, scale, want)
        if not want:
            return True, None
        # numpy's `error_norms ** (-1 / arange(order, order + 3))`, argmax and max
        factors = [math.inf if e == 0.0 else e ** (-1 / (order + i))
                   for i, e in enumerate((error_m_norm, error_norm, error_p_norm))]
        best = max(factors)
        order += factors.index(best) - 1
        self.order = order
        factor = min(MAX_FACTOR, safety * best)
        self.h_abs *= factor
        _change_D(D, order, factor)
        self.n_equal_steps = 0
        self.LU = None
        return True, None


def integrate(solver: CompiledBDF, sample_times: np.ndarray | None):
    """Step ``solver`` to its end; the accepted steps and the dense output at
    ``sample_times`` (each from the step that contains it, as ``OdeSolution`` picks).

    Returns
    -------
    ok, message, step_times, step_states, samples
    """
    times, states = [], []
    samples = None
    k = 0
    if sample_times is not None and len(sample_times):
        samples = np.empty((len(sample_times), solver.n))
        while k < sample_times.size and sample_times[k] <= solver.t:
            k += 1  # at the start: the state itself
            samples[k - 1] = solver.y
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            return False, message or "integration failed", None, None, None
        times.append(solver.t)
        states.append(solver.y.copy())
        if samples is not None and k < sample_times.size and sample_times[k] <= solver.t:
            last = k
            while last < sample_times.size and sample_times[last] <= solver.t:
                last += 1
            order = solver.order
            interpolate(solver.D[:order + 1], order, solver.t, solver.h_abs * solver.direction,
                        sample_times[k:last], samples[k:last])
            k = last
    if samples is not None and k < sample_times.size:
        samples[k:] = states[-1]
    return True, "ok", np.array(times), np.array(states).reshape(len(times), solver.n), samples


class BDFIntegrator:
    """The plant's default integrator (``PlantSettings.method = "bdf"``): :class:`CompiledBDF`
    over one hold, driven by :func:`integrate` (interface: :mod:`ccdmpc.model.integrators`)."""

    def __init__(self, rhs, jac, t0: float, y0: np.ndarray, t1: float, settings) -> None:
        self.solver = CompiledBDF(rhs, t0, y0, t1, rhs=rhs, jac=jac, rtol=settings.rtol,
                                  atol=settings.atol, max_step=settings.max_step_s)

    @property
    def nfev(self) -> int:
        return self.solver.nfev

    @property
    def njev(self) -> int:
        return self.solver.njev

    def run(self, sample_times: np.ndarray | None):
        """``(ok, message, step_times, step_states, samples)`` (see :func:`integrate`)."""
        return integrate(self.solver, sample_times)
