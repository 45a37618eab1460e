"""One hold's right-hand side as compiled code runs it: :class:`CompiledRHS`.

:meth:`ccdmpc.model.hold_functions.HoldFunctions.compiled_rhs` makes one per hold, and the
plant hands it to its integrator beside the Python right-hand side (the same numbers). An
integrator's own compiled loop calls :func:`evaluate_compiled` with
:attr:`CompiledRHS.kernel` inside :meth:`CompiledRHS.running`; an integrator written in
Python calls the object itself (``compiled(t, y)``).

:func:`evaluate_compiled` runs the kernel (:func:`ccdmpc.model.compiled.rhs_kernel`) with
the problem's parameters compiled (:mod:`ccdmpc.model.compiled_parameters`, called through
their address) when they are, and leaves compiled code (``numba.objmode``, about 1 us a
call) only for parameters that stay Python, for the first factorization at an input and
for the Python Newton: the callables of the :class:`CompiledRHS` that runs, per thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from ccdmpc.model.compiled import rhs_kernel
from ccdmpc.model.compiled_parameters import call_parameters


class KernelParameters(NamedTuple):
    """What the compiled parameters read and write (compiled code reads it by name).

    Attributes
    ----------
    address : int
        The compiled parameters' C address; 0 when they stay Python (the kernel then calls
        back for them).
    u, sinks : ndarray
        The held input and the sinks the parameters read.
    a, c : ndarray
        The views of ``RHSKernel.P`` they write: ``psi * alpha`` per edge, capacitance per
        state.
    psi, psi_c : ndarray
        The design's edge and capacitance factors.
    lu_ready : ndarray of int64, shape (1,)
        Nonzero once the algebraic Jacobian's LU at this input is in ``RHSKernel.P``.
    """

    address: int
    u: np.ndarray
    sinks: np.ndarray
    a: np.ndarray
    c: np.ndarray
    psi: np.ndarray
    psi_c: np.ndarray
    lu_ready: np.ndarray


class RHSKernel(NamedTuple):
    """The arrays :func:`ccdmpc.model.compiled.rhs_kernel` reads and writes, by name.

    Attributes
    ----------
    z : ndarray
        ``[x, x_s]``: the algebraic guess, solved in place at every evaluation.
    P : ndarray
        ``psi * alpha`` per edge, capacitances, inputs and the algebraic LU (row-major).
    idx : ndarray of int64
        The sizes, the dynamic and algebraic indices and the LU's pivots.
    ints, floats : ndarray
        The vertex-edge contributions, packed.
    tol : float
        The acceptance test's relative tolerance.
    work : ndarray
        Scratch of ``3 n_states``; ``f`` in its first third after an evaluation.
    parameters : KernelParameters
    """

    z: np.ndarray
    P: np.ndarray
    idx: np.ndarray
    ints: np.ndarray
    floats: np.ndarray
    tol: float
    work: np.ndarray
    parameters: KernelParameters

    @classmethod
    def empty(cls) -> RHSKernel:
        """A kernel of empty arrays of the right types: what a compiled loop is given when
        it calls a Python right-hand side instead (one compiled signature for both)."""
        return cls(np.zeros(0), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 0), np.int64),
                   np.zeros((0, 0)), 0.0, np.zeros(0),
                   KernelParameters(0, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
                                    np.zeros(0), np.zeros(0), np.zeros(1, np.int64)))


@dataclass(frozen=True)
class CompiledRHS:
    """One hold's right-hand side ``dx_d/dt`` through the compiled kernel.

    Attributes
    ----------
    kernel : RHSKernel
        The hold's arrays (its own, updated in place), for compiled code.
    set_point : callable
        ``set_point(t, y) -> bool``: the parameters at ``(t, y)`` from Python (when they are
        not compiled); whether the algebraic LU at this input is known.
    solve : callable
        ``solve(y, dy)``: the algebraic solve and ``dy`` from Python when no LU is known
        yet (it factorizes at this input, or runs the Python Newton).
    solve_in_python : callable
        ``solve_in_python(y, dy)``: the Python Newton, for when the kernel's one-step solve
        fails its acceptance test.
    """

    kernel: RHSKernel
    set_point: Callable[[float, np.ndarray], bool]
    solve: Callable[[np.ndarray, np.ndarray], None]
    solve_in_python: Callable[[np.ndarray, np.ndarray], None]

    @contextmanager
    def running(self) -> Iterator[None]:
        """Make this the right-hand side whose Python steps compiled code calls back, in this
        thread, for the duration of the block (around a compiled loop's run)."""
        previous = getattr(_RUNNING, "compiled", None)
        _RUNNING.compiled = self
        try:
            yield
        finally:
            _RUNNING.compiled = previous

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """``dx_d/dt`` at ``(t, y)``, evaluated by :func:`evaluate_compiled`."""
        f = np.empty(np.size(y))
        with self.running():
            evaluate_compiled(float(t), np.ascontiguousarray(y, dtype=float), self.kernel, f)
        return f


#: The :class:`CompiledRHS` whose kernel compiled code runs, per thread
#: (:meth:`CompiledRHS.running`).
_RUNNING = threading.local()

#: The Python steps of an evaluation that :func:`_python` calls back for.
PARAMETERS, SOLVE, PYTHON_NEWTON = 1, 2, 3


def _hook(kind, t, y, f):
    compiled = _RUNNING.compiled
    if kind == PARAMETERS:  # the common one: every right-hand side of a compiled hold
        return compiled.set_point(t, y)
    if kind == SOLVE:
        compiled.solve(y, f)
    else:
        compiled.solve_in_python(y, f)
    return True


@numba.njit(cache=True)
def _python(kind, t, y, f):
    """Leave compiled code for one of the :func:`_hook` calls (``f`` filled in place)."""
    with numba.objmode(out="boolean"):
        out = _hook(kind, t, y, f)
    return out


@numba.njit(cache=True)
def evaluate_compiled(t, y, kernel, f):
    """The right-hand side at ``(t, y)`` into ``f``: the steps of
    :meth:`ccdmpc.model.hold_functions.HoldFunctions.rhs` with its kernel run here. The
    parameters are compiled code too when their address is known, else a call back."""
    p = kernel.parameters
    if p.address != 0:
        call_parameters(p.address, y, p.u, p.sinks, p.a, p.c, p.psi, p.psi_c)
        known = p.lu_ready[0] != 0
    else:
        known = _python(PARAMETERS, t, y, f)
    if not known:
        _python(SOLVE, t, y, f)  # no LU at this input yet: factorize, or the Python Newton
    elif not rhs_kernel(y, kernel.z, kernel.P, kernel.idx, kernel.ints, kernel.floats,
                        kernel.tol, kernel.work, f):
        _python(PYTHON_NEWTON, t, y, f)


__all__ = ["CompiledRHS", "KernelParameters", "RHSKernel", "evaluate_compiled"]
