"""The Clarabel solve path: a DPP cvxpy problem solved repeatedly with one Clarabel solver.

``problem.solve`` re-runs cvxpy's solving chain each call: parameter validation, the
parameter-to-data map, the solver interface's data reformatting, a new (or updated)
Clarabel solver and the inversion of every reduction. This module keeps the part that
depends on parameter values only: the problem is compiled once
(``problem.get_problem_data(solver=CLARABEL)``, cvxpy's own canonicalization), and each call

1. writes the parameter values into cvxpy's flat parameter vector (its own column layout,
   ``param_id_to_col``),
2. maps it to the problem data with cvxpy's compiled parameter-to-data matrices
   (``reduced_A`` / ``reduced_P`` / ``q`` of the ``ParamConeProg``: one sparse product each),
3. hands the new values to one persistent ``clarabel.DefaultSolver`` (``update``: same
   sparsity, no new symbolic factorization; presolve off, which Clarabel requires for data
   updates and which changes nothing here, as no constraint row is infinite),
4. reads the variables it was asked for out of the solution vector.

The problem stays what cvxpy declared: its data are cvxpy's own (tested against
``problem.get_problem_data`` on every parameter value set). Reading them goes past cvxpy's
public API (``ParamConeProg``, ``ReducedMat``, ``CONSTANT_ID``, ``dims_to_solver_cones``):
:func:`ccdmpc.dependencies.check_cvxpy_clarabel_path` checks those parts at import, and with a cvxpy
whose parts differ the import fails with one line naming the installed version and the
tested range.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ccdmpc.dependencies import check_cvxpy_clarabel_path

check_cvxpy_clarabel_path()  # before cvxpy's private names below: one line if not as tested

from cvxpy.lin_ops.lin_op import CONSTANT_ID  # noqa: E402
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import (  # noqa: E402
    dims_to_solver_cones,
)

#: Clarabel statuses that carry a usable solution, and their cvxpy names.
STATUSES = {"Solved": cp.OPTIMAL, "AlmostSolved": cp.OPTIMAL_INACCURATE}


@dataclass
class ClarabelResult:
    """One solve: cvxpy-style status, objective (with cvxpy's constant offset), the
    requested variables' values, Clarabel's iterations, and the times (s, by
    ``time.perf_counter``) of Clarabel's solve, of the parameter-to-data map with the data
    update, and of the retrieval."""

    status: str
    objective: float
    values: dict
    iterations: int
    solve_s: float
    update_s: float
    retrieve_s: float


class ClarabelPath:
    """cvxpy's compiled parameter-to-data map of ``problem`` and one Clarabel solver.

    Parameters
    ----------
    problem : cvxpy.Problem
        A DPP problem. Its parameters must carry no attributes that cvxpy reduces (e.g.
        ``nonneg``, ``sparsity``), so that they enter its parameter vector as declared.
    settings : dict
        Clarabel settings of every first attempt (``presolve_enable`` and ``verbose`` are
        forced off).
    """

    def __init__(self, problem: cp.Problem, settings: dict) -> None:
        data, _, _ = problem.get_problem_data(cp.CLARABEL, solver_opts={})
        prog = data["param_prob"]
        self.prog = prog
        self.parameters = problem.parameters()
        for p in self.parameters:
            if p.id not in prog.param_id_to_col:
                raise ValueError(f"parameter {p.name()!r} was reduced by cvxpy (it carries an "
                                 "attribute): the Clarabel path needs it as declared")
        self.columns = [(prog.param_id_to_col[p.id], p.size) for p in self.parameters]
        self.param_vec = np.zeros(prog.total_param_size + 1)
        self.param_vec[prog.param_id_to_col[CONSTANT_ID]] = 1.0  # the constant column
        self.n = prog.x.size
        prog.reduced_A.cache()
        indices, indptr, shape = prog.reduced_A.problem_data_index
        self.a_map = sp.csr_matrix(prog.reduced_A.reduced_mat)
        self.a_count = int(indptr[-2])  # entries of A (CSC); the last column is b
        self.b_rows = np.asarray(indices[indptr[-2]:indptr[-1]])
        self.n_rows = shape[0]
        A = sp.csc_matrix((np.ones(self.a_count), indices[:self.a_count], indptr[:-1]),
                          shape=(shape[0], shape[1] - 1))
        self.q_map = sp.csr_matrix(prog.q)
        if prog.reduced_P.matrix_data is not None:
            prog.reduced_P.cache()
            p_map = prog.reduced_P.reduced_mat
            if sp.csc_matrix(p_map)[:, :-1].nnz:
                raise ValueError("the quadratic objective depends on parameters: fold them "
                                 "into the constraint data (constant P)")
            P, _ = prog.reduced_P.get_matrix_from_tensor(self.param_vec, with_offset=False)
            self.P = sp.triu(sp.csc_matrix(P)).tocsc()
        else:
            self.P = sp.csc_matrix((self.n, self.n))
        self.cones = dims_to_solver_cones(data["dims"])
        self.base = dict(settings)
        self.A_pattern = A
        self.solver = None
        self.offsets = {v.id: (prog.var_id_to_col[v.id], v.size) for v in problem.variables()
                        if v.id in prog.var_id_to_col}
        self._settings_cache: dict = {}
        self._current = None  # the option set the solver holds

    def _settings(self, options: dict) -> tuple[tuple, clarabel.DefaultSettings]:
        """``(key, settings)`` for ``options``, built once per distinct option set."""
        key = tuple(sorted(options.items()))
        if key not in self._settings_cache:
            s = clarabel.DefaultSettings()
            s.verbose = False
            s.presolve_enable = False
            for name, value in options.items():
                setattr(s, name, value)
            self._settings_cache[key] = s
        return key, self._settings_cache[key]

    def data(self, values: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Clarabel's ``(A values, b, q, objective offset)`` for ``values`` (parameter ->
        array), by cvxpy's parameter-to-data map."""
        vec = self.param_vec
        for p, (col, size) in zip(self.parameters, self.columns, strict=True):
            vec[col:col + size] = np.ravel(values[p], order="F")
        flat = self.a_map @ vec
        b = np.zeros(self.n_rows)
        b[self.b_rows] = flat[self.a_count:]
        qd = self.q_map @ vec
        return -flat[:self.a_count], b, qd[:-1], float(qd[-1])

    def solve(self, values: dict, wanted, options: dict | None = None) -> ClarabelResult:
        """Solve for ``values``; ``wanted`` are the variables to return; ``options``
        (complete Clarabel settings) replace the base settings for this attempt only."""
        t0 = time.perf_counter()
        a, b, q, offset = self.data(values)
        key, settings = self._settings(options if options is not None else self.base)
        if self.solver is None:
            A = self.A_pattern.copy()
            A.data = a
            self.solver = clarabel.DefaultSolver(self.P, q, A, b, self.cones, settings)
        else:  # lists: Clarabel reads a numpy array element by element, 5x slower
            extra = {"settings": settings} if key != self._current else {}
            self.solver.update(q=q.tolist(), A=a.tolist(), b=b.tolist(), **extra)
        self._current = key
        t1 = time.perf_counter()
        try:
            sol = self.solver.solve()  # its time here: Clarabel's own (sol.solve_time)
        except BaseException as exc:  # also a Rust panic (not an Exception): rebuild it
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            self.solver = None
            return ClarabelResult(f"solver error: {exc}", float("nan"), {}, 0, 0.0, t1 - t0, 0.0)
        t2 = time.perf_counter()
        status = STATUSES.get(str(sol.status), f"solver status {sol.status}")
        values_out = {}
        if status in STATUSES.values():
            x = np.asarray(sol.x)
            for var in wanted:
                col, size = self.offsets[var.id]
                values_out[var] = x[col:col + size].reshape(var.shape, order="F")
        return ClarabelResult(status, float(sol.obj_val) + offset, values_out,
                          int(sol.iterations), t2 - t1, t1 - t0, time.perf_counter() - t2)
