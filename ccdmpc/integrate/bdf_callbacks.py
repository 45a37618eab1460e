"""What the compiled BDF step loop calls back: the right-hand side and the Jacobian.

:func:`call_rhs` evaluates the hold's :class:`~ccdmpc.model.compiled_rhs.CompiledRHS` in
compiled code (:func:`ccdmpc.model.compiled_rhs.evaluate_compiled`) when the loop was given
one, or else leaves compiled code (``numba.objmode``, about 1 us a call) for the Python
right-hand side; :func:`call_jac` always leaves it. The Python callables are per thread
(:data:`CALLBACKS`, set by :func:`ccdmpc.integrate.bdf_steps.run_steps` around one run of
:func:`ccdmpc.integrate.scipy_bdf_fork.steps.step_hold`).
"""

from __future__ import annotations

import threading

import numba
import numpy as np

from ccdmpc.model.compiled_rhs import evaluate_compiled

#: What the compiled loop calls back, per thread (set by
#: :func:`ccdmpc.integrate.bdf_steps.run_steps` around one run): ``callbacks`` = the Python
#: right-hand side and the Jacobian.
CALLBACKS = threading.local()


def _rhs(t, y, f):
    f[:] = CALLBACKS.callbacks[0](t, y)


def _jac(t, y):
    return np.ascontiguousarray(CALLBACKS.callbacks[1](t, y), dtype=np.float64)


@numba.njit(cache=True)
def _python_rhs(t, y, f):
    """Leave compiled code for the Python right-hand side (``f`` filled in place)."""
    with numba.objmode():
        _rhs(t, y, f)


@numba.njit(cache=True)
def call_rhs(t, y, kernel, use_kernel):
    """The right-hand side at ``(t, y)``: the compiled right-hand side whose arrays are
    ``kernel`` (:class:`~ccdmpc.model.compiled_rhs.RHSKernel`) when ``use_kernel``, else
    the Python callable."""
    f = np.empty(y.size)
    if use_kernel:
        evaluate_compiled(t, y, kernel, f)
    else:
        _python_rhs(t, y, f)
    return f


@numba.njit(cache=True)
def call_jac(t, y):
    with numba.objmode(J="float64[:, :]"):
        J = _jac(t, y)
    return J
