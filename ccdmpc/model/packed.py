"""A graph model packed for its numeric passes: :class:`PackedModel`.

What every residual, flow and Jacobian evaluation of a
:class:`~ccdmpc.model.graph_model.GraphModel` reads, built once with the model (a design
only scales it, by ``Psi`` and ``Psi_c``): the vertex-edge contributions that the residual
pass sums (:class:`Contributions`), the flow pass's polynomial per edge (:class:`FlowPass`),
the constant and the nonlinear edge parameters and capacitances, and the sinks. The
model's own Python path reads it, and so does its compiled right-hand side
(:mod:`ccdmpc.model.hold_structure`); nothing writes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccdmpc.graph.errors import ModelDeclarationError
from ccdmpc.graph.nonlinear import Nonlinear
from ccdmpc.model.contributions import contribution_coefficients, flow_coefficients
from ccdmpc.model.flows import (
    DIVISIBLE_BY_HEAD,
    DIVISIBLE_BY_TAIL,
    FULL,
    PER_HEAD,
    PER_TAIL,
    FlowKernel,
)


@dataclass(frozen=True)
class Contributions:
    """The terms of the residual ``f = -M Psi y``: one per end of an edge at an internal
    vertex, in edge order (an edge's tail before its head).

    Attributes
    ----------
    rows, edges, modes : ndarray of int
        Each contribution's vertex (its residual row), its edge, and the flow kernel's mode
        it takes (the full flow, or the flow divided by the tail's or the head's state).
    signs : ndarray
        -1 at the edge's tail, +1 at its head.
    nonlinear : dict of int to ndarray
        The contributions of each edge whose parameter is nonlinear.
    tails, heads, inputs, rows64, edges64 : ndarray of int64
        For the compiled passes: the edge's tail, head and input (-1: none), and the rows
        and edges again.
    coef : ndarray, shape (m, 6)
        Each contribution's polynomial in its tail and head states
        (:func:`ccdmpc.model.contributions.contribution_coefficients`).
    """

    rows: np.ndarray
    edges: np.ndarray
    modes: np.ndarray
    signs: np.ndarray
    nonlinear: dict
    tails: np.ndarray
    heads: np.ndarray
    inputs: np.ndarray
    rows64: np.ndarray
    edges64: np.ndarray
    coef: np.ndarray


@dataclass(frozen=True)
class FlowPass:
    """Per edge, what the compiled flow pass reads
    (:func:`ccdmpc.model.contributions.edge_flows_into`).

    Attributes
    ----------
    tails, heads, inputs : ndarray of int64
        The edge's tail, head and input (-1 where its type reads none).
    coef : ndarray, shape (n_edges, 6)
        Its flow's polynomial in the tail and head states (0 where its type multiplies by
        an input the edge lacks).
    """

    tails: np.ndarray
    heads: np.ndarray
    inputs: np.ndarray
    coef: np.ndarray


@dataclass(frozen=True)
class PackedModel:
    """A graph model's structure and constants, packed once (see the module text).

    Attributes
    ----------
    kernel : FlowKernel
        The edge types' flow polynomials and their partial derivatives.
    has_input, input_safe : ndarray
        Whether each edge has an input, and its index (0 where it has none).
    alpha_base : ndarray
        Each edge's constant parameter ``alpha`` (NaN where it is nonlinear).
    nonlinear_edges : list
        ``(edge, Nonlinear, is_input, indices)`` per nonlinear edge parameter: which of its
        arguments are inputs and their indices (into the inputs, else into
        ``z = [x, x_s]``), as arrays.
    nonlinear_edges_py : list
        The same with lists (what generated code and the Python loops read).
    alpha_reads_algebraic : bool
        Whether a nonlinear edge parameter reads an algebraic state.
    capacitance_base : ndarray
        Each vertex's constant capacitance (0 for algebraic, quasi-steady and curved ones).
    nonlinear_capacitances : list
        ``(vertex, Nonlinear)`` per dynamic vertex whose capacitance is a curve.
    contributions : Contributions
    flows : FlowPass
    sink_constants : ndarray
        Each sink's constant value (0 where it is a function of time).
    sink_functions : list
        ``(sink, function of t)`` per sink that varies in time.
    """

    kernel: FlowKernel
    has_input: np.ndarray
    input_safe: np.ndarray
    alpha_base: np.ndarray
    nonlinear_edges: list
    nonlinear_edges_py: list
    alpha_reads_algebraic: bool
    capacitance_base: np.ndarray
    nonlinear_capacitances: list
    contributions: Contributions
    flows: FlowPass
    sink_constants: np.ndarray
    sink_functions: list

    @classmethod
    def of(cls, model) -> PackedModel:
        """Pack ``model`` (a :class:`~ccdmpc.model.graph_model.GraphModel` whose states,
        quasi-steady set and edge arrays are set)."""
        graph = model.graph
        kernel = FlowKernel(model.edge_types)
        has_input = model.edge_input >= 0
        nonlinear_edges = _nonlinear_edges(graph.edges)
        nonlinear_edges_py = [(j, p, k.tolist(), i.tolist()) for j, p, k, i in nonlinear_edges]
        algebraic = set(np.flatnonzero(model.algebraic).tolist())
        capacitance_base, nonlinear_capacitances = _capacitances(model)
        return cls(
            kernel=kernel, has_input=has_input,
            input_safe=np.where(has_input, model.edge_input, 0),
            alpha_base=np.array([np.nan if isinstance(e.alpha, Nonlinear) else float(e.alpha)
                                 for e in graph.edges]),
            nonlinear_edges=nonlinear_edges, nonlinear_edges_py=nonlinear_edges_py,
            alpha_reads_algebraic=any(
                not inp and i in algebraic for _, _, kinds, idx in nonlinear_edges_py
                for inp, i in zip(kinds, idx, strict=True)),
            capacitance_base=capacitance_base, nonlinear_capacitances=nonlinear_capacitances,
            contributions=_contributions(model, kernel, nonlinear_edges),
            flows=_flow_pass(model, kernel, has_input),
            sink_constants=np.array([0.0 if callable(s.value) else float(s.value)
                                     for s in graph.sinks]),
            sink_functions=[(k, s.value) for k, s in enumerate(graph.sinks)
                            if callable(s.value)],
        )


def _nonlinear_edges(edges) -> list:
    out = []
    for j, e in enumerate(edges):
        if isinstance(e.alpha, Nonlinear):
            kinds = np.array([k == "input" for k, _ in e.alpha_arguments], dtype=bool)
            idx = np.array([i for _, i in e.alpha_arguments], dtype=int)
            out.append((j, e.alpha, kinds, idx))
    return out


def _capacitances(model) -> tuple[np.ndarray, list[tuple[int, Nonlinear]]]:
    """The constant capacitances and the curved ones (none for quasi-steady vertices)."""
    c = np.zeros(model.n_states)
    curves: list[tuple[int, Nonlinear]] = []
    for i, v in enumerate(model.graph.vertices):
        if model.quasi_steady[i]:
            continue
        if isinstance(v.capacitance, Nonlinear):
            curves.append((i, v.capacitance))
        else:
            c[i] = float(v.capacitance)
    return c, curves


def _divisible_quasi_steady(model) -> np.ndarray:
    """Quasi-steady vertices whose every incident edge has a factor of their state."""
    ok = model.quasi_steady.copy()
    for e in model.graph.edges:
        for vertex, allowed in ((e.tail, DIVISIBLE_BY_TAIL), (e.head, DIVISIBLE_BY_HEAD)):
            if vertex < model.n_states and e.type not in allowed:
                ok[vertex] = False
    return ok


def _contributions(model, kernel: FlowKernel, nonlinear_edges: list) -> Contributions:
    """The residual's terms; a type-2 vertex's (and a divisible quasi-steady one's) row is
    divided by its own state, so each of its edges must have a factor of it."""
    rows, cols, modes, signs = [], [], [], []
    divide_qs = _divisible_quasi_steady(model)
    for j, e in enumerate(model.graph.edges):
        for vertex, sign, mode, allowed in (
            (e.tail, -1.0, PER_TAIL, DIVISIBLE_BY_TAIL),
            (e.head, 1.0, PER_HEAD, DIVISIBLE_BY_HEAD),
        ):
            if vertex >= model.n_states:
                continue
            if model.vertex_types[vertex] == 2:
                if e.type not in allowed:
                    raise ModelDeclarationError(
                        f"{model.graph.name}: vertex {model.state_names[vertex]} is type 2 "
                        f"(C = c x) but edge {e.label} (type {e.type}) has no factor of its "
                        "state to divide by"
                    )
            elif not divide_qs[vertex]:
                mode = FULL
            rows.append(vertex)
            cols.append(j)
            modes.append(mode)
            signs.append(sign)
    rows, edges = np.array(rows, dtype=int), np.array(cols, dtype=int)
    modes = np.array(modes, dtype=int)
    return Contributions(
        rows=rows, edges=edges, modes=modes, signs=np.array(signs),
        nonlinear={j: np.flatnonzero(edges == j) for j, *_ in nonlinear_edges},
        tails=model.edge_tail[edges].astype(np.int64),
        heads=model.edge_head[edges].astype(np.int64),
        inputs=model.edge_input[edges].astype(np.int64),
        rows64=rows.astype(np.int64), edges64=edges.astype(np.int64),
        coef=contribution_coefficients(kernel, edges, modes))


def _flow_pass(model, kernel: FlowKernel, has_input: np.ndarray) -> FlowPass:
    """The compiled flow pass's arrays: an edge whose type multiplies by an input it lacks
    has no flow."""
    coef = flow_coefficients(kernel)
    coef[kernel.uses_u & ~has_input] = 0.0
    return FlowPass(tails=model.edge_tail.astype(np.int64),
                    heads=model.edge_head.astype(np.int64),
                    inputs=np.where(kernel.uses_u, model.edge_input, -1).astype(np.int64),
                    coef=coef)


__all__ = ["Contributions", "FlowPass", "PackedModel"]
