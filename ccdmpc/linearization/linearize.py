"""Analytic linearization ``C_p dx/dt ~ A_p x + B_p u + V_p x_s + W_p`` (Eq. 10).

About an operating point ``(x_p, u_p, x_s,p)`` of ``C(x) dx/dt = f(x, u, x_s)`` the exact
first-order expansion is ``C_p dx/dt = f_p + (f_x - diag(dx_p/dt) C'(x_p)) dx + f_u du +
f_s dx_s``; the ``C'`` term matters only for type-3 vertices. Algebraic rows have
``C_p = 0`` and ``dx_p/dt = 0``. ``W_p`` collects the constant terms so that the model is
affine in absolute (not deviation) variables, as Eq. (10) writes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ccdmpc.model.graph_model import GraphModel


@dataclass(frozen=True)
class LinearModel:
    """The matrices of Eq. (10) at one operating point.

    Attributes
    ----------
    C : ndarray, shape (n_x,)
        Diagonal of ``C_p`` (zero on algebraic rows).
    A : scipy.sparse.csr_matrix, shape (n_x, n_x)
    B : scipy.sparse.csr_matrix, shape (n_x, n_u)
    V : scipy.sparse.csr_matrix, shape (n_x, n_s)
    W : ndarray, shape (n_x,)
    x, u, xs : ndarray
        The operating point.
    dynamic_index, algebraic_index : ndarray of int
        Split of the states used by the MPC.
    """

    C: np.ndarray
    A: sp.csr_matrix
    B: sp.csr_matrix
    V: sp.csr_matrix
    W: np.ndarray
    x: np.ndarray
    u: np.ndarray
    xs: np.ndarray
    dynamic_index: np.ndarray
    algebraic_index: np.ndarray

    def derivative_times_capacitance(self, x, u, xs) -> np.ndarray:
        """Right-hand side ``A x + B u + V x_s + W`` of the linear model."""
        return self.A @ x + self.B @ u + self.V @ xs + self.W


def linearize(model: GraphModel, x: np.ndarray, u: np.ndarray, xs: np.ndarray) -> LinearModel:
    """Linearize ``model`` about ``(x, u, xs)``.

    The point should be consistent (algebraic residuals zero); use
    :meth:`GraphModel.consistent` first. Matrices are sparse and analytic.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    xs = np.asarray(xs, dtype=float)
    f, fx, fu, fs = model.residual_and_jacobian(x, u, xs)
    c, dc = model.capacitances(x)
    xdot = np.zeros_like(f)
    dyn = model.dynamic_index
    xdot[dyn] = f[dyn] / c[dyn]
    correction = xdot * dc
    A = fx.tocsr()
    if np.any(correction):
        A = (A - sp.diags(correction)).tocsr()
    B = fu.tocsr()
    V = fs.tocsr()
    W = f - A @ x - B @ u - V @ xs
    return LinearModel(C=c, A=A, B=B, V=V, W=W, x=x, u=u, xs=xs,
                       dynamic_index=model.dynamic_index,
                       algebraic_index=model.algebraic_index)
