"""Analytic linearization ``C_p dx/dt ~ A_p x + B_p u + V_p x_s + W_p`` (Eq. 10).

About an operating point ``(x_p, u_p, x_s,p)`` of ``C(x) dx/dt = f(x, u, x_s)`` the exact
first-order expansion is ``C_p dx/dt = f_p + (f_x - diag(dx_p/dt) C'(x_p)) dx + f_u du +
f_s dx_s``; the ``C'`` term matters only for type-3 vertices. Algebraic rows have
``C_p = 0`` and ``dx_p/dt = 0``. ``W_p`` collects the constant terms so that the model is
affine in absolute (not deviation) variables, as Eq. (10) writes it.

The sparse matrices share one fixed structural pattern per model (:class:`JacobianPattern`),
so a parameterized QP can take their values without re-analysing the sparsity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ccdmpc.model.graph_model import GraphModel


@dataclass(frozen=True)
class JacobianPattern:
    """Fixed sparsity of ``A_p`` (``rows_a, cols_a``), ``B_p`` and ``V_p`` for one model."""

    rows_a: np.ndarray
    cols_a: np.ndarray
    rows_b: np.ndarray
    cols_b: np.ndarray
    rows_v: np.ndarray
    cols_v: np.ndarray
    select_a: np.ndarray
    select_b: np.ndarray
    select_v: np.ndarray
    diagonal_a: np.ndarray  # position of entry (i, i) inside the A values, per state
    csr_a: tuple | None = None  # (order, indices, indptr) of A's values in CSR order
    csr_b: tuple | None = None
    csr_v: tuple | None = None

    @classmethod
    def of(cls, model: GraphModel) -> JacobianPattern:
        """The pattern of ``model`` (built once per model, kept by :meth:`GraphModel.derived`)."""
        return model.derived("linear_pattern", cls._build)

    @classmethod
    def _build(cls, model: GraphModel) -> JacobianPattern:
        rows, cols = model.jacobian_pattern()
        n, n_s = model.n_states, model.n_sinks
        sel_a = np.flatnonzero(cols < n)
        sel_v = np.flatnonzero((cols >= n) & (cols < n + n_s))
        sel_b = np.flatnonzero(cols >= n + n_s)
        rows_a, cols_a = rows[sel_a], cols[sel_a]
        diag = np.full(n, -1)
        on_diag = np.flatnonzero(rows_a == cols_a)
        diag[rows_a[on_diag]] = on_diag
        rows_b, cols_b = rows[sel_b], cols[sel_b] - n - n_s
        rows_v, cols_v = rows[sel_v], cols[sel_v] - n
        return cls(rows_a, cols_a, rows_b, cols_b, rows_v, cols_v, sel_a, sel_b, sel_v, diag,
                   _csr_layout(rows_a, cols_a, n), _csr_layout(rows_b, cols_b, n),
                   _csr_layout(rows_v, cols_v, n))


def _csr_layout(rows: np.ndarray, cols: np.ndarray, n_rows: int) -> tuple | None:
    """``(order, indices, indptr)``: the values ``v[order]`` are the CSR data of the matrix
    with entries ``(rows, cols)`` (None if an entry repeats: COO would sum them)."""
    if len(set(zip(rows.tolist(), cols.tolist(), strict=True))) != rows.size:
        return None
    order = np.lexsort((cols, rows))
    indptr = np.searchsorted(rows[order], np.arange(n_rows + 1)).astype(np.int32)
    return order, cols[order].astype(np.int32), indptr


def _sparse(values: np.ndarray, rows: np.ndarray, cols: np.ndarray, layout: tuple | None,
            shape: tuple[int, int]) -> sp.csr_matrix:
    """The CSR matrix of ``values`` at ``(rows, cols)`` (fast with a precomputed layout)."""
    if layout is None:
        return sp.csr_matrix((values, (rows, cols)), shape=shape)
    order, indices, indptr = layout
    return sp.csr_matrix((values[order], indices, indptr), shape=shape)


@dataclass(frozen=True)
class LinearModel:
    """The matrices of Eq. (10) at one operating point.

    Attributes
    ----------
    C : ndarray, shape (n_x,)
        Diagonal of ``C_p`` (zero on algebraic rows).
    A, B, V : scipy.sparse.csr_matrix
        ``A_p`` (n_x, n_x), ``B_p`` (n_x, n_u), ``V_p`` (n_x, n_s).
    W : ndarray, shape (n_x,)
    a_values, b_values, v_values : ndarray
        The same matrices' values on :attr:`pattern`.
    x, u, xs : ndarray
        The operating point.
    """

    C: np.ndarray
    A: sp.csr_matrix
    B: sp.csr_matrix
    V: sp.csr_matrix
    W: np.ndarray
    a_values: np.ndarray
    b_values: np.ndarray
    v_values: np.ndarray
    pattern: JacobianPattern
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
    pat = JacobianPattern.of(model)
    f, values = model.residual_and_jacobian_values(x, u, xs)
    c, dc = model.capacitances(x)
    xdot = np.zeros_like(f)
    dyn = model.dynamic_index
    xdot[dyn] = f[dyn] / c[dyn]
    a_values = values[pat.select_a].copy()
    a_values[pat.diagonal_a] -= xdot * dc
    b_values = values[pat.select_b]
    v_values = values[pat.select_v]
    n, m, n_s = model.n_states, model.n_inputs, model.n_sinks
    A = _sparse(a_values, pat.rows_a, pat.cols_a, pat.csr_a, (n, n))
    B = _sparse(b_values, pat.rows_b, pat.cols_b, pat.csr_b, (n, m))
    V = _sparse(v_values, pat.rows_v, pat.cols_v, pat.csr_v, (n, n_s))
    W = f - A @ x - B @ u - V @ xs
    return LinearModel(C=c, A=A, B=B, V=V, W=W, a_values=a_values, b_values=b_values,
                       v_values=v_values, pattern=pat, x=x, u=u, xs=xs,
                       dynamic_index=model.dynamic_index,
                       algebraic_index=model.algebraic_index)
