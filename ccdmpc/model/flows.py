"""Vectorized power-flow kernels for the eight edge types of Table 2.

For each edge the flow is ``y = a * P(t, h, u)`` with ``a = psi * alpha``. A type-2
vertex's balance ``c x dx/dt = -M y`` is divided by its own state (READING-NOTES item 7),
so the kernels also give ``P / t`` (mode 1, the edge's tail is that vertex) and ``P / h``
(mode 2, the head is). Every kernel returns the value and its partial derivatives with
respect to ``t``, ``h`` and ``u``, stacked as arrays of shape ``(3 modes, n_edges)``.
"""

from __future__ import annotations

import numpy as np

#: Edge types whose flow is divisible by the tail state (mode 1) / head state (mode 2).
DIVISIBLE_BY_TAIL = frozenset({1, 3, 4, 6, 7, 8})
DIVISIBLE_BY_HEAD = frozenset({2, 3, 8})

FULL, PER_TAIL, PER_HEAD = 0, 1, 2


class FlowKernel:
    """Evaluates ``P`` and its partials for a fixed list of edge types.

    Parameters
    ----------
    types : ndarray of int
        Edge type (1..8) of each edge.
    """

    def __init__(self, types: np.ndarray) -> None:
        self.types = np.asarray(types, dtype=int)
        self.index = {k: np.flatnonzero(self.types == k) for k in range(1, 9)}
        self.present = [k for k in range(1, 9) if self.index[k].size]
        n = self.types.size
        # parts that do not depend on the state: computed once
        self._P = np.zeros((3, n))
        self._dT = np.zeros((3, n))
        self._dH = np.zeros((3, n))
        self._dU = np.zeros((3, n))
        const = {
            1: [(self._P, 1), (self._dT, 0)],
            2: [(self._P, 2), (self._dH, 0)],
            3: [(self._dH, 1), (self._dT, 2)],
            4: [(self._dT, 1)],
            5: [(self._dT, 0)],
            7: [(self._dU, 1)],
        }
        for k, entries in const.items():
            for arr, row in entries:
                arr[row, self.index[k]] = 1.0
        self._dH[0, self.index[5]] = -1.0

    def evaluate(self, t: np.ndarray, h: np.ndarray, u: np.ndarray):
        """Return ``P, dP/dt, dP/dh, dP/du``, each of shape ``(3, n_edges)``."""
        P, dT, dH, dU = self._P.copy(), self._dT.copy(), self._dH.copy(), self._dU.copy()
        ix = self.index
        for k in self.present:
            i = ix[k]
            ti = t[i]
            if k == 1:
                P[0, i] = ti
            elif k == 2:
                P[0, i] = h[i]
            elif k == 3:
                hi = h[i]
                P[0, i] = ti * hi
                dT[0, i] = hi
                dH[0, i] = ti
                P[1, i] = hi
                P[2, i] = ti
            elif k == 4:
                P[0, i] = ti * ti
                dT[0, i] = 2.0 * ti
                P[1, i] = ti
            elif k == 5:
                P[0, i] = ti - h[i]
            elif k == 6:
                t2 = ti * ti
                P[0, i] = t2 * ti
                dT[0, i] = 3.0 * t2
                P[1, i] = t2
                dT[1, i] = 2.0 * ti
            elif k == 7:
                ui = u[i]
                P[0, i] = ui * ti
                dT[0, i] = ui
                dU[0, i] = ti
                P[1, i] = ui
            else:  # 8
                ui, hi = u[i], h[i]
                uh, ut = ui * hi, ui * ti
                P[0, i] = uh * ti
                dT[0, i] = uh
                dH[0, i] = ut
                dU[0, i] = ti * hi
                P[1, i] = uh
                dH[1, i] = ui
                dU[1, i] = hi
                P[2, i] = ut
                dT[2, i] = ui
                dU[2, i] = ti
        return P, dT, dH, dU
