"""Edge-flow queries of a :class:`~ccdmpc.model.graph_model.GraphModel` beyond the flows
themselves: the gradient of a weighted sum of flows (the MPC's energy term) and the numpy
oracle of the compiled flow pass.

:class:`FlowQueries` is a part of :class:`GraphModel` (a mixin).
"""

from __future__ import annotations

import numpy as np

from ccdmpc.model.flows import FULL


class FlowQueries:
    """Weighted-flow gradients and the reference flow evaluation (see the module text)."""

    def edge_flow_gradient(self, x, u, xs, weights: np.ndarray):
        """Gradient of ``sum_j weights_j y_j`` (a weighted sum of edge flows, W) with respect
        to the states, inputs and sinks: ``(g_x, g_u, g_s)``."""
        weights = np.asarray(weights, dtype=float)
        z = np.concatenate([x, xs])
        u = np.asarray(u, dtype=float)
        alpha, grads = self._alphas(z, u, gradients=True)
        a = alpha * self.psi
        packed = self.packed
        P, dT, dH, dU = packed.kernel.evaluate(z[self.edge_tail], z[self.edge_head],
                                               self._edge_inputs(u))
        g_z = np.zeros(z.size)
        g_u = np.zeros(self.n_inputs)
        np.add.at(g_z, self.edge_tail, weights * a * dT[FULL])
        np.add.at(g_z, self.edge_head, weights * a * dH[FULL])
        has = packed.has_input & packed.kernel.uses_u
        np.add.at(g_u, self.edge_input[has], (weights * a * dU[FULL])[has])
        for (j, _param, is_input, idx), grad in zip(packed.nonlinear_edges, grads, strict=True):
            if weights[j] == 0.0:
                continue
            base = weights[j] * self.psi[j] * P[FULL, j]
            for k in range(idx.size):
                if is_input[k]:
                    g_u[idx[k]] += base * grad[k]
                else:
                    g_z[idx[k]] += base * grad[k]
        return g_z[: self.n_states], g_u, g_z[self.n_states:]

    def edge_flows_reference(self, x: np.ndarray, u: np.ndarray, xs: np.ndarray) -> np.ndarray:
        """:meth:`edge_flows` through the vectorized numpy kernel (the test oracle)."""
        z = np.concatenate([x, xs])
        alpha, _ = self._alphas(z, u, gradients=False)
        uu = self._edge_inputs(u)
        P, *_ = self.packed.kernel.evaluate(z[self.edge_tail], z[self.edge_head], uu,
                                            derivatives=False)
        return alpha * self.psi * P[FULL]
