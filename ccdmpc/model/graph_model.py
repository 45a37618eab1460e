"""A frozen, numeric graph-based model ``Psi_c C(x) dx/dt = -M Psi y`` (Eqs. 2-3).

States ``x`` are the composed system's internal vertices; ``x_s`` are its sinks; ``z = [x,
x_s]``. Rows of type-2 vertices are divided by their own state (so ``c dx/dt = f``), which
makes the algebraic (zero-capacitance) rows linear in the algebraic states for the usual
effort-times-flow edges; those are solved by Newton's method with the analytic Jacobian
(one step when they are linear) at every evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ccdmpc.graph.composed import ComposedGraph
from ccdmpc.graph.errors import ModelDeclarationError
from ccdmpc.graph.nonlinear import Nonlinear
from ccdmpc.model.algebraic import AlgebraicSolveError, AlgebraicStates
from ccdmpc.model.contributions import (
    contribution_coefficients,
    edge_flows_into,
    flow_coefficients,
)
from ccdmpc.model.flow_queries import FlowQueries
from ccdmpc.model.flows import (
    DIVISIBLE_BY_HEAD,
    DIVISIBLE_BY_TAIL,
    FULL,
    PER_HEAD,
    PER_TAIL,
    FlowKernel,
)

__all__ = ["AlgebraicSolveError", "GraphModel", "ModelEvaluation"]

@dataclass(frozen=True)
class ModelEvaluation:
    """Everything computed at one point ``(x, u, x_s)``.

    Attributes
    ----------
    x : ndarray
        Full state (algebraic states consistent when produced by ``consistent``).
    residual : ndarray
        ``f = -M Psi y`` per vertex (type-2 rows divided by their state), W.
    capacitance : ndarray
        ``Psi_c C(x)`` per vertex (0 for algebraic vertices).
    flows : ndarray
        Edge power flows ``Psi y``, W.
    """

    x: np.ndarray
    residual: np.ndarray
    capacitance: np.ndarray
    flows: np.ndarray


class GraphModel(AlgebraicStates, FlowQueries):
    """Numeric model frozen from a :class:`ComposedGraph`.

    Parameters
    ----------
    graph : ComposedGraph
        The composed system.
    design : mapping, optional
        Design-variable values by name; missing ones take their nominal value.
    quasi_steady : iterable of int, optional
        Indices of dynamic vertices to treat as algebraic (their capacitance set to zero:
        a singular-perturbation reduction of modes far faster than anything observed).
        A quasi-steady vertex's balance is divided by its own state when every edge
        touching it allows that, as a type-2 row is. See :meth:`with_quasi_steady`.
    """

    def __init__(self, graph: ComposedGraph, design: Mapping[str, float] | None = None,
                 quasi_steady=()):
        self.graph = graph
        self.n_states = len(graph.vertices)
        self.n_sinks = len(graph.sinks)
        self.n_edges = len(graph.edges)
        self.n_inputs = len(graph.inputs)
        self.state_names = tuple(v.label for v in graph.vertices)
        self.state_units = tuple(v.unit for v in graph.vertices)
        self.sink_names = tuple(s.label for s in graph.sinks)
        self.input_names = tuple(s.name for s in graph.inputs)
        self.edge_names = tuple(e.label for e in graph.edges)
        self.vertex_types = np.array([v.type for v in graph.vertices], dtype=int)
        self.algebraic = np.array([v.is_algebraic for v in graph.vertices], dtype=bool)
        self.quasi_steady = np.zeros(self.n_states, dtype=bool)
        for i in quasi_steady:
            if not 0 <= int(i) < self.n_states or self.algebraic[int(i)]:
                raise ValueError(f"{graph.name}: quasi-steady vertex {i} is not a dynamic "
                                 "state")
            self.quasi_steady[int(i)] = True
        self.algebraic |= self.quasi_steady
        self.algebraic_index = np.flatnonzero(self.algebraic)
        self.dynamic_index = np.flatnonzero(~self.algebraic)
        self.initial_state = np.array([v.initial for v in graph.vertices], dtype=float)
        self._build_capacitances()
        self._build_edges()
        self._build_contributions()
        self.design_names = tuple(d.name for d in graph.design_variables)
        self.input_lower = np.array([s.lower for s in graph.inputs])
        self.input_upper = np.array([s.upper for s in graph.inputs])
        self.input_nominal = np.array([s.nominal for s in graph.inputs])
        self._set_design(design or {})

    # -- structure ------------------------------------------------------------------
    def _build_capacitances(self) -> None:
        c = np.zeros(self.n_states)
        self._nonlinear_caps: list[tuple[int, Nonlinear]] = []
        for i, v in enumerate(self.graph.vertices):
            if self.quasi_steady[i]:
                continue
            if isinstance(v.capacitance, Nonlinear):
                self._nonlinear_caps.append((i, v.capacitance))
            else:
                c[i] = float(v.capacitance)
        self._c_base = c

    def _build_edges(self) -> None:
        edges = self.graph.edges
        self.edge_types = np.array([e.type for e in edges], dtype=int)
        self.edge_tail = np.array([e.tail for e in edges], dtype=int)
        self.edge_head = np.array([e.head for e in edges], dtype=int)
        self.edge_input = np.array([e.input for e in edges], dtype=int)
        self._has_input = self.edge_input >= 0
        self._input_safe = np.where(self._has_input, self.edge_input, 0)
        self._alpha_base = np.array(
            [np.nan if isinstance(e.alpha, Nonlinear) else float(e.alpha) for e in edges]
        )
        self._nonlinear_edges = []
        for j, e in enumerate(edges):
            if isinstance(e.alpha, Nonlinear):
                kinds = np.array([k == "input" for k, _ in e.alpha_arguments], dtype=bool)
                idx = np.array([i for _, i in e.alpha_arguments], dtype=int)
                self._nonlinear_edges.append((j, e.alpha, kinds, idx))
        self._nonlinear_edges_py = [(j, p, k.tolist(), i.tolist())
                                    for j, p, k, i in self._nonlinear_edges]
        algebraic = set(np.flatnonzero(self.algebraic).tolist())
        self._alpha_reads_algebraic = any(
            not inp and i in algebraic for _, _, kinds, idx in self._nonlinear_edges_py
            for inp, i in zip(kinds, idx, strict=True))
        self._kernel = FlowKernel(self.edge_types)

    def _divisible_quasi_steady(self) -> np.ndarray:
        """Quasi-steady vertices whose every incident edge has a factor of their state."""
        ok = self.quasi_steady.copy()
        for e in self.graph.edges:
            for vertex, allowed in ((e.tail, DIVISIBLE_BY_TAIL), (e.head, DIVISIBLE_BY_HEAD)):
                if vertex < self.n_states and e.type not in allowed:
                    ok[vertex] = False
        return ok

    def _build_contributions(self) -> None:
        rows, cols, modes, signs = [], [], [], []
        divide_qs = self._divisible_quasi_steady()
        for j, e in enumerate(self.graph.edges):
            for vertex, sign, mode, allowed in (
                (e.tail, -1.0, PER_TAIL, DIVISIBLE_BY_TAIL),
                (e.head, 1.0, PER_HEAD, DIVISIBLE_BY_HEAD),
            ):
                if vertex >= self.n_states:
                    continue
                if self.vertex_types[vertex] == 2:
                    if e.type not in allowed:
                        raise ModelDeclarationError(
                            f"{self.graph.name}: vertex {self.state_names[vertex]} is type 2 "
                            f"(C = c x) but edge {e.label} (type {e.type}) has no factor of its "
                            "state to divide by"
                        )
                elif not divide_qs[vertex]:
                    mode = FULL
                rows.append(vertex)
                cols.append(j)
                modes.append(mode)
                signs.append(sign)
        self._c_rows = np.array(rows, dtype=int)
        self._c_edges = np.array(cols, dtype=int)
        self._c_modes = np.array(modes, dtype=int)
        self._c_signs = np.array(signs)
        self._c_nonlinear = {
            j: np.flatnonzero(self._c_edges == j) for j, *_ in self._nonlinear_edges
        }
        # the compiled residual pass (ccdmpc.model.contributions)
        self._c_tails = self.edge_tail[self._c_edges].astype(np.int64)
        self._c_heads = self.edge_head[self._c_edges].astype(np.int64)
        self._c_inputs = self.edge_input[self._c_edges].astype(np.int64)
        self._c_rows64 = self._c_rows.astype(np.int64)
        self._c_edges64 = self._c_edges.astype(np.int64)
        self._c_coef = contribution_coefficients(self._kernel, self._c_edges, self._c_modes)
        # the compiled flow pass: an edge whose type multiplies by an input it lacks is 0
        self._f_coef = flow_coefficients(self._kernel)
        self._f_coef[self._kernel.uses_u & ~self._has_input] = 0.0
        self._f_inputs = np.where(self._kernel.uses_u, self.edge_input, -1).astype(np.int64)
        self._f_tails = self.edge_tail.astype(np.int64)
        self._f_heads = self.edge_head.astype(np.int64)

    def with_quasi_steady(self, indices) -> GraphModel:
        """A copy of this model (same design) with ``indices`` made quasi-steady too."""
        extra = set(int(i) for i in indices) | set(np.flatnonzero(self.quasi_steady).tolist())
        return GraphModel(self.graph, self.design, quasi_steady=sorted(extra))

    # -- design -----------------------------------------------------------------------
    def derived(self, key: str, build):
        """A structure that a layer above derives from this model (the linearization's
        Jacobian pattern, say): ``build(self)`` runs once per model and key, then is kept."""
        cache = self.__dict__.setdefault("_derived", {})
        if key not in cache:
            cache[key] = build(self)
        return cache[key]

    def with_design(self, design: Mapping[str, float]) -> GraphModel:
        """A new model of the same graph and quasi-steady set with ``design``'s values (the
        variables it does not name keep this model's); this model is left as it is."""
        return GraphModel(self.graph, {**self.design, **design},
                          quasi_steady=np.flatnonzero(self.quasi_steady))

    def _set_design(self, design: Mapping[str, float]) -> None:
        """Set design-variable values (Eq. 3), the others nominal: ``Psi_c`` and ``Psi``.
        Only the constructor calls it: a model with another design is another model."""
        values = {d.name: d.nominal for d in self.graph.design_variables}
        for name, value in design.items():
            if name not in values:
                raise KeyError(f"unknown design variable {name!r}; known: {list(values)}")
            values[name] = float(value)
        self.design = values
        psi_c = np.ones(self.n_states)
        psi = np.ones(self.n_edges)
        for i, scalings in self.graph.capacitance_scalings.items():
            for s in scalings:
                psi_c[i] *= s.factor(values[s.factor.variable])
        for j, scalings in self.graph.edge_scalings.items():
            for s in scalings:
                psi[j] *= s.factor(values[s.factor.variable])
        self.psi_c = psi_c
        self.psi = psi

    # -- sinks ------------------------------------------------------------------------
    def sink_values(self, t: float) -> np.ndarray:
        """External-state vector ``x_s(t)`` (constant sinks are stored once)."""
        if getattr(self, "_sink_constant", None) is None:
            self._sink_constant = np.array([0.0 if callable(s.value) else float(s.value)
                                            for s in self.graph.sinks])
            self._sink_functions = [(k, s.value) for k, s in enumerate(self.graph.sinks)
                                    if callable(s.value)]
        out = self._sink_constant.copy()
        for k, function in self._sink_functions:
            out[k] = function(t)
        return out

    # -- evaluation -------------------------------------------------------------------
    def _alphas(self, z: np.ndarray, u: np.ndarray, gradients: bool = True):
        alpha = self._alpha_base.copy()
        grads = []
        if not self._nonlinear_edges:
            return alpha, grads
        zl, ul = z.tolist(), u.tolist()  # Python floats: fast scalar math in the functions
        for j, param, is_input, idx in self._nonlinear_edges_py:
            args = [ul[i] if inp else zl[i] for inp, i in zip(is_input, idx, strict=True)]
            if gradients:
                value, grad = param.value_and_gradient(*args)
                grads.append(grad)
            else:
                value = float(param.function(*args))
            alpha[j] = value
        return alpha, grads

    def _edge_inputs(self, u: np.ndarray) -> np.ndarray:
        if self.n_inputs == 0:
            return np.zeros(self.n_edges)
        return np.where(self._has_input, u[self._input_safe], 0.0)

    def capacitances(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Psi_c C(x)`` and its derivative with respect to each vertex's own state."""
        c = self._c_base.copy()
        dc = np.zeros(self.n_states)
        for i, param in self._nonlinear_caps:
            value, grad = param.value_and_gradient(x[i])
            c[i], dc[i] = value, grad[0]
        return c * self.psi_c, dc * self.psi_c

    def capacitance_constants(self) -> np.ndarray:
        """``Psi_c c`` of every vertex with a constant capacitance value (0 elsewhere)."""
        return self._c_base * self.psi_c

    def capacitance_curves(self) -> list[tuple[int, Nonlinear]]:
        """``(vertex index, curve)`` of every dynamic vertex whose capacitance is a curve."""
        return list(self._nonlinear_caps)

    def edge_flows(self, x: np.ndarray, u: np.ndarray, xs: np.ndarray) -> np.ndarray:
        """Power flows ``Psi y`` of every edge, W (one compiled pass)."""
        z = np.concatenate([x, xs])
        u = np.asarray(u, dtype=float)
        alpha, _ = self._alphas(z, u, gradients=False)
        out = np.empty(self.n_edges)
        edge_flows_into(z, u, alpha * self.psi, self._f_tails, self._f_heads, self._f_inputs,
                        self._f_coef, out)
        return out

    def residual(self, x: np.ndarray, u: np.ndarray, xs: np.ndarray) -> np.ndarray:
        """``f(x, u, x_s) = -M Psi y`` per vertex (type-2 rows divided by their state)."""
        return self._residual_with_scale(x, u, xs)[0]

    def residual_and_jacobian(self, x, u, xs):
        """``f`` and its sparse Jacobians ``df/dx``, ``df/du``, ``df/dx_s`` (CSR)."""
        f, (rows, cols, vals) = self._evaluate(x, u, xs, jacobian=True)
        n_z = self.n_states + self.n_sinks
        n_col = n_z + self.n_inputs
        jac = sp.csr_matrix((vals, (rows, cols)), shape=(self.n_states, n_col))
        return f, jac[:, : self.n_states], jac[:, n_z:], jac[:, self.n_states : n_z]

    # -- fixed-pattern Jacobian (for parameterized QPs and fast linearization) ------
    def _pattern(self):
        if getattr(self, "_pattern_cache", None) is None:
            x0 = np.ones(self.n_states)
            _, (rows, cols, _) = self._evaluate(x0, np.ones(self.n_inputs), np.ones(self.n_sinks),
                                                jacobian=True)
            # every vertex's diagonal is in the pattern (type-3 correction, reductions)
            rows = np.concatenate([rows, np.arange(self.n_states)])
            cols = np.concatenate([cols, np.arange(self.n_states)])
            n_col = self.n_states + self.n_sinks + self.n_inputs
            linear = rows * n_col + cols
            unique, inverse = np.unique(linear, return_inverse=True)
            self._pattern_cache = (unique // n_col, unique % n_col, inverse, n_col)
        return self._pattern_cache

    def jacobian_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Structural nonzeros ``(rows, cols)`` of ``[df/dx, df/dx_s, df/du]``."""
        rows, cols, _, _ = self._pattern()
        return rows, cols

    def residual_and_jacobian_values(self, x, u, xs):
        """``f`` and the Jacobian values on :meth:`jacobian_pattern` (duplicates summed)."""
        rows, _, inverse, _ = self._pattern()
        f, (_, _, vals) = self._evaluate(x, u, xs, jacobian=True)
        vals = np.concatenate([vals, np.zeros(self.n_states)])
        return f, np.bincount(inverse, weights=vals, minlength=rows.size)

    def _evaluate(self, x, u, xs, jacobian: bool):
        z = np.concatenate([x, xs])
        u = np.asarray(u, dtype=float)
        alpha, grads = self._alphas(z, u, gradients=jacobian)
        a = alpha * self.psi
        uu = self._edge_inputs(u)
        P, dT, dH, dU = self._kernel.evaluate(z[self.edge_tail], z[self.edge_head], uu,
                                              derivatives=jacobian)
        e, m = self._c_edges, self._c_modes
        w = self._c_signs * a[e]
        f = np.bincount(self._c_rows, weights=w * P[m, e], minlength=self.n_states)
        if not jacobian:
            return f, None
        n_z = self.n_states + self.n_sinks
        rows = [self._c_rows, self._c_rows]
        cols = [self.edge_tail[e], self.edge_head[e]]
        vals = [w * dT[m, e], w * dH[m, e]]
        has_u = self._has_input[e]
        rows.append(self._c_rows[has_u])
        cols.append(n_z + self.edge_input[e][has_u])
        vals.append((w * dU[m, e])[has_u])
        for (j, _param, is_input, idx), grad in zip(self._nonlinear_edges, grads, strict=True):
            contrib = self._c_nonlinear[j]
            base = self._c_signs[contrib] * self.psi[j] * P[m[contrib], j]
            for k in range(idx.size):
                col = n_z + idx[k] if is_input[k] else idx[k]
                rows.append(self._c_rows[contrib])
                cols.append(np.full(contrib.size, col))
                vals.append(base * grad[k])
        return f, (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals))

    def evaluate(self, x, u, xs) -> ModelEvaluation:
        """Residual, capacitances and flows at ``(x, u, x_s)``."""
        c, _ = self.capacitances(x)
        return ModelEvaluation(
            x=np.asarray(x, float), residual=self.residual(x, u, xs), capacitance=c,
            flows=self.edge_flows(x, u, xs),
        )
