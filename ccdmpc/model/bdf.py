"""The plant's default integrator: scipy's BDF, its steps compiled.

A plant hold takes 50 to 150 BDF steps (a lightly damped electrical oscillation that the
input jumps excite limits the step size, see README "Plant integration"). scipy's solver
object does each hold's start (initial step, first Jacobian, differences array,
constants); :func:`ccdmpc.model.bdf_steps.run_steps` then takes scipy's steps (its
``_step_impl`` control flow line by line) in one compiled loop that calls back only for
the right-hand side and the Jacobian.

:class:`LapackBDF` is scipy's BDF itself, with its LU calls made straight through LAPACK
(the reference the compiled loop is tested against); :class:`CompiledBDF` is the solver
object the loop starts from.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import BDF
from scipy.integrate._ivp.bdf import MAX_ORDER
from scipy.integrate._ivp.common import EPS, select_initial_step
from scipy.linalg import lapack

from ccdmpc.model.bdf_steps import run_steps

_getrf, _getrs = lapack.dgetrf, lapack.dgetrs

# scipy's BDF constants, by scipy's own expressions (``BDF.__init__`` builds them per solver)
_KAPPA = np.array([0, -0.1850, -1/9, -0.0823, -0.0415, 0])
_GAMMA = np.hstack((0, np.cumsum(1 / np.arange(1, MAX_ORDER + 1))))
_ALPHA = (1 - _KAPPA) * _GAMMA
_ERROR_CONST = _KAPPA * _GAMMA + 1 / np.arange(1, MAX_ORDER + 2)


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
    """:class:`LapackBDF` as the start of :func:`ccdmpc.model.bdf_steps.run_steps`.

    ``rhs`` (optional) is the bare right-hand side the compiled loop calls, without scipy's
    wrappers; ``nfev`` still counts every call. ``step()`` remains scipy's own.
    """

    def __init__(self, fun, t0, y0, t_bound, rhs=None, **kwargs) -> None:
        super().__init__(fun, t0, y0, t_bound, **kwargs)
        self._rhs = rhs


class BDFStart:
    """The state scipy's ``BDF.__init__`` leaves for a dense callable Jacobian - the first
    right-hand side, ``select_initial_step`` (scipy's own function), the first Jacobian,
    the differences array and the constants - without the solver object around it: what
    :func:`ccdmpc.model.bdf_steps.run_steps` starts from, for a fraction of the cost.

    Same calls in the same order on the same numbers as :class:`CompiledBDF`, so the
    same start (``tests/test_compiled_plant.py``); ``nfev`` / ``njev`` / ``nlu`` count as
    scipy's do.
    """

    TOO_SMALL_STEP = BDF.TOO_SMALL_STEP

    def __init__(self, rhs, jac, t0: float, y0: np.ndarray, t_bound: float, rtol: float,
                 atol, max_step: float = np.inf) -> None:
        y = np.asarray(y0).astype(float, copy=False)
        if y.ndim != 1:
            raise ValueError("`y0` must be 1-dimensional.")
        if not np.isfinite(y).all():
            raise ValueError("All components of the initial state `y0` must be finite.")
        if max_step <= 0:
            raise ValueError("`max_step` must be positive.")
        self.newton_tol = max(10 * EPS / rtol, min(0.03, rtol ** 0.5))  # scipy: the rtol given
        if rtol < 100 * EPS:
            warnings.warn("At least one element of `rtol` is too small. Setting "
                          f"`rtol = np.maximum(rtol, {100 * EPS})`.", stacklevel=2)
            rtol = max(rtol, 100 * EPS)
        self.atol = np.asarray(atol)
        if (self.atol.ndim > 0 and self.atol.shape != y.shape) or np.any(self.atol < 0):
            raise ValueError("`atol` must be a non-negative scalar or one per state.")
        self.t, self.t_bound, self.y, self.n = t0, t_bound, y, y.size
        self.rtol, self.max_step = rtol, max_step
        self.nfev = self.njev = self.nlu = 0
        self._rhs, self._jac = rhs, jac
        direction = np.sign(t_bound - t0) if t_bound != t0 else 1
        f = self.fun(t0, y)
        self.h_abs = select_initial_step(self.fun, t0, y, t_bound, max_step, f, direction,
                                         1, rtol, self.atol)
        self.J = self.jac(t0, y)
        if self.J.shape != (self.n, self.n):
            raise ValueError(f"`jac` is expected to have shape {(self.n, self.n)}, but "
                             f"actually has {self.J.shape}.")
        self.gamma, self.alpha, self.error_const = _GAMMA, _ALPHA, _ERROR_CONST
        self.D = np.empty((MAX_ORDER + 3, self.n))
        self.D[0] = y
        self.D[1] = f * self.h_abs * direction
        self.order, self.n_equal_steps = 1, 0

    def fun(self, t: float, y: np.ndarray) -> np.ndarray:
        """The right-hand side as scipy's solver calls it (counted)."""
        self.nfev += 1
        return np.asarray(self._rhs(t, y), dtype=float)

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        """The Jacobian as scipy's solver calls it (counted)."""
        self.njev += 1
        return np.asarray(self._jac(t, y), dtype=float)


class BDFIntegrator:
    """The plant's default integrator (``PlantSettings.method = "bdf"``): scipy's BDF start
    (:class:`BDFStart`) over one hold, stepped by :func:`ccdmpc.model.bdf_steps.run_steps`
    (interface: :mod:`ccdmpc.model.integrators`)."""

    def __init__(self, rhs, jac, t0: float, y0: np.ndarray, t1: float, settings) -> None:
        self.solver = BDFStart(rhs, jac, t0, y0, t1, rtol=settings.rtol, atol=settings.atol,
                               max_step=settings.max_step_s)

    @property
    def nfev(self) -> int:
        return self.solver.nfev

    @property
    def njev(self) -> int:
        return self.solver.njev

    def run(self, sample_times: np.ndarray | None):
        """``(ok, message, step_times, step_states, samples)`` (see :func:`run_steps`)."""
        return run_steps(self.solver, sample_times)
