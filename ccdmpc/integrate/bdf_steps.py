"""scipy's BDF steps over one hold, compiled: the driver of the fork's step loop.

:func:`run_steps` takes a hold's start (:class:`ccdmpc.integrate.scipy_bdf_fork.BDFStart`, or
scipy's solver object :class:`ccdmpc.integrate.bdf.CompiledBDF`), sets the callbacks
(:mod:`ccdmpc.integrate.bdf_callbacks`: the hold's
:class:`~ccdmpc.model.compiled_rhs.CompiledRHS`, when it is given one, runs in compiled
code) and runs :func:`ccdmpc.integrate.scipy_bdf_fork.steps.step_hold` - scipy's
``BDF._step_impl`` control flow line by line, one numba function - to the end of the hold.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

from ccdmpc.integrate.bdf_callbacks import CALLBACKS
from ccdmpc.integrate.lu_plans import Plans, new_plans
from ccdmpc.integrate.scipy_bdf_fork import OK, TOO_SMALL_STEP, step_hold
from ccdmpc.model.compiled_rhs import CompiledRHS, RHSKernel


def run_steps(solver, sample_times: np.ndarray | None, compiled: CompiledRHS | None = None,
              plans: Plans | None = None, max_steps: int = 50_000):
    """Integrate ``solver`` (a fresh :class:`~ccdmpc.integrate.scipy_bdf_fork.BDFStart` or
    :class:`ccdmpc.integrate.bdf.CompiledBDF`) to its end: the accepted steps and the dense
    output at ``sample_times`` (each from the step that contains it, as ``OdeSolution``
    picks; a sample at the start is the start).

    Parameters
    ----------
    solver
        The hold's start; its ``bare_rhs`` (else its ``fun``) is the Python right-hand side.
    sample_times : ndarray or None
    compiled : CompiledRHS, optional
        The same right-hand side for compiled code: the loop evaluates it without leaving
        compiled code.
    plans : Plans, optional
        The Newton matrix's factorization plans (:mod:`ccdmpc.integrate.lu_plans`), kept
        between holds by the caller; fresh ones by default.
    max_steps : int

    Returns
    -------
    ok, message, step_times, step_states, samples
        ``samples`` is None when there are no sample times.
    """
    n = solver.n
    times = np.zeros(0) if sample_times is None else np.asarray(sample_times, float)
    samples = np.empty((times.size, n))
    step_times = np.empty(max_steps)
    step_states = np.empty((max_steps, n))
    counts = np.zeros(3, dtype=np.int64)
    atol = np.broadcast_to(np.asarray(solver.atol, dtype=float), (n,)).copy()
    rhs = solver.bare_rhs if solver.bare_rhs is not None else solver.fun
    kernel = RHSKernel.empty() if compiled is None else compiled.kernel
    plans = new_plans(n, 4) if plans is None else plans
    previous = getattr(CALLBACKS, "callbacks", None)
    CALLBACKS.callbacks = (rhs, solver.jac)
    try:
        with nullcontext() if compiled is None else compiled.running():
            code, n_steps = step_hold(
                float(solver.t), float(solver.t_bound), solver.y.copy(), solver.D,
                float(solver.h_abs), int(solver.order), int(solver.n_equal_steps),
                np.ascontiguousarray(solver.J), float(solver.rtol), atol, solver.alpha,
                solver.gamma, solver.error_const, float(solver.max_step),
                float(solver.newton_tol), times, samples, step_times, step_states, counts,
                kernel, compiled is not None, plans)
    finally:
        CALLBACKS.callbacks = previous
    solver.nfev += int(counts[0])
    solver.nlu += int(counts[2])  # (scipy's wrapped jac counts njev itself)
    if code == TOO_SMALL_STEP:
        return False, solver.TOO_SMALL_STEP, None, None, None
    if code != OK:
        return False, f"more than {max_steps} steps in one hold", None, None, None
    return (True, "ok", step_times[:n_steps].copy(), step_states[:n_steps].copy(),
            samples if times.size else None)


__all__ = ["run_steps"]
