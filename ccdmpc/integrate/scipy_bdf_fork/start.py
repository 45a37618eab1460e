# A fork of code of SciPy 1.17 (scipy/integrate/_ivp/bdf.py: its solver's start).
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

"""The start of a hold as scipy 1.17's ``BDF.__init__`` makes it, without the solver."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import BDF
from scipy.integrate._ivp.bdf import MAX_ORDER
from scipy.integrate._ivp.common import EPS, select_initial_step

# scipy's BDF constants, by scipy's own expressions (``BDF.__init__`` builds them per solver)
_KAPPA = np.array([0, -0.1850, -1/9, -0.0823, -0.0415, 0])
_GAMMA = np.hstack((0, np.cumsum(1 / np.arange(1, MAX_ORDER + 1))))
_ALPHA = (1 - _KAPPA) * _GAMMA
_ERROR_CONST = _KAPPA * _GAMMA + 1 / np.arange(1, MAX_ORDER + 2)


class BDFStart:
    """The state scipy's ``BDF.__init__`` leaves for a dense callable Jacobian - the first
    right-hand side, ``select_initial_step`` (scipy's own function), the first Jacobian,
    the differences array and the constants - without the solver object around it: what
    :func:`~ccdmpc.integrate.scipy_bdf_fork.steps.step_hold` starts from, for a fraction of
    the cost.

    Same calls in the same order on the same numbers as
    :class:`ccdmpc.integrate.bdf.CompiledBDF`, so the same start
    (``tests/test_compiled_plant.py``); ``nfev`` / ``njev`` / ``nlu`` count as scipy's do.
    ``bare_rhs`` is the right-hand side as given, which a compiled loop calls itself.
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
        self.bare_rhs, self._jac = rhs, jac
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
        return np.asarray(self.bare_rhs(t, y), dtype=float)

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        """The Jacobian as scipy's solver calls it (counted)."""
        self.njev += 1
        return np.asarray(self._jac(t, y), dtype=float)
