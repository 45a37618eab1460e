"""ccdmpc's fork of scipy's BDF solver: the start of a hold and its steps, compiled.

Everything here is SciPy 1.17's code (``scipy/integrate/_ivp/bdf.py``) rewritten, and each
file carries SciPy's BSD-3-Clause licence (Copyright (c) 2001-2002 Enthought, Inc. 2003,
SciPy Developers):

* :class:`~ccdmpc.integrate.scipy_bdf_fork.start.BDFStart` - the state ``BDF.__init__`` leaves
  for a dense callable Jacobian;
* :mod:`~ccdmpc.integrate.scipy_bdf_fork.kernels` - scipy's array arithmetic of a step
  (``_step_impl``, ``solve_bdf_system``, ``change_D``, ``BdfDenseOutput``) as numba loops;
* :func:`~ccdmpc.integrate.scipy_bdf_fork.steps.step_hold` - ``BDF._step_impl``'s control flow
  line by line over one hold, as one numba function.

What is ccdmpc's around it: the callbacks to the right-hand side and the Jacobian
(:mod:`ccdmpc.integrate.bdf_callbacks`), the factorization of ``I - c J``
(:mod:`ccdmpc.integrate.lu_plans`), the driver (:func:`ccdmpc.integrate.bdf_steps.run_steps`) and
the integrator (:class:`ccdmpc.integrate.bdf.BDFIntegrator`).

The fork imports scipy's private ``scipy.integrate._ivp`` constants and
``select_initial_step``. :func:`ccdmpc.dependencies.check_scipy_bdf` runs first, here:
with a scipy whose private parts differ from the tested ones the import fails with one
line naming the installed version and the tested range.
"""

from ccdmpc.dependencies import check_scipy_bdf

check_scipy_bdf()  # before any module of the fork imports scipy's private names

from ccdmpc.integrate.scipy_bdf_fork.start import BDFStart  # noqa: E402
from ccdmpc.integrate.scipy_bdf_fork.steps import (  # noqa: E402
    OK,
    TOO_MANY_STEPS,
    TOO_SMALL_STEP,
    step_hold,
)

__all__ = ["OK", "TOO_MANY_STEPS", "TOO_SMALL_STEP", "BDFStart", "step_hold"]
