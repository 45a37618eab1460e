"""The plant's right-hand side and Jacobian for one held input, through compiled kernels.

:class:`HoldFunctions` is what :class:`ccdmpc.integrate.plant.Plant` hands its integrator for one
hold (:meth:`HoldFunctions.rhs` and :meth:`HoldFunctions.jac`, and the same right-hand
side for compiled code, :meth:`HoldFunctions.compiled_rhs`): everything that depends on the
input alone (input-only edge parameters, the factorization of the algebraic Jacobian) is
computed once, and each call evaluates only the nonlinear parameters that read a state
(compiled, :mod:`ccdmpc.model.compiled_parameters`, when the problem's functions allow it;
else in Python), then one compiled pass (:mod:`ccdmpc.model.compiled`). The Python path of
:class:`GraphModel` stays the oracle and the fallback (when the one-step algebraic solve
fails its acceptance test, or when a parameter reads an algebraic state).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import lapack

from ccdmpc.model.algebraic import AlgebraicWarmStart
from ccdmpc.model.compiled import (
    algebraic_jacobian,
    full_states_and_flows,
    jacobian_kernel,
    rhs_kernel,
)
from ccdmpc.model.compiled_parameters import evaluate_point, evaluate_rows
from ccdmpc.model.compiled_rhs import CompiledRHS, KernelParameters, RHSKernel
from ccdmpc.model.graph_model import AlgebraicSolveError, GraphModel
from ccdmpc.model.hold_structure import HoldStructure, evaluates_elementwise
from ccdmpc.model.sparse_lu import pack_factors

_TOL = 1e-10  # GraphModel.solve_algebraic's default acceptance
_getrf = lapack.dgetrf


class HoldFunctions:
    """Right-hand side, Jacobian and dense flows of ``model`` with the input ``u`` held.

    Parameters
    ----------
    model : GraphModel
    u : ndarray
        The held input.
    warm : AlgebraicWarmStart, optional
        Where the algebraic solves start (the run's: its guess and its LU at this input,
        when it has one), and what this hold leaves for the next; a fresh one by default.
    """

    def __init__(self, model: GraphModel, u: np.ndarray,
                 warm: AlgebraicWarmStart | None = None) -> None:
        self.model = model
        self.u = np.array(u, dtype=float)
        self.warm = model.warm_start() if warm is None else warm
        self.s = s = model.derived("compiled_structure", HoldStructure)
        n, ne, nu, na = model.n_states, model.n_edges, model.n_inputs, s.alg.size
        self.z = np.zeros(n + model.n_sinks)
        self.z[s.alg] = self.warm.guess
        xs0 = model.sink_values(0.0)
        self.constant_sinks = not model.packed.sink_functions
        self.z[n:] = xs0
        self.u_list = self.u.tolist()
        self.sink_list = xs0.tolist()
        # P = [psi * alpha per edge | capacitance per state | u | algebraic LU, row-major]
        self.P = np.empty(ne + n + nu + na * na)
        self.a, self.c = self.P[:ne], self.P[ne:ne + n]
        self._lu_view = self.P[ne + n + nu:]
        self.P[ne + n:ne + n + nu] = self.u
        alpha = model.packed.alpha_base.copy()
        for j, function, idx in s.input_only:
            alpha[j] = float(function(*[self.u_list[i] for i in idx]))
        self.a[:] = alpha * model.psi
        self.c[:] = model.packed.capacitance_base * model.psi_c
        self.psi, self.psi_c = model.psi.tolist(), model.psi_c.tolist()
        self.psi_array = np.ascontiguousarray(model.psi, dtype=float)
        self.psi_c_array = np.ascontiguousarray(model.psi_c, dtype=float)
        self.lu_ready = np.zeros(1, dtype=np.int64)  # compiled code's "self.lu is set"
        self.idx = np.concatenate([s.header, s.dyn, s.alg, np.zeros(na, dtype=np.int64)])
        self.work = np.empty(3 * n)
        self.jx = np.zeros((n, n))  # zero outside the structure, always
        self._grads, self._dc = np.zeros(s.n_slots), np.zeros(n)
        self.lu = self._sparse_lu = None
        if na == 0:  # nothing to solve: an empty factorization runs the kernels as they are
            self.lu = (np.zeros((0, 0)), np.zeros(0, dtype=np.int64))
            self.lu_ready[0] = 1
        self._set_factorization()
        self.n_fallback = 0

    # -- helpers -------------------------------------------------------------------
    def _parameters(self, t: float, xd: np.ndarray) -> list:
        """This point's sinks and state-dependent ``psi * alpha`` and capacitances, into
        ``P``; returns ``xd`` as a list (what the generated functions read)."""
        if not self.constant_sinks:
            self._set_sinks(t)
        xd_list = xd.tolist()
        self.s.evaluate(xd_list, self.u_list, self.sink_list, self.a, self.c, self.psi,
                        self.psi_c)
        return xd_list

    def _set_sinks(self, t: float) -> None:
        if not self.constant_sinks:
            xs = self.model.sink_values(t)
            self.z[self.model.n_states:] = xs
            self.sink_list = xs.tolist()

    def _set_factorization(self) -> None:
        """Take the algebraic Jacobian's LU at this input (the warm start's, which the Python
        solve keeps too)."""
        cached = self.warm.lu
        if cached is None or cached[0] != self.u.tobytes():
            return
        lu, piv = cached[1]
        self.lu = (np.ascontiguousarray(lu), np.asarray(piv, dtype=np.int64))
        self.lu_ready[0] = 1
        self._sparse_lu = None
        self._lu_view[:] = self.lu[0].ravel()
        self.idx[self.idx.size - piv.size:] = piv

    def _factorize(self) -> bool:
        """Factorize the algebraic Jacobian at ``self.z`` for this input, as the Python
        solve would (and keep it in the warm start); False when it is not finite or
        singular."""
        s = self.s
        jaa = np.empty((s.alg.size, s.alg.size))
        algebraic_jacobian(self.z, self.u, self.a, s.ints, s.floats, s.n_algebraic_contributions,
                           s.alg_pos, jaa)
        if not np.isfinite(jaa).all():
            return False
        # scipy's lu_factor without its wrapper (the same getrf call): singular is info > 0
        lu, piv, info = _getrf(jaa)
        if info != 0 or not np.isfinite(lu).all():
            return False
        self.warm.lu = (self.u.tobytes(), (lu, piv))
        self._set_factorization()
        return True

    def _solve(self, xd, dx) -> None:
        """Consistent ``self.z`` and ``f`` (in ``self.work``) at ``xd``; ``dx`` filled."""
        s = self.s
        if self.lu is not None and rhs_kernel(xd, self.z, self.P, self.idx, s.ints, s.floats,
                                              _TOL, self.work, dx):
            return
        if self.lu is None and self._factorize():
            if rhs_kernel(xd, self.z, self.P, self.idx, s.ints, s.floats, _TOL, self.work, dx):
                return
        self.solve_in_python(xd, dx)

    def solve_in_python(self, xd, dx) -> None:
        """The Python Newton from ``self.z`` (it factorizes the algebraic Jacobian at this
        input), for when the kernel's one-step solve fails its test."""
        s = self.s
        self.n_fallback += 1
        model, n = self.model, self.model.n_states
        x = self.z[:n].copy()
        x[s.dyn] = xd
        x, f = model.solve_algebraic(x, self.u, self.z[n:], warm=self.warm)
        self.z[:n] = x
        self.work[:n] = f
        dx[:] = f[s.dyn] / self.c[s.dyn]
        self._set_factorization()

    def compiled_rhs(self, xd: np.ndarray) -> CompiledRHS | None:
        """This hold's right-hand side for an integrator's compiled code (the numbers of
        :meth:`rhs`), or None when this model's right-hand side is not compiled.

        ``xd`` is the hold's start: the first hold of a model checks the compiled
        parameters against Python's there (:meth:`_compiled_parameters_agree`)."""
        s = self.s
        if not s.supported:
            return None
        address = s.parameters_address
        if address and not s.parameters_checked:
            s.parameters_checked = True
            if not self._compiled_parameters_agree(xd):
                s.parameters_address = address = 0
        parameters = KernelParameters(address, self.u, self.z[self.model.n_states:], self.a,
                                      self.c, self.psi_array, self.psi_c_array, self.lu_ready)
        kernel = RHSKernel(self.z, self.P, self.idx, s.ints, s.floats, _TOL, self.work,
                           parameters)
        return CompiledRHS(kernel, self.set_point, self._solve, self.solve_in_python)

    def _compiled_parameters_agree(self, xd: np.ndarray) -> bool:
        """Whether the compiled parameters give Python's values at ``xd`` (to 1e-12),
        once per model; when not the model keeps the Python path, with a warning."""
        s = self.s
        xd = np.ascontiguousarray(xd, dtype=float)
        kept = self.P.copy()
        self._parameters(0.0, xd)
        python = self.P.copy()
        evaluate_point(s.parameters_address, xd, self.u, self.z[self.model.n_states:],
                       self.a, self.c, self.psi_array, self.psi_c_array)
        compiled = self.P.copy()
        self.P[:] = kept
        if np.allclose(compiled, python, rtol=1e-12, atol=0.0, equal_nan=True):
            return True
        s.parameters_reason = "the compiled parameters differ from Python's"
        warnings.warn(f"{s.parameters_reason}: the plant calls them in Python",
                      RuntimeWarning, stacklevel=3)
        return False

    def set_point(self, t: float, xd: np.ndarray) -> bool:
        """The parameters at ``(t, xd)``, into ``P``; whether the kernel may run (the
        algebraic LU of this input is known)."""
        self._parameters(t, xd)
        return self.lu is not None

    # -- what the integrator calls -------------------------------------------------
    def rhs(self, t: float, xd: np.ndarray) -> np.ndarray:
        """``dx_d/dt`` at time ``t``."""
        self._parameters(t, xd)
        dx = np.empty(xd.size)
        self._solve(xd, dx)
        return dx

    def jac(self, t: float, xd: np.ndarray) -> np.ndarray:
        """Dense ``d(dx_d/dt)/dx_d`` at time ``t``."""
        s = self.s
        xl = self._parameters(t, xd)
        dx = np.empty(s.dyn.size)
        self._solve(xd, dx)
        grads, dc = self._grads, self._dc  # every slot and curve entry is rewritten
        s.gradients(xl, self.u_list, self.sink_list, grads, dc, self.psi, self.psi_c)
        out = np.empty((s.dyn.size, s.dyn.size))
        if not jacobian_kernel(self.z, self.u, self.a, self.c, dc, self.work, s.ints, s.floats,
                               s.g_rows, s.g_cols, s.g_contrib, grads[s.g_slot], s.dyn, s.alg,
                               s.ad_columns, s.da_rows, s.da_cols, self.jx, out):
            raise np.linalg.LinAlgError("non-finite plant Jacobian (singular algebraic block?)")
        return out

    def finish(self) -> None:
        """Leave the warm start's algebraic states where this hold's last solve ended."""
        self.warm.guess = self.z[self.s.alg].copy()

    # -- dense flows (energy audit) -------------------------------------------------
    def _batch_parameters(self, XD: np.ndarray, XS) -> np.ndarray:
        """``psi * alpha`` at each row of dynamic states ``XD`` (sinks ``XS``: one row per
        point, or the constant sinks as one vector), a row per point."""
        s = self.s
        k = XD.shape[0]
        A = np.empty((k, self.a.size))
        A[:] = self.a
        sinks = XS.T if XS.ndim == 2 else XS  # a constant sink is a scalar (it broadcasts)
        columns = (self.u_list, XD.T, sinks)  # an input is a scalar (it broadcasts)
        if s.parameters_address and XS.ndim == 1:
            evaluate_rows(s.parameters_address, np.ascontiguousarray(XD), self.u,
                          np.ascontiguousarray(XS, dtype=float), A, np.empty(self.c.size),
                          self.psi_array, self.psi_c_array)
            return A
        for j, function, _, getters, _ in s.state_params:
            args = [columns[src][i] for src, i in getters]
            if j not in s.vectorizes:
                s.vectorizes[j] = evaluates_elementwise(function, args, k)
            if s.vectorizes[j]:
                values = function(*args)
            else:
                scalar = np.frompyfunc(function, len(args), 1)
                values = scalar(*[np.broadcast_to(np.asarray(v, dtype=float), (k,)).tolist()
                                  for v in args])
            A[:, j] = values
            A[:, j] *= self.psi[j]
        return A

    def states_and_flows(self, XD: np.ndarray, times: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
        """Full states and edge flows at dynamic states ``XD`` (one row per time).

        A measurement: this hold's algebraic guess, the warm start and the factorization
        are left as they were.
        """
        model, s = self.model, self.s
        n = model.n_states
        XD = np.asarray(XD, dtype=float)
        if self.constant_sinks:
            XS = self.z[n:].copy()  # one vector for every point
        else:
            XS = np.array([model.sink_values(t) for t in times])
        if not s.supported or self.lu is None:
            pairs = [model.full_state_and_flows(xd, self.u, self._sinks_at(XS, p), self.warm)
                     for p, xd in enumerate(XD)]
            return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        Z = np.empty((XD.shape[0], n + model.n_sinks))
        Z[:, s.alg] = self.z[s.alg]
        Z[:, s.dyn] = XD
        Z[:, n:] = XS
        A = self._batch_parameters(XD, XS)
        flows = np.empty((XD.shape[0], model.n_edges))
        if self._sparse_lu is None:
            self._sparse_lu = pack_factors(*self.lu)
        ok = full_states_and_flows(Z, self.u, A, s.ints, s.floats, s.alg,
                                   s.n_algebraic_contributions, *self._sparse_lu,
                                   _TOL, s.e_tails, s.e_heads, s.e_inputs, s.e_coef, n, flows)
        for p in np.flatnonzero(~ok):
            Z[p, :n], flows[p] = model.full_state_and_flows(XD[p], self.u,
                                                            self._sinks_at(XS, p), self.warm)
        return Z[:, :n], flows

    @staticmethod
    def _sinks_at(XS: np.ndarray, p: int) -> np.ndarray:
        """The sinks at point ``p`` (``XS`` a row per point, or one constant vector)."""
        return XS[p] if XS.ndim == 2 else XS


__all__ = ["AlgebraicSolveError", "HoldFunctions"]
