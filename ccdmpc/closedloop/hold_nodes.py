"""What one applied hold is measured at: its objective samples and its audit nodes.

Two sets of points, because they need different things:

* **Samples** (every ``dt_e``, 0.01 s by default) feed J_st, J_sc and the bounds. They
  come from the integrator's own interpolant, so they are dynamic states; the algebraic
  states there are solved only when something sampled reads one (``full_samples``).
* **Nodes** feed the energy audit and the prediction check, and J_en's samples are among
  them. They are the hold's start (evaluated with the hold's input, so flows that jump
  with the input fall on the right side), every accepted integrator step (BDF's steps
  cluster on the fast transients an input jump starts), J_en's samples (every
  ``energy_sample_interval_s``) and, inside every longer interval between those, the one
  sample nearest its middle. The full state and every edge flow are evaluated once per
  node.

The nodes come with quadrature weights (:func:`node_weights`): an interval with a
sample inside is integrated by the quadratic through its three nodes (Simpson's rule
when the sample is the exact middle), the others by the trapezoid rule. Short intervals
are BDF's steps on a transient, long ones its steps where the flows are smooth, so this
is as accurate as the trapezoid rule over every sample and step with about half the
evaluations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccdmpc.model.plant import HoldResult, Plant

#: The interior node of a panel must lie in the middle third of it (else: two
#: trapezoids), where every weight is >= 0: a positive integrand keeps a positive integral.
_MIDDLE = (1.0 / 3.0, 2.0 / 3.0)


@dataclass(frozen=True)
class HoldPoints:
    """One hold's samples and nodes.

    Attributes
    ----------
    sample_times : ndarray, shape (k,)
        Objective sample times in ``(t0, t1]``, s.
    sample_states : ndarray, shape (k, n)
        Full states at the samples; the algebraic columns are NaN unless the hold was
        measured with ``full_samples``.
    node_times : ndarray, shape (m,)
        Audit nodes in time order, s (the hold's start first).
    node_states, node_flows : ndarray, shapes (m, n) and (m, n_edges)
        Full states and edge flows at the nodes.
    node_weights : ndarray, shape (m,)
        Quadrature weights, s: ``node_weights @ values`` integrates ``values`` over the
        hold.
    energy_rows : ndarray of int
        The rows of the node arrays that are J_en's samples, in time order.
    """

    sample_times: np.ndarray
    sample_states: np.ndarray
    node_times: np.ndarray
    node_states: np.ndarray
    node_flows: np.ndarray
    node_weights: np.ndarray
    energy_rows: np.ndarray


def node_weights(t: np.ndarray, interior: np.ndarray) -> np.ndarray:
    """Quadrature weights over nodes ``t`` (increasing); ``interior`` marks the nodes that
    are the middle node of a three-node panel (never the first or last node).

    A panel ``a < s < b`` gets the integrals of the quadratic's Lagrange basis, with
    ``r = (s - a) / (b - a)``: ``(1/2 - 1/(6 r), 1/(6 r (1 - r)), (1/3 - r/2)/(1 - r))``
    times ``b - a`` (Simpson's 1/6, 4/6, 1/6 at ``r = 1/2``); every other interval gets
    the trapezoid rule.
    """
    t = np.asarray(t, float)
    interior = np.asarray(interior, bool)
    w = np.zeros(t.size)
    h = np.diff(t)
    in_panel = interior[:-1] | interior[1:]  # interval k..k+1 is half of a panel
    half = np.where(in_panel, 0.0, 0.5 * h)
    w[:-1] += half
    w[1:] += half
    k = np.flatnonzero(interior)
    if k.size:
        a, s, b = t[k - 1], t[k], t[k + 1]
        span = b - a
        r = (s - a) / span
        w[k - 1] += span * (0.5 - 1.0 / (6.0 * r))
        w[k] += span / (6.0 * r * (1.0 - r))
        w[k + 1] += span * (1.0 / 3.0 - 0.5 * r) / (1.0 - r)
    return w


def _member(sorted_values: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Whether each of ``x`` is one of ``sorted_values`` (increasing), exactly."""
    k = np.minimum(np.searchsorted(sorted_values, x), max(sorted_values.size - 1, 0))
    return sorted_values[k] == x if sorted_values.size else np.zeros(x.size, bool)


def _middle_samples(base: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Per interval of ``base`` (increasing) with samples strictly inside, the index of
    the sample nearest its middle, if that lies in the interval's middle third."""
    k = np.searchsorted(base, samples, side="right") - 1
    idx = np.flatnonzero((k >= 0) & (k < base.size - 1) & (base[np.maximum(k, 0)] != samples))
    if idx.size == 0:
        return idx
    ki = k[idx]
    a = base[ki]
    r = (samples[idx] - a) / (base[ki + 1] - a)
    order = np.lexsort((np.abs(r - 0.5), ki))  # by interval, nearest the middle first
    first = order[np.r_[True, ki[order][1:] != ki[order][:-1]]]
    keep = (r[first] >= _MIDDLE[0]) & (r[first] <= _MIDDLE[1])
    return idx[first[keep]]


def _evaluate(plant: Plant, u: np.ndarray, times: np.ndarray, dynamic: np.ndarray):
    """Full states and flows at dynamic states ``dynamic`` (one row per time)."""
    functions = plant.last_functions
    if functions is not None and np.array_equal(functions.u, u):
        return functions.states_and_flows(dynamic, times)
    model = plant.model
    pairs = [model.full_state_and_flows(xd, u, model.sink_values(s))
             for xd, s in zip(dynamic, times, strict=True)]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def measure_hold(plant: Plant, t0: float, x0: np.ndarray, u: np.ndarray, result: HoldResult,
                 energy_samples: np.ndarray, full_samples: bool) -> HoldPoints:
    """The samples and nodes of the hold that started at ``(t0, x0)`` with input ``u``.

    Parameters
    ----------
    plant : Plant
        The plant that integrated the hold (its last hold functions are reused).
    t0 : float
        Hold start, s.
    x0 : ndarray
        Full state at the start.
    u : ndarray
        The held input.
    result : HoldResult
        The successful hold, with its samples and accepted steps.
    energy_samples : ndarray of bool
        Which of the hold's samples J_en integrates.
    full_samples : bool
        Solve the algebraic states at every sample too (something sampled reads one).
    """
    model = plant.model
    dyn = model.dynamic_index
    no_samples = result.sample_times is None or len(result.sample_times) == 0
    s_t = np.zeros(0) if no_samples else np.asarray(result.sample_times, float)
    s_xd = np.zeros((0, dyn.size)) if no_samples else np.asarray(result.samples, float)
    energy_samples = np.asarray(energy_samples, bool).reshape(s_t.size)
    step_t = np.zeros(0) if result.step_times is None else np.asarray(result.step_times, float)
    step_xd = np.zeros((0, dyn.size)) if result.step_times is None \
        else np.asarray(result.step_states, float)
    x0_d = np.asarray(x0, float)[dyn][None, :]
    # nodes: the start, J_en's samples, the steps; then the middle sample of each interval
    base = np.unique(np.concatenate([[float(t0)], s_t[energy_samples], step_t]))
    middle = np.zeros(s_t.size, bool)
    middle[_middle_samples(base, s_t)] = True
    sampled = np.ones(s_t.size, bool) if full_samples else (energy_samples | middle)
    # one evaluation over the union (a sample's interpolated state wins over a step's
    # at the same time, as the samples come first)
    all_t, first = np.unique(np.concatenate([[float(t0)], s_t[sampled], step_t]),
                             return_index=True)
    all_xd = np.concatenate([x0_d, s_xd[sampled], step_xd])[first]
    all_x, all_f = _evaluate(plant, u, all_t, all_xd)
    middle_t = s_t[middle]
    is_node = _member(base, all_t) | _member(middle_t, all_t)
    node_t, node_x, node_f = all_t[is_node], all_x[is_node], all_f[is_node]
    weights = node_weights(node_t, _member(middle_t, node_t))
    if full_samples:
        sample_x = all_x[np.searchsorted(all_t, s_t)]
    else:
        sample_x = np.full((s_t.size, model.n_states), np.nan)
        sample_x[:, dyn] = s_xd
    energy_rows = np.searchsorted(node_t, s_t[energy_samples])
    return HoldPoints(s_t, sample_x, node_t, node_x, node_f, weights, energy_rows)


__all__ = ["HoldPoints", "measure_hold", "node_weights"]
