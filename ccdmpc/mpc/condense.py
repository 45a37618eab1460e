"""Condensing the exact-hold prediction onto the free inputs (numpy, per call).

Over the horizon the dynamic states are ``x_{j+1} = Phi x_j + Gamma u_j + o`` (one exact
step, :mod:`ccdmpc.mpc.hold_maps`) from the measured ``x_0``. A tied input is an affine
function of a state at its stage, ``u_j[tied] = offset + slope x_j[tie]``, so every input is
an affine function of the *free* inputs of the stages before it (``u_j = T_j v + t_j``, ``v``
the stacked free inputs, stage-major), and so is every state: ``x_j = a_j + B_j v`` with
``B_j`` nonzero only on the free inputs of stages ``< j`` (causal).

:func:`condense` substitutes forward and returns, per stage, the rows the QP needs:

* the stage's *outputs* at the step's end ``x_{j+1}``: the tracked state and the regulated
  ones (each already ``sqrt(weight) (x - reference)``) and the bounded states, as a map of
  the free inputs of stages ``<= j``;
* the tied inputs of stage ``j`` as a map of the free inputs of stages ``< j``;
* the energy price, linear in ``v`` with its constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccdmpc.mpc.hold_maps import HoldMaps


@dataclass(frozen=True)
class Layout:
    """Where everything sits: sizes, the free and tied inputs, the output rows.

    Attributes
    ----------
    m, horizon : int
        Inputs per stage and ``N_p``.
    free, tied : ndarray of int
        Free and tied input indices (within one stage).
    tie_pos : ndarray of int
        Dynamic position of each tie's state; ``tie_slope``, ``tie_offset`` its affine law.
    out_dyn : ndarray of int
        Per output row: its dynamic position, or -1 for an algebraic state.
    out_alg : ndarray of int
        Per output row: its algebraic position (row of ``M``), or -1.
    """

    m: int
    horizon: int
    free: np.ndarray
    tied: np.ndarray
    tie_pos: np.ndarray
    tie_slope: np.ndarray
    tie_offset: np.ndarray
    out_dyn: np.ndarray
    out_alg: np.ndarray

    @property
    def n_free(self) -> int:
        return self.free.size

    def free_columns(self, stages: int) -> np.ndarray:
        """Indices into the stacked inputs ``u`` of the free inputs of the first
        ``stages`` stages (the columns of a causal map)."""
        return (np.arange(stages)[:, None] * self.m + self.free[None, :]).ravel()


@dataclass
class Condensed:
    """One call's condensed maps (see the module docstring).

    Attributes
    ----------
    out_map, out_off : list of ndarray
        Stage ``j``: ``(n_out, n_free (j + 1))`` and ``(n_out,)``.
    tie_map, tie_off : list of ndarray
        Stage ``j``: ``(n_tied, n_free j)`` and ``(n_tied,)``.
    price, price_off : ndarray, float
        Energy term ``price @ v + price_off`` (before the scale and ``dt``).
    """

    out_map: list
    out_off: list
    tie_map: list
    tie_off: list
    price: np.ndarray
    price_off: float


def condense(layout: Layout, maps: HoldMaps, x0d: np.ndarray, out_scale: np.ndarray,
             out_ref: np.ndarray, price_dyn: np.ndarray | None = None,
             price_in: np.ndarray | None = None) -> Condensed:
    """Substitute the prediction forward (module docstring).

    Parameters
    ----------
    layout : Layout
    maps : HoldMaps
        One step's maps and the algebraic map (:func:`ccdmpc.mpc.hold_maps.hold_maps`).
    x0d : ndarray
        Measured dynamic states.
    out_scale, out_ref : ndarray
        Output row ``k`` of stage ``j`` is ``out_scale[k] * (x - out_ref[j, k])``; shapes
        ``(n_out,)`` and ``(N, n_out)``.
    price_dyn, price_in : ndarray or None
        Energy price gradient over the step's mean dynamic states and over the held inputs
        (the algebraic states' gradient folded in); None: no energy term.
    """
    n_d, m, N, nf = x0d.size, layout.m, layout.horizon, layout.n_free
    free, tied, tie_pos = layout.free, layout.tied, layout.tie_pos
    slope, offset = layout.tie_slope, layout.tie_offset
    step = maps.step
    M, Nm, c = maps.alg_map

    def through_ties(rows):  # rows acting on u_j: their tied part as rows on x_j
        out = np.zeros((rows.shape[0], n_d))
        np.add.at(out.T, tie_pos, (rows[:, tied] * slope).T)
        return out

    # the step with the ties closed: x_{j+1} = phi_c x_j + gam_f u_j[free] + off_c
    phi_c = step[:, :n_d] + through_ties(step[:, n_d:n_d + m])
    gam_f = step[:, n_d:n_d + m][:, free]
    off_c = step[:, -1] + step[:, n_d:n_d + m][:, tied] @ offset
    dyn_rows = np.flatnonzero(layout.out_dyn >= 0)
    alg_rows = np.flatnonzero(layout.out_alg >= 0)
    k_alg = layout.out_alg[alg_rows]
    if alg_rows.size:  # algebraic outputs: M x_{j+1} + N u_j + c at the step's end
        n_alg_x = through_ties(Nm[k_alg])
        n_alg_f = Nm[k_alg][:, free]
        c_alg = c[k_alg] + Nm[k_alg][:, tied] @ offset
    priced = price_dyn is not None
    if priced:
        row_u = price_dyn @ maps.mean_input[:, :m] + price_in
        row_x = maps.mean_left(price_dyn[None, :])[0] + through_ties(row_u[None, :])[0]
        const = float(price_dyn @ maps.mean_input[:, -1] + row_u[tied] @ offset)
    nv = nf * N
    a, B = x0d.astype(float).copy(), np.zeros((n_d, nv))
    out_map, out_off, tie_map, tie_off = [], [], [], []
    price, price_off = np.zeros(nv), 0.0
    n_out = layout.out_dyn.size
    for j in range(N):
        now, nxt = slice(0, nf * j), slice(0, nf * (j + 1))
        stage = slice(nf * j, nf * (j + 1))
        if tied.size:
            tie_map.append(slope[:, None] * B[tie_pos, now])
            tie_off.append(offset + slope * a[tie_pos])
        if priced:
            price[now] += row_x @ B[:, now]
            price[stage] += row_u[free]
            price_off += float(row_x @ a) + const
        B_next = np.zeros((n_d, nv))
        B_next[:, now] = phi_c @ B[:, now]
        B_next[:, stage] = gam_f
        a_next = phi_c @ a + off_c
        rows = np.empty((n_out, nf * (j + 1)))
        offs = np.empty(n_out)
        rows[dyn_rows] = B_next[layout.out_dyn[dyn_rows], nxt]
        offs[dyn_rows] = a_next[layout.out_dyn[dyn_rows]]
        if alg_rows.size:
            rows[alg_rows] = M[k_alg] @ B_next[:, nxt]
            rows[alg_rows, :nf * j] += n_alg_x @ B[:, now]
            rows[alg_rows, nf * j:] += n_alg_f
            offs[alg_rows] = M[k_alg] @ a_next + n_alg_x @ a + c_alg
        out_map.append(out_scale[:, None] * rows)
        out_off.append(out_scale * (offs - out_ref[j]))
        a, B = a_next, B_next
    return Condensed(out_map, out_off, tie_map, tie_off, price, price_off)
