"""A model's right-hand-side structure, packed once for the compiled kernels.

:class:`HoldStructure` is what every :class:`ccdmpc.model.hold_functions.HoldFunctions` of
one model shares (``model.derived("compiled_structure", HoldStructure)``): the
vertex-edge contributions in the kernels' layout, the state-dependent nonlinear parameters
with their argument indices (as generated Python functions, and compiled when the
problem's functions allow it, :mod:`ccdmpc.model.compiled_parameters`), and the Jacobian's
structure.
"""

from __future__ import annotations

import numpy as np

from ccdmpc.model.compiled_parameters import argument_list, compile_parameters, value_lines
from ccdmpc.model.graph_model import GraphModel


class HoldStructure:
    """Design-independent arrays of a model, packed for the kernels (built once)."""

    def __init__(self, model: GraphModel) -> None:
        n = model.n_states
        packed, c = model.packed, model.packed.contributions
        # the algebraic rows' contributions first (stable: each row keeps its order)
        order = np.argsort(~model.algebraic[c.rows], kind="stable")
        new_position = np.empty_like(order)
        new_position[order] = np.arange(order.size)
        self.n_algebraic_contributions = int(model.algebraic[c.rows].sum())
        self.ints = np.ascontiguousarray(np.vstack([
            c.rows64, c.edges64, c.tails, c.heads, c.inputs]).astype(np.int64)[:, order])
        self.floats = np.ascontiguousarray(np.column_stack([c.signs, c.coef])[order])
        self.dyn = model.dynamic_index.astype(np.int64)
        self.alg = model.algebraic_index.astype(np.int64)
        self.header = np.array([n, model.n_edges, model.n_inputs, self.alg.size,
                                self.n_algebraic_contributions], dtype=np.int64)
        pos = np.full(n, -1)
        pos[model.dynamic_index] = np.arange(model.dynamic_index.size)
        self.alg_pos = np.full(n, -1, dtype=np.int64)
        self.alg_pos[self.alg] = np.arange(self.alg.size)
        # a parameter reading an algebraic state cannot be evaluated before the solve
        self.supported = not packed.alpha_reads_algebraic
        self.input_only, self.state_params, gradient_terms, self.n_slots = \
            _edge_parameters(model, pos, new_position)
        self.g_rows, self.g_cols, self.g_contrib, self.g_slot = (
            np.array(v, dtype=np.int64) for v in gradient_terms)
        self.caps = [(i, int(pos[i]), p.function, p.gradient) for i, p in
                     packed.nonlinear_capacitances]
        self.evaluate, self.gradients = _generated_parameters(self.state_params, self.caps)
        #: the compiled ``evaluate`` (:mod:`ccdmpc.model.compiled_parameters`): its address,
        #: 0 when the parameters stay Python, and why; checked against Python once
        self.parameters_address, self.parameters_reason = (
            compile_parameters(self.state_params, self.caps) if self.supported and
            not any(callable(sink.value) for sink in model.graph.sinks)
            else (0, "not a compiled right-hand side (or a sink varies in time)"))
        self.parameters_checked = False
        self.ad_columns, self.da_rows, self.da_cols = _jacobian_structure(
            c, n, self.g_rows, self.g_cols, self.alg, self.dyn)
        f = packed.flows
        self.e_tails, self.e_heads, self.e_inputs, self.e_coef = (f.tails, f.heads, f.inputs,
                                                                  f.coef)
        self.vectorizes: dict[int, bool] = {}


def _edge_parameters(model: GraphModel, pos: np.ndarray, new_position: np.ndarray):
    """The nonlinear edge parameters, split: ``(input_only, state_params, (g_rows, g_cols,
    g_contrib, g_slot), n_slots)``.

    ``input_only``: ``(edge, function, input indices)`` of those that read inputs only
    (evaluated once a hold); ``state_params``: ``(edge, function, gradient, getters,
    grad_slots)`` of the others, each argument's getter ``(0, i)`` input ``i``, ``(1, k)``
    dynamic state ``k`` (``pos``: a state's dynamic position), ``(2, s)`` sink ``s``, and per
    state argument a gradient slot; the ``g_*`` lists give each slot's terms of ``df/dx``
    (row, column, contribution at its ``new_position``, slot).
    """
    n, c = model.n_states, model.packed.contributions
    input_only, state_params = [], []
    g_rows, g_cols, g_contrib, g_slot = [], [], [], []
    slot = 0
    for j, param, is_input, idx in model.packed.nonlinear_edges_py:
        if all(is_input):
            input_only.append((j, param.function, idx))
            continue
        getters = [(0, i) if inp else ((1, int(pos[i])) if i < n else (2, i - n))
                   for inp, i in zip(is_input, idx, strict=True)]
        grad_slots = []
        for k, (inp, i) in enumerate(zip(is_input, idx, strict=True)):
            if inp or i >= n:
                continue
            for term in c.nonlinear[j]:
                g_rows.append(c.rows[term])
                g_cols.append(i)
                g_contrib.append(new_position[term])
                g_slot.append(slot)
            grad_slots.append((k, slot))
            slot += 1
        state_params.append((j, param.function, param.gradient,
                             [(s_, int(i)) for s_, i in getters], grad_slots))
    return input_only, state_params, (g_rows, g_cols, g_contrib, g_slot), slot


def _jacobian_structure(c, n: int, g_rows, g_cols, alg, dyn):
    """The structure of ``df/dx`` among the states: which dynamic columns reach the
    algebraic rows (positions), and where the dynamic rows read algebraic columns."""
    struct = np.zeros((n, n), dtype=bool)
    rows, tails, heads = c.rows, c.tails, c.heads
    struct[rows[tails < n], tails[tails < n]] = True
    struct[rows[heads < n], heads[heads < n]] = True
    struct[g_rows, g_cols] = True
    ad_columns = np.flatnonzero(struct[np.ix_(alg, dyn)].any(axis=0)).astype(np.int64)
    da_rows, da_cols = (v.astype(np.int64) for v in np.nonzero(struct[np.ix_(dyn, alg)]))
    return ad_columns, da_rows, da_cols


def _generated_parameters(state_params, caps):
    """Python functions ``evaluate(x, u, s, a, c, psi, psi_c)``, writing every
    state-dependent ``psi * alpha`` into ``a`` and capacitance into ``c``, and
    ``gradients(x, u, s, g, dc, psi, psi_c)``, writing their partials in the states.

    Generated once per model: straight-line calls with the argument indices as literals
    (a generic loop over the parameters costs as much again as the calls themselves).
    """
    names = {}
    value = ["def evaluate(x, u, s, a, c, psi, psi_c):", *value_lines(state_params, caps)]
    gradient = ["def gradients(x, u, s, g, dc, psi, psi_c):"]
    for j, function, grad, getters, slots in state_params:
        names[f"f{j}"], names[f"g{j}"] = function, grad
        if slots:
            gradient.append(f"    d = g{j}({argument_list(getters)})")
            gradient.extend(f"    g[{slot}] = d[{k}] * psi[{j}]" for k, slot in slots)
    for i, k, function, grad in caps:
        names[f"c{i}"], names[f"dc{i}"] = function, grad
        gradient.append(f"    dc[{i}] = dc{i}(x[{k}])[0] * psi_c[{i}]")
    source = "\n".join([*value, "    return None", *gradient, "    return None"])
    exec(compile(source, "<ccdmpc parameters>", "exec"), names)  # noqa: S102
    return names["evaluate"], names["gradients"]


def evaluates_elementwise(function, args, n: int) -> bool:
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


__all__ = ["HoldStructure", "evaluates_elementwise"]
