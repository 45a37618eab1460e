"""Singular-perturbation reduction of the plant: the fastest modes made quasi-steady.

A vehicle's bus and converter capacitances behind 1e-4 ohm links give modes of a few
microseconds (a stiffness ratio of about 4.8e9). Every input jump at a hold boundary
excites them, and BDF then spends about a third of each hold's steps resolving transients
that have decayed long before the first objective sample (10 ms). Setting the capacitance
of the states that carry those modes to zero replaces each transient by its quasi-steady
value; nothing slower than the chosen time constant is touched.

Only vertices whose capacitance and every incident edge parameter are constants are
candidates: a state-, input- or design-dependent parameter can vanish (a pump switched off
leaves a radiator with no conductance), and a mode that is fast at one operating point
need not be fast at another; such a balance made quasi-steady can become degenerate.

The states are chosen one at a time, as in the MPC's model reduction: the state that
participates most in the fastest remaining mode of the (algebraic-eliminated) linearization
is zeroed, until every mode is slower than ``fastest_time_constant_s``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ccdmpc.graph.nonlinear import Nonlinear
from ccdmpc.model.elimination import eliminated_block
from ccdmpc.model.fast_modes import make_fast_modes_quasi_steady
from ccdmpc.model.graph_model import GraphModel


def constant_parameter_vertices(model: GraphModel) -> np.ndarray:
    """Mask of dynamic vertices with a constant capacitance and constant edge parameters."""
    ok = ~model.algebraic & ~model.quasi_steady
    for i, v in enumerate(model.graph.vertices):
        if isinstance(v.capacitance, Nonlinear):
            ok[i] = False
    for e in model.graph.edges:
        if isinstance(e.alpha, Nonlinear):
            for vertex in (e.tail, e.head):
                if vertex < model.n_states:
                    ok[vertex] = False
    return ok


def reduced_state_matrix(model: GraphModel, x: np.ndarray, u: np.ndarray, xs: np.ndarray,
                         algebraic: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``C_d^-1 (A_dd - A_da A_aa^-1 A_ad)`` at ``(x, u, xs)`` and the dynamic indices."""
    _, jx, _, _ = model.residual_and_jacobian(x, u, xs)
    A = jx.toarray()
    c, _ = model.capacitances(x)
    d = np.flatnonzero(~algebraic)
    return eliminated_block(A, d, np.flatnonzero(algebraic)) / c[d][:, None], d


def choose_quasi_steady(model: GraphModel, x: np.ndarray, u: np.ndarray, xs: np.ndarray,
                        fastest_time_constant_s: float, keep_dynamic: tuple[int, ...] = (),
                        max_condition: float = 1e13) -> np.ndarray:
    """Indices of the dynamic states to make quasi-steady at the consistent point ``x``.

    Parameters
    ----------
    model : GraphModel
        The full plant model.
    x, u, xs : ndarray
        A consistent operating point (states, inputs, sinks).
    fastest_time_constant_s : float
        Modes with ``1 / |lambda|`` below this, s, are removed.
    keep_dynamic : tuple of int
        States never to zero.
    max_condition : float
        Largest condition number accepted for the enlarged algebraic block.

    Raises
    ------
    RuntimeError
        If no state can be zeroed while a too-fast mode remains.
    """
    if not fastest_time_constant_s > 0:
        raise ValueError("fastest_time_constant_s must be > 0")
    rate_limit = 1.0 / fastest_time_constant_s
    _, jx, _, _ = model.residual_and_jacobian(x, u, xs)
    a_dd, _ = reduced_state_matrix(model, x, u, xs, model.algebraic)
    values = sla.eigvals(a_dd)
    slow = np.sort_complex(values[np.abs(values) <= rate_limit])

    def keeps_the_slow_spectrum(trial_dd: np.ndarray) -> bool:
        trial_values = sla.eigvals(trial_dd)
        return _same_spectrum(slow, np.sort_complex(trial_values[np.abs(trial_values)
                                                                 <= rate_limit]))

    skipped = set(keep_dynamic) | {int(i) for i in
                                   np.flatnonzero(~constant_parameter_vertices(model))}
    algebraic = make_fast_modes_quasi_steady(
        lambda trial: reduced_state_matrix(model, x, u, xs, trial), model.algebraic,
        jx.toarray(), lambda value: np.abs(value) > rate_limit, max_condition,
        participation_floor=0.05, skip=skipped, accept=keeps_the_slow_spectrum)
    return np.flatnonzero(algebraic & ~model.algebraic)


def _same_spectrum(reference: np.ndarray, trial: np.ndarray, rtol: float = 1e-2) -> bool:
    """True when ``trial`` has the eigenvalues of ``reference`` (each within ``rtol``)."""
    if reference.size != trial.size:
        return False
    scale = np.maximum(np.abs(reference), 1e-6)
    return bool(np.all(np.abs(reference - trial) <= rtol * scale + 1e-9))
