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
        self.masks = {k: self.types == k for k in range(1, 9)}

    def evaluate(self, t: np.ndarray, h: np.ndarray, u: np.ndarray):
        """Return ``P, dP/dt, dP/dh, dP/du``, each of shape ``(3, n_edges)``."""
        n = self.types.size
        P = np.zeros((3, n))
        dT = np.zeros((3, n))
        dH = np.zeros((3, n))
        dU = np.zeros((3, n))
        one = np.ones(n)
        m = self.masks
        # type 1: a t
        k = m[1]
        P[0, k], dT[0, k] = t[k], 1.0
        P[1, k] = one[k]
        # type 2: a h
        k = m[2]
        P[0, k], dH[0, k] = h[k], 1.0
        P[2, k] = one[k]
        # type 3: a t h
        k = m[3]
        P[0, k], dT[0, k], dH[0, k] = t[k] * h[k], h[k], t[k]
        P[1, k], dH[1, k] = h[k], 1.0
        P[2, k], dT[2, k] = t[k], 1.0
        # type 4: a t^2
        k = m[4]
        P[0, k], dT[0, k] = t[k] ** 2, 2.0 * t[k]
        P[1, k], dT[1, k] = t[k], 1.0
        # type 5: a (t - h)
        k = m[5]
        P[0, k], dT[0, k], dH[0, k] = t[k] - h[k], 1.0, -1.0
        # type 6: a t^3
        k = m[6]
        P[0, k], dT[0, k] = t[k] ** 3, 3.0 * t[k] ** 2
        P[1, k], dT[1, k] = t[k] ** 2, 2.0 * t[k]
        # type 7: a u t
        k = m[7]
        P[0, k], dT[0, k], dU[0, k] = u[k] * t[k], u[k], t[k]
        P[1, k], dU[1, k] = u[k], 1.0
        # type 8: a u t h
        k = m[8]
        P[0, k] = u[k] * t[k] * h[k]
        dT[0, k], dH[0, k], dU[0, k] = u[k] * h[k], u[k] * t[k], t[k] * h[k]
        P[1, k], dH[1, k], dU[1, k] = u[k] * h[k], u[k], h[k]
        P[2, k], dT[2, k], dU[2, k] = u[k] * t[k], u[k], t[k]
        return P, dT, dH, dU
