"""The cvxpy solve path: a declared problem solved by ``problem.solve``, with one retry.

Also the solver settings of every call's attempts, which the Clarabel path
(:mod:`ccdmpc.mpc.clarabel_path`) starts from too.
"""

from __future__ import annotations

import warnings

import cvxpy as cp

from ccdmpc.mpc.plan import SUCCESS_STATUSES

#: Solver settings of every first attempt. cvxpy (``warm_start=True``, its default) reuses
#: its cached Clarabel solver and *merges* the options of a call into the settings of the
#: previous one, so each attempt passes every setting that any attempt changes: a retry's
#: settings can never reach the next call. These are Clarabel's defaults.
BASE_OPTIONS = {"CLARABEL": {"max_iter": 200, "tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8,
                             "tol_feas": 1e-8, "tol_ktratio": 1e-6,
                             "static_regularization_constant": 1e-8}}
#: Clarabel settings of the one retry after a failed solve (relaxed tolerances, more
#: iterations); an accepted retry is counted in a controller's ``retries``.
RETRY_OPTIONS = {"CLARABEL": {"max_iter": 400, "tol_gap_abs": 1e-6, "tol_gap_rel": 1e-6,
                              "tol_feas": 1e-6, "tol_ktratio": 1e-5,
                              "static_regularization_constant": 1e-7}}


def solver_attempts(solver: str) -> list[dict]:
    """The option sets of a call's attempts with ``solver``, each complete (see
    :data:`BASE_OPTIONS`)."""
    base = dict(BASE_OPTIONS.get(solver, {}))
    attempts = [base]
    if solver in RETRY_OPTIONS:
        retry = RETRY_OPTIONS[solver]
        if set(retry) != set(base):
            raise RuntimeError("retry and base solver options must name the same keys")
        attempts.append(dict(retry))
    return attempts


def solve_with_retry(problem: cp.Problem, solver: str, attempts: list[dict]) -> tuple[str, int]:
    """Solve ``problem`` with each option set in turn until one succeeds.

    Returns
    -------
    status : str
        cvxpy's status of the last attempt (or the solver error's text).
    attempt : int
        The index of the attempt that succeeded, or -1.
    """
    status = "not solved"
    for k, options in enumerate(attempts):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # cvxpy's sparse .value
                warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate"
                problem.solve(solver=solver, **options)
            status = problem.status
        except cp.error.SolverError as exc:
            status = f"solver error: {exc}"
        if status in SUCCESS_STATUSES:
            return status, k
    return status, -1
