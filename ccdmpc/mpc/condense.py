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

The ties are closed into the step first (``x_{j+1} = Phi_c x_j + Gamma_free u_j[free] +
o_c``); the stage loop runs compiled (numba, ``cache=True``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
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
    if not priced:
        row_x, row_u, const = np.zeros(n_d), np.zeros(m), 0.0
    if not alg_rows.size:
        n_alg_x, n_alg_f, c_alg = np.zeros((0, n_d)), np.zeros((0, nf)), np.zeros(0)
    outs, offs, ties, tie_offs, price, price_off = _forward(
        np.ascontiguousarray(phi_c), np.ascontiguousarray(gam_f), off_c,
        x0d.astype(float), N, dyn_rows, layout.out_dyn[dyn_rows], alg_rows,
        np.ascontiguousarray(M[k_alg]), n_alg_x, np.ascontiguousarray(n_alg_f), c_alg,
        tie_pos, slope, offset, priced, np.ascontiguousarray(row_x), row_u[free].copy(),
        const, out_scale, out_ref)
    return Condensed([outs[j, :, :nf * (j + 1)] for j in range(N)], list(offs),
                     [ties[j, :, :nf * j] for j in range(N)] if tied.size else [],
                     list(tie_offs) if tied.size else [], price, float(price_off))


@numba.njit(cache=True, nogil=True)
def _forward(phi_c, gam_f, off_c, x0, N, dyn_rows, dyn_pos, alg_rows, M_k, n_alg_x,
             n_alg_f, c_alg, tie_pos, slope, offset, priced, row_x, row_u_free, const,
             out_scale, out_ref):  # pragma: no cover - compiled
    """The stage loop of :func:`condense`, compiled; maps padded to all ``N nf`` columns."""
    n_d, nf = gam_f.shape
    nv, n_out, nt = nf * N, out_scale.size, tie_pos.size
    outs, offs = np.zeros((N, n_out, nv)), np.zeros((N, n_out))
    ties, tie_offs = np.zeros((N, nt, nv)), np.zeros((N, nt))
    price, price_off = np.zeros(nv), 0.0
    a, B = x0.copy(), np.zeros((n_d, nv))
    for j in range(N):
        for t in range(nt):
            ties[j, t] = slope[t] * B[tie_pos[t]]
            tie_offs[j, t] = offset[t] + slope[t] * a[tie_pos[t]]
        if priced:
            price += row_x @ B
            price[nf * j:nf * (j + 1)] += row_u_free
            price_off += row_x @ a + const
        B_next = phi_c @ B
        B_next[:, nf * j:nf * (j + 1)] = gam_f
        a_next = phi_c @ a + off_c
        for r in range(dyn_rows.size):
            outs[j, dyn_rows[r]] = B_next[dyn_pos[r]]
            offs[j, dyn_rows[r]] = a_next[dyn_pos[r]]
        if alg_rows.size:
            rows = M_k @ B_next + n_alg_x @ B
            rows[:, nf * j:nf * (j + 1)] += n_alg_f
            vals = M_k @ a_next + n_alg_x @ a + c_alg
            for r in range(alg_rows.size):
                outs[j, alg_rows[r]] = rows[r]
                offs[j, alg_rows[r]] = vals[r]
        for r in range(n_out):
            outs[j, r] *= out_scale[r]
            offs[j, r] = out_scale[r] * (offs[j, r] - out_ref[j, r])
        a, B = a_next, B_next
    return outs, offs, ties, tie_offs, price, price_off
