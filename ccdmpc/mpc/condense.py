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
    nv = nf * N
    step = maps.step
    phi, gam, off = step[:, :n_d], step[:, n_d:n_d + m], step[:, -1]
    M, Nm, c = maps.alg_map
    dyn_rows = np.flatnonzero(layout.out_dyn >= 0)
    alg_rows = np.flatnonzero(layout.out_alg >= 0)
    a, B = x0d.astype(float).copy(), np.zeros((n_d, nv))
    out_map, out_off, tie_map, tie_off = [], [], [], []
    price, price_off = np.zeros(nv), 0.0
    if price_dyn is not None:
        row_x = maps.mean_left(price_dyn[None, :])[0]
        row_u = price_dyn @ maps.mean_input[:, :m] + price_in
        const = float(price_dyn @ maps.mean_input[:, -1])
    for j in range(N):
        T = np.zeros((m, nv))
        T[layout.free, nf * j + np.arange(nf)] = 1.0
        t = np.zeros(m)
        if layout.tied.size:
            T[layout.tied] = layout.tie_slope[:, None] * B[layout.tie_pos]
            t[layout.tied] = layout.tie_offset + layout.tie_slope * a[layout.tie_pos]
            tie_map.append(T[layout.tied, :nf * j].copy())
            tie_off.append(t[layout.tied].copy())
        if price_dyn is not None:
            price += row_x @ B + row_u @ T
            price_off += float(row_x @ a + row_u @ t) + const
        a = phi @ a + gam @ t + off
        B = phi @ B + gam @ T
        rows = np.empty((layout.out_dyn.size, nf * (j + 1)))
        offs = np.empty(layout.out_dyn.size)
        cols = slice(0, nf * (j + 1))
        rows[dyn_rows] = B[layout.out_dyn[dyn_rows], cols]
        offs[dyn_rows] = a[layout.out_dyn[dyn_rows]]
        if alg_rows.size:  # algebraic: M x_{j+1} + N u_j + c at the step's end
            k = layout.out_alg[alg_rows]
            rows[alg_rows] = (M[k] @ B + Nm[k] @ T)[:, cols]
            offs[alg_rows] = M[k] @ a + Nm[k] @ t + c[k]
        out_map.append(out_scale[:, None] * rows)
        out_off.append(out_scale * (offs - out_ref[j]))
    return Condensed(out_map, out_off, tie_map, tie_off, price, price_off)
