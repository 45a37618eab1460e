"""The plant's right-hand side and Jacobian for one held input, through compiled kernels.

:class:`HoldFunctions` is what :class:`ccdmpc.model.plant.Plant` hands to BDF for one hold:
everything that depends on the input alone (input-only edge parameters, the factorization
of the algebraic Jacobian) is computed once, and each call evaluates only the nonlinear
parameters that read a state (compiled, :mod:`ccdmpc.model.compiled_parameters`, when the
problem's functions allow it; else in Python), then one compiled pass
(:mod:`ccdmpc.model.compiled`). The Python path of :class:`GraphModel` stays the oracle
and the fallback (when the one-step algebraic solve fails its acceptance test, or when a
parameter reads an algebraic state).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import lapack

from ccdmpc.model.compiled import (
    algebraic_jacobian,
    full_states_and_flows,
    jacobian_kernel,
    rhs_kernel,
)
from ccdmpc.model.compiled_parameters import (
    compile_parameters,
    evaluate_point,
    evaluate_rows,
)
from ccdmpc.model.graph_model import AlgebraicSolveError, GraphModel
from ccdmpc.model.sparse_lu import pack_factors

_TOL = 1e-10  # GraphModel.solve_algebraic's default acceptance
_getrf = lapack.dgetrf


class _Structure:
    """Design-independent arrays of a model, packed for the kernels (built once)."""

    def __init__(self, model: GraphModel) -> None:
        n = model.n_states
        # the algebraic rows' contributions first (stable: each row keeps its order)
        order = np.argsort(~model.algebraic[model._c_rows], kind="stable")
        new_position = np.empty_like(order)
        new_position[order] = np.arange(order.size)
        self.n_algebraic_contributions = int(model.algebraic[model._c_rows].sum())
        self.ints = np.ascontiguousarray(np.vstack([
            model._c_rows64, model._c_edges64, model._c_tails, model._c_heads,
            model._c_inputs]).astype(np.int64)[:, order])
        self.floats = np.ascontiguousarray(
            np.column_stack([model._c_signs, model._c_coef])[order])
        self.dyn = model.dynamic_index.astype(np.int64)
        self.alg = model.algebraic_index.astype(np.int64)
        self.header = np.array([n, model.n_edges, model.n_inputs, self.alg.size,
                                self.n_algebraic_contributions], dtype=np.int64)
        pos = np.full(n, -1)
        pos[model.dynamic_index] = np.arange(model.dynamic_index.size)
        self.alg_pos = np.full(n, -1, dtype=np.int64)
        self.alg_pos[self.alg] = np.arange(self.alg.size)
        # a parameter reading an algebraic state cannot be evaluated before the solve
        self.supported = not model._alpha_reads_algebraic
        self.input_only, self.state_params = [], []
        g_rows, g_cols, g_contrib, g_slot = [], [], [], []
        slot = 0
        for j, param, is_input, idx in model._nonlinear_edges_py:
            if all(is_input):
                self.input_only.append((j, param.function, idx))
                continue
            # each argument: (0, i) input i, (1, k) dynamic state k, (2, s) sink s
            getters = [(0, i) if inp else ((1, int(pos[i])) if i < n else (2, i - n))
                       for inp, i in zip(is_input, idx, strict=True)]
            grad_slots = []
            for k, (inp, i) in enumerate(zip(is_input, idx, strict=True)):
                if inp or i >= n:
                    continue
                for c in model._c_nonlinear[j]:
                    g_rows.append(model._c_rows[c])
                    g_cols.append(i)
                    g_contrib.append(new_position[c])
                    g_slot.append(slot)
                grad_slots.append((k, slot))
                slot += 1
            self.state_params.append((j, param.function, param.gradient,
                                      [(s_, int(i)) for s_, i in getters], grad_slots))
        self.n_slots = slot
        self.g_rows = np.array(g_rows, dtype=np.int64)
        self.g_cols = np.array(g_cols, dtype=np.int64)
        self.g_contrib = np.array(g_contrib, dtype=np.int64)
        self.g_slot = np.array(g_slot, dtype=np.int64)
        self.caps = [(i, int(pos[i]), p.function, p.gradient) for i, p in
                     model._nonlinear_caps]
        self.evaluate, self.gradients = _generated_parameters(self.state_params, self.caps)
        #: the compiled ``evaluate`` (:mod:`ccdmpc.model.compiled_parameters`): its address,
        #: 0 when the parameters stay Python, and why; checked against Python once
        self.parameters_address, self.parameters_reason = (
            compile_parameters(self.state_params, self.caps) if self.supported and
            not any(callable(sink.value) for sink in model.graph.sinks)
            else (0, "not a compiled right-hand side (or a sink varies in time)"))
        self.parameters_checked = False
        # the structure of df/dx among the states: which dynamic columns reach the
        # algebraic rows, and where the dynamic rows read algebraic columns
        struct = np.zeros((n, n), dtype=bool)
        rows, tails, heads = model._c_rows, model._c_tails, model._c_heads
        struct[rows[tails < n], tails[tails < n]] = True
        struct[rows[heads < n], heads[heads < n]] = True
        struct[self.g_rows, self.g_cols] = True
        self.ad_columns = np.flatnonzero(
            struct[np.ix_(self.alg, self.dyn)].any(axis=0)).astype(np.int64)
        self.da_rows, self.da_cols = (v.astype(np.int64) for v in
                                      np.nonzero(struct[np.ix_(self.dyn, self.alg)]))
        self.e_tails, self.e_heads = model._f_tails, model._f_heads
        self.e_inputs, self.e_coef = model._f_inputs, model._f_coef
        self.vectorizes: dict[int, bool] = {}


def _generated_parameters(state_params, caps):
    """Python functions ``evaluate(x, u, s, a, c, psi, psi_c)``, writing every
    state-dependent ``psi * alpha`` into ``a`` and capacitance into ``c``, and
    ``gradients(x, u, s, g, dc, psi, psi_c)``, writing their partials in the states.

    Generated once per model: straight-line calls with the argument indices as literals
    (a generic loop over the parameters costs as much again as the calls themselves).
    """
    names = {}
    value = ["def evaluate(x, u, s, a, c, psi, psi_c):"]
    gradient = ["def gradients(x, u, s, g, dc, psi, psi_c):"]
    sources = ("u", "x", "s")
    for j, function, grad, getters, slots in state_params:
        names[f"f{j}"], names[f"g{j}"] = function, grad
        args = ", ".join(f"{sources[src]}[{i}]" for src, i in getters)
        value.append(f"    a[{j}] = f{j}({args}) * psi[{j}]")
        if slots:
            gradient.append(f"    d = g{j}({args})")
            gradient.extend(f"    g[{slot}] = d[{k}] * psi[{j}]" for k, slot in slots)
    for i, k, function, grad in caps:
        names[f"c{i}"], names[f"dc{i}"] = function, grad
        value.append(f"    c[{i}] = c{i}(x[{k}]) * psi_c[{i}]")
        gradient.append(f"    dc[{i}] = dc{i}(x[{k}])[0] * psi_c[{i}]")
    source = "\n".join([*value, "    return None", *gradient, "    return None"])
    exec(compile(source, "<ccdmpc parameters>", "exec"), names)  # noqa: S102
    return names["evaluate"], names["gradients"]


def _vectorizes(function, args, n: int) -> bool:
    """Whether ``function`` evaluates elementwise on arrays (checked once per model on
    the first points it meets: the same values as scalar calls, to rounding)."""
    k = min(n, 4)
    columns = [np.broadcast_to(np.asarray(v, dtype=float), (n,))[:k] for v in args]
    if not any(np.ndim(v) for v in args):
        return False
    try:
        values = np.broadcast_to(np.asarray(function(*[v if np.ndim(a) else float(v[0])
                                                       for v, a in zip(columns, args,
                                                                       strict=True)]),
                                            dtype=float), (k,))
    except (TypeError, ValueError):
        return False
    scalar = [float(function(*[float(v[q]) for v in columns])) for q in range(k)]
    return bool(np.allclose(values, scalar, rtol=1e-12, atol=0.0))


class HoldFunctions:
    """Right-hand side, Jacobian and dense flows of ``model`` with the input ``u`` held.

    Parameters
    ----------
    model : GraphModel
    u : ndarray
        The held input.
    """

    def __init__(self, model: GraphModel, u: np.ndarray) -> None:
        self.model = model
        self.u = np.array(u, dtype=float)
        self.s = s = model.derived("compiled_structure", _Structure)
        n, ne, nu, na = model.n_states, model.n_edges, model.n_inputs, s.alg.size
        self.z = np.zeros(n + model.n_sinks)
        self.z[s.alg] = model._x_alg_guess
        xs0 = model.sink_values(0.0)
        self.constant_sinks = not model._sink_functions
        self.z[n:] = xs0
        self.u_list = self.u.tolist()
        self.sink_list = xs0.tolist()
        # P = [psi * alpha per edge | capacitance per state | u | algebraic LU, row-major]
        self.P = np.empty(ne + n + nu + na * na)
        self.a, self.c = self.P[:ne], self.P[ne:ne + n]
        self._lu_view = self.P[ne + n + nu:]
        self.P[ne + n:ne + n + nu] = self.u
        alpha = model._alpha_base.copy()
        for j, function, idx in s.input_only:
            alpha[j] = float(function(*[self.u_list[i] for i in idx]))
        self.a[:] = alpha * model.psi
        self.c[:] = model._c_base * model.psi_c
        self.psi, self.psi_c = model.psi.tolist(), model.psi_c.tolist()
        self.psi_array = np.ascontiguousarray(model.psi, dtype=float)
        self.psi_c_array = np.ascontiguousarray(model.psi_c, dtype=float)
        self.lu_ready = np.zeros(1, dtype=np.int64)  # the compiled loop's "self.lu is set"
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
        """Take the algebraic Jacobian's LU at this input (the Python solve caches it)."""
        cached = self.model._alg_lu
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
        solve would (and cache it there); False when it is not finite or singular."""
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
        self.model._alg_lu = (self.u.tobytes(), (lu, piv))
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
        x, f = model.solve_algebraic(x, self.u, self.z[n:])
        self.z[:n] = x
        self.work[:n] = f
        dx[:] = f[s.dyn] / self.c[s.dyn]
        self._set_factorization()

    def compiled_rhs_parts(self, xd: np.ndarray):
        """What :func:`ccdmpc.model.bdf_steps.run_steps` needs to run :func:`rhs_kernel` in
        its compiled loop: ``(z, P, idx, ints, floats, tol, work, parameters)``, or None
        when this model's right-hand side is not compiled. ``parameters`` is
        ``(address, u, sinks, psi, psi_c, lu_ready)``: the compiled parameters' address
        (0: the loop calls back for them) and what they read; ``xd`` is the hold's start."""
        s = self.s
        if not s.supported:
            return None
        address = s.parameters_address
        if address and not s.parameters_checked:
            s.parameters_checked = True
            if not self._compiled_parameters_agree(xd):
                s.parameters_address = address = 0
        parameters = (address, self.u, self.z[self.model.n_states:], self.psi_array,
                      self.psi_c_array, self.lu_ready)
        return self.z, self.P, self.idx, s.ints, s.floats, _TOL, self.work, parameters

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

    # -- what BDF calls ------------------------------------------------------------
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
        """Leave the model's algebraic warm start where this hold's last solve ended."""
        self.model._x_alg_guess = self.z[self.s.alg].copy()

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
                s.vectorizes[j] = _vectorizes(function, args, k)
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

        A measurement: this hold's warm start, the model's and the factorization are left
        as they were.
        """
        model, s = self.model, self.s
        n = model.n_states
        XD = np.asarray(XD, dtype=float)
        if self.constant_sinks:
            XS = self.z[n:].copy()  # one vector for every point
        else:
            XS = np.array([model.sink_values(t) for t in times])
        if not s.supported or self.lu is None:
            pairs = [model.full_state_and_flows(xd, self.u, self._sinks_at(XS, p))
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
            Z[p, :n], flows[p] = model.full_state_and_flows(XD[p], self.u, self._sinks_at(XS, p))
        return Z[:, :n], flows

    @staticmethod
    def _sinks_at(XS: np.ndarray, p: int) -> np.ndarray:
        """The sinks at point ``p`` (``XS`` a row per point, or one constant vector)."""
        return XS[p] if XS.ndim == 2 else XS


__all__ = ["AlgebraicSolveError", "HoldFunctions"]
