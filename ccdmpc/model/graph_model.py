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
from ccdmpc.graph.nonlinear import Nonlinear
from ccdmpc.model.algebraic import AlgebraicSolveError, AlgebraicStates
from ccdmpc.model.contributions import edge_flows_into
from ccdmpc.model.flow_queries import FlowQueries
from ccdmpc.model.packed import PackedModel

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
        self.edge_types = np.array([e.type for e in graph.edges], dtype=int)
        self.edge_tail = np.array([e.tail for e in graph.edges], dtype=int)
        self.edge_head = np.array([e.head for e in graph.edges], dtype=int)
        self.edge_input = np.array([e.input for e in graph.edges], dtype=int)
        #: the structure and constants every numeric pass reads (:mod:`ccdmpc.model.packed`)
        self.packed = PackedModel.of(self)
        self.design_names = tuple(d.name for d in graph.design_variables)
        self.input_lower = np.array([s.lower for s in graph.inputs])
        self.input_upper = np.array([s.upper for s in graph.inputs])
        self.input_nominal = np.array([s.nominal for s in graph.inputs])
        self._set_design(design or {})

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
        out = self.packed.sink_constants.copy()
        for k, function in self.packed.sink_functions:
            out[k] = function(t)
        return out

    # -- evaluation -------------------------------------------------------------------
    def _alphas(self, z: np.ndarray, u: np.ndarray, gradients: bool = True):
        alpha = self.packed.alpha_base.copy()
        grads = []
        if not self.packed.nonlinear_edges:
            return alpha, grads
        zl, ul = z.tolist(), u.tolist()  # Python floats: fast scalar math in the functions
        for j, param, is_input, idx in self.packed.nonlinear_edges_py:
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
        return np.where(self.packed.has_input, u[self.packed.input_safe], 0.0)

    def capacitances(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Psi_c C(x)`` and its derivative with respect to each vertex's own state."""
        c = self.packed.capacitance_base.copy()
        dc = np.zeros(self.n_states)
        for i, param in self.packed.nonlinear_capacitances:
            value, grad = param.value_and_gradient(x[i])
            c[i], dc[i] = value, grad[0]
        return c * self.psi_c, dc * self.psi_c

    def capacitance_constants(self) -> np.ndarray:
        """``Psi_c c`` of every vertex with a constant capacitance value (0 elsewhere)."""
        return self.packed.capacitance_base * self.psi_c

    def capacitance_curves(self) -> list[tuple[int, Nonlinear]]:
        """``(vertex index, curve)`` of every dynamic vertex whose capacitance is a curve."""
        return list(self.packed.nonlinear_capacitances)

    def edge_flows(self, x: np.ndarray, u: np.ndarray, xs: np.ndarray) -> np.ndarray:
        """Power flows ``Psi y`` of every edge, W (one compiled pass)."""
        z = np.concatenate([x, xs])
        u = np.asarray(u, dtype=float)
        alpha, _ = self._alphas(z, u, gradients=False)
        out = np.empty(self.n_edges)
        f = self.packed.flows
        edge_flows_into(z, u, alpha * self.psi, f.tails, f.heads, f.inputs, f.coef, out)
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
        packed, c = self.packed, self.packed.contributions
        P, dT, dH, dU = packed.kernel.evaluate(z[self.edge_tail], z[self.edge_head], uu,
                                               derivatives=jacobian)
        e, m = c.edges, c.modes
        w = c.signs * a[e]
        f = np.bincount(c.rows, weights=w * P[m, e], minlength=self.n_states)
        if not jacobian:
            return f, None
        n_z = self.n_states + self.n_sinks
        rows = [c.rows, c.rows]
        cols = [self.edge_tail[e], self.edge_head[e]]
        vals = [w * dT[m, e], w * dH[m, e]]
        has_u = packed.has_input[e]
        rows.append(c.rows[has_u])
        cols.append(n_z + self.edge_input[e][has_u])
        vals.append((w * dU[m, e])[has_u])
        for (j, _param, is_input, idx), grad in zip(packed.nonlinear_edges, grads, strict=True):
            contrib = c.nonlinear[j]
            base = c.signs[contrib] * self.psi[j] * P[m[contrib], j]
            for k in range(idx.size):
                col = n_z + idx[k] if is_input[k] else idx[k]
                rows.append(c.rows[contrib])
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
