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
are BDF's steps on a transient, long ones its steps where the flows are smooth. Over the
full UDDS (base design) this gave the balance residual of the trapezoid rule over every
sample and step (8.8e-6 of the supplied energy) with about 100 instead of 170
evaluations a hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ccdmpc.integrate.plant import HoldResult
from ccdmpc.model.graph_model import GraphModel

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


@numba.njit(cache=True)
def node_weights(t: np.ndarray, interior: np.ndarray) -> np.ndarray:
    """Quadrature weights over nodes ``t`` (increasing); ``interior`` marks the nodes that
    are the middle node of a three-node panel (never the first or last node).

    A panel ``a < s < b`` gets the integrals of the quadratic's Lagrange basis, with
    ``r = (s - a) / (b - a)``: ``(1/2 - 1/(6 r), 1/(6 r (1 - r)), (1/3 - r/2)/(1 - r))``
    times ``b - a`` (Simpson's 1/6, 4/6, 1/6 at ``r = 1/2``); every other interval gets
    the trapezoid rule.
    """
    m = t.size
    w = np.zeros(m)
    for k in range(m - 1):  # trapezoids: interval k..k+1 unless it is half of a panel
        half = 0.0 if (interior[k] or interior[k + 1]) else 0.5 * (t[k + 1] - t[k])
        w[k] += half
    for k in range(m - 1):
        half = 0.0 if (interior[k] or interior[k + 1]) else 0.5 * (t[k + 1] - t[k])
        w[k + 1] += half
    for side in range(3):  # panels: all starts, then all middles, then all ends (numpy's order)
        for k in range(1, m - 1):
            if not interior[k]:
                continue
            a, s, b = t[k - 1], t[k], t[k + 1]
            span = b - a
            r = (s - a) / span
            if side == 0:
                w[k - 1] += span * (0.5 - 1.0 / (6.0 * r))
            elif side == 1:
                w[k] += span / (6.0 * r * (1.0 - r))
            else:
                w[k + 1] += span * (1.0 / 3.0 - 0.5 * r) / (1.0 - r)
    return w


@numba.njit(cache=True)
def _sorted_union(times, kinds):
    """Stable time order of ``times`` (ties keep their input order, which is their
    precedence), then the first of each run of equal times: (times, kinds)."""
    order = np.argsort(times, kind="mergesort")
    out_t = np.empty(times.size)
    out_k = np.empty(times.size, dtype=np.int64)
    m = 0
    for q in order:
        if m == 0 or times[q] != out_t[m - 1]:
            out_t[m] = times[q]
            out_k[m] = kinds[q]
            m += 1
    return out_t[:m], out_k[:m]


@numba.njit(cache=True)
def _candidates(t0, sample_t, take, step_t):
    """The start, the samples where ``take``, the steps: (times, source codes), in the
    order of their precedence at equal times (see :func:`select_points`)."""
    ns = sample_t.size
    n_take = 0
    for i in range(ns):
        if take[i]:
            n_take += 1
    times = np.empty(1 + n_take + step_t.size)
    kinds = np.empty(times.size, dtype=np.int64)
    times[0], kinds[0] = t0, -1
    m = 1
    for i in range(ns):
        if take[i]:
            times[m], kinds[m] = sample_t[i], i
            m += 1
    for j in range(step_t.size):
        times[m], kinds[m] = step_t[j], ns + j
        m += 1
    return _sorted_union(times, kinds)


@numba.njit(cache=True)
def _middle_samples(base, sample_t):
    """Per interval of ``base`` with samples strictly inside, the sample nearest its
    middle (the first of equals), if it lies in the interval's middle third: a mask."""
    best = np.full(base.size, -1, dtype=np.int64)
    best_off = np.full(base.size, np.inf)
    best_r = np.zeros(base.size)
    k = 0
    for i in range(sample_t.size):
        s = sample_t[i]
        while k + 1 < base.size and base[k + 1] <= s:
            k += 1
        if k >= base.size - 1 or base[k] == s or s < base[0]:
            continue
        a = base[k]
        r = (s - a) / (base[k + 1] - a)
        off = abs(r - 0.5)
        if off < best_off[k]:
            best_off[k], best[k], best_r[k] = off, i, r
    middle = np.zeros(sample_t.size, dtype=np.bool_)
    for k in range(base.size):
        if best[k] >= 0 and _MIDDLE[0] <= best_r[k] <= _MIDDLE[1]:
            middle[best[k]] = True
    return middle


@numba.njit(cache=True)
def select_points(t0, sample_t, energy, step_t, full_samples):
    """Which points of one hold are evaluated and how the nodes are weighted.

    The points are ``t0``, the samples and the steps, each named by a source code: -1 the
    start, ``i`` sample ``i``, ``n_samples + j`` step ``j`` (a tie keeps the start, then
    the sample). Returns ``(source, is_node, weights, energy_rows, sample_rows)`` over the
    evaluated points in time order: the nodes are the start, J_en's samples, the steps
    and the middle samples (per base interval with samples strictly inside, the one
    nearest its middle, if it lies in the interval's middle third), weighted by
    :func:`node_weights`; ``energy_rows`` are J_en's samples among the nodes and
    ``sample_rows`` (with ``full_samples``) every sample among the points.
    """
    ns = sample_t.size
    base, _ = _candidates(t0, sample_t, energy, step_t)
    middle = _middle_samples(base, sample_t)
    take = middle | energy
    if full_samples:
        take[:] = True
    all_t, source = _candidates(t0, sample_t, take, step_t)
    is_node = np.zeros(all_t.size, dtype=np.bool_)
    interior = np.zeros(all_t.size, dtype=np.bool_)
    kb = 0
    for q in range(all_t.size):  # a base time, or a middle sample's
        while kb < base.size and base[kb] < all_t[q]:
            kb += 1
        is_node[q] = kb < base.size and base[kb] == all_t[q]
        src = source[q]
        if 0 <= src < ns and middle[src] and not is_node[q]:
            is_node[q] = interior[q] = True
    weights = node_weights(all_t[is_node], interior[is_node])
    energy_rows = np.empty(np.count_nonzero(energy), dtype=np.int64)
    sample_rows = np.empty(ns if full_samples else 0, dtype=np.int64)
    e = node = 0
    for q in range(all_t.size):
        src = source[q]
        if full_samples and 0 <= src < ns:
            sample_rows[src] = q
        if is_node[q]:
            if 0 <= src < ns and energy[src]:
                energy_rows[e] = node
                e += 1
            node += 1
    return source, is_node, weights, energy_rows, sample_rows


def measure_hold(model: GraphModel, t0: float, x0: np.ndarray, result: HoldResult,
                 energy_samples: np.ndarray, full_samples: bool) -> HoldPoints:
    """The samples and nodes of the hold that started at ``(t0, x0)``.

    Parameters
    ----------
    model : GraphModel
        The plant's model.
    t0 : float
        Hold start, s.
    x0 : ndarray
        Full state at the start.
    result : HoldResult
        The successful hold, with its samples, its accepted steps and its measurement
        (``result.states_and_flows``, evaluated with the hold's input).
    energy_samples : ndarray of bool
        Which of the hold's samples J_en integrates.
    full_samples : bool
        Solve the algebraic states at every sample too (something sampled reads one).
    """
    dyn = model.dynamic_index
    no_samples = result.sample_times is None or len(result.sample_times) == 0
    s_t = np.zeros(0) if no_samples else np.asarray(result.sample_times, float)
    s_xd = np.zeros((0, dyn.size)) if no_samples else np.asarray(result.samples, float)
    energy_samples = np.asarray(energy_samples, bool).reshape(s_t.size)
    step_t = np.zeros(0) if result.step_times is None else np.asarray(result.step_times, float)
    step_xd = np.zeros((0, dyn.size)) if result.step_times is None \
        else np.asarray(result.step_states, float)
    source, is_node, weights, energy_rows, sample_rows = select_points(
        float(t0), s_t, energy_samples, step_t, bool(full_samples))
    stacked = np.concatenate([np.asarray(x0, float)[dyn][None, :], s_xd, step_xd])
    all_t = np.concatenate([[float(t0)], s_t, step_t])[source + 1]
    all_x, all_f = result.states_and_flows(stacked[source + 1], all_t)
    if full_samples:
        sample_x = all_x[sample_rows]
    else:
        sample_x = np.full((s_t.size, model.n_states), np.nan)
        sample_x[:, dyn] = s_xd
    return HoldPoints(s_t, sample_x, all_t[is_node], all_x[is_node], all_f[is_node],
                      weights, energy_rows)


__all__ = ["HoldPoints", "measure_hold", "node_weights"]
