"""The plant's default integrator: scipy's BDF, its steps compiled.

A plant hold takes tens of BDF steps (the electrical transients that an input jump excites
limit the step size; docs/decisions.md, "Plant integration").
:class:`BDFIntegrator` starts each hold as scipy's ``BDF.__init__`` does
(:class:`ccdmpc.integrate.scipy_bdf_fork.BDFStart`: initial step, first Jacobian, differences
array, constants); :func:`ccdmpc.integrate.bdf_steps.run_steps` then takes scipy's steps (the
fork's ``_step_impl`` control flow line by line) in one compiled loop that calls back only
for the right-hand side and the Jacobian.

:class:`LapackBDF` is scipy's BDF itself, with its LU calls made straight through LAPACK
(the reference the compiled loop is tested against); :class:`CompiledBDF` is scipy's
solver object as a start of the compiled loop.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import BDF
from scipy.linalg import lapack

from ccdmpc.integrate.bdf_steps import run_steps
from ccdmpc.integrate.lu_plans import new_plans
from ccdmpc.integrate.scipy_bdf_fork import BDFStart
from ccdmpc.model.compiled_rhs import CompiledRHS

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
    """:class:`LapackBDF` as the start of :func:`ccdmpc.integrate.bdf_steps.run_steps`.

    ``rhs`` (optional, ``bare_rhs``) is the bare right-hand side the compiled loop calls,
    without scipy's wrappers; ``nfev`` still counts every call. ``step()`` remains scipy's
    own.
    """

    def __init__(self, fun, t0, y0, t_bound, rhs=None, **kwargs) -> None:
        super().__init__(fun, t0, y0, t_bound, **kwargs)
        self.bare_rhs = rhs


class BDFIntegrator:
    """The plant's default integrator (``PlantSettings.method = "bdf"``): scipy's BDF start
    (:class:`BDFStart`) over one hold, stepped by :func:`ccdmpc.integrate.bdf_steps.run_steps`
    (interface: :mod:`ccdmpc.integrate.integrators`).

    The hold's compiled right-hand side, when given, runs inside the compiled loop; the
    Newton matrix's factorization plans are kept in ``workspace`` from hold to hold.
    """

    def __init__(self, rhs, jac, t0: float, y0: np.ndarray, t1: float, settings,
                 compiled: CompiledRHS | None = None, workspace: dict | None = None) -> None:
        self.solver = BDFStart(rhs, jac, t0, y0, t1, rtol=settings.rtol, atol=settings.atol,
                               max_step=settings.max_step_s)
        self.compiled = compiled
        self.workspace = {} if workspace is None else workspace

    @property
    def nfev(self) -> int:
        return self.solver.nfev

    @property
    def njev(self) -> int:
        return self.solver.njev

    def run(self, sample_times: np.ndarray | None):
        """``(ok, message, step_times, step_states, samples)`` (see :func:`run_steps`)."""
        if "lu_plans" not in self.workspace:
            self.workspace["lu_plans"] = new_plans(self.solver.n)
        return run_steps(self.solver, sample_times, self.compiled,
                         self.workspace["lu_plans"])
