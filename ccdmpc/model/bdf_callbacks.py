"""What the compiled BDF step loop calls back: the right-hand side and the Jacobian.

:func:`call_rhs` runs a :class:`HoldFunctions` right-hand side's kernel itself, with the
problem's parameters compiled (:mod:`ccdmpc.model.compiled_parameters`, called through
their address) when they are, and leaves compiled code (``numba.objmode``, about 1 us a
call) only for parameters that stay Python, for the first factorization at an input and for
the Python Newton, or for any other right-hand side; :func:`call_jac` always leaves it. The
callables are per thread (:data:`CALLBACKS`, set by
:func:`ccdmpc.model.bdf_steps.run_steps` around one run of
:func:`ccdmpc.model.scipy_bdf_fork.steps.step_hold`).
"""

from __future__ import annotations

import threading

import numba
import numpy as np

from ccdmpc.model.compiled import rhs_kernel
from ccdmpc.model.compiled_parameters import call_parameters

#: What the compiled loop calls back, per thread (set by
#: :func:`ccdmpc.model.bdf_steps.run_steps` around one run): ``callbacks`` = the right-hand
#: side, the Jacobian, and the hold's :class:`HoldFunctions` when its kernel runs in the loop.
CALLBACKS = threading.local()

#: What :func:`_python` does: the right-hand side callable, or one step of
#: :class:`HoldFunctions.rhs` (the parameters; its solve; its Python Newton).
RHS, PARAMETERS, SOLVE, PYTHON_NEWTON = 0, 1, 2, 3


def _hook(kind, t, y, f):
    rhs, _, functions = CALLBACKS.callbacks
    if kind == PARAMETERS:  # the common one: every right-hand side of a compiled hold
        return functions.set_point(t, y)
    if kind == RHS:
        f[:] = rhs(t, y)
    elif kind == SOLVE:
        functions._solve(y, f)
    else:
        functions.solve_in_python(y, f)
    return True


def _jac(t, y):
    return np.ascontiguousarray(CALLBACKS.callbacks[1](t, y), dtype=np.float64)


@numba.njit(cache=True)
def _python(kind, t, y, f):
    """Leave compiled code for one of the :func:`_hook` calls (``f`` filled in place)."""
    with numba.objmode(out="boolean"):
        out = _hook(kind, t, y, f)
    return out


@numba.njit(cache=True)
def call_rhs(t, y, kernel_parts, use_kernel):
    """The right-hand side at ``(t, y)``: :class:`HoldFunctions.rhs`'s steps with its
    kernel run here (``use_kernel``), or the Python callable. The parameters are compiled
    code too when their address is known, else a call back."""
    f = np.empty(y.size)
    if not use_kernel:
        _python(RHS, t, y, f)
        return f
    z, P, idx, ints, floats, tol, work, parameters = kernel_parts
    address, u, sinks, a, c, psi, psi_c, lu_ready = parameters
    if address != 0:
        call_parameters(address, y, u, sinks, a, c, psi, psi_c)
        known = lu_ready[0] != 0
    else:
        known = _python(PARAMETERS, t, y, f)
    if not known:
        _python(SOLVE, t, y, f)  # no LU at this input yet: factorize, or the Python Newton
    elif not rhs_kernel(y, z, P, idx, ints, floats, tol, work, f):
        _python(PYTHON_NEWTON, t, y, f)
    return f


@numba.njit(cache=True)
def call_jac(t, y):
    with numba.objmode(J="float64[:, :]"):
        J = _jac(t, y)
    return J
