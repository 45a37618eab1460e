"""The exact zero-order-hold maps of a linearization, and its reduction to dynamic states.

A linearization ``C x' = A x + B u + r`` is reduced to its dynamic states by eliminating
the algebraic ones, ``x_a = M x_d + N u + c``, which gives ``x_d' = F x_d + G u + g``. With
the input held over a step of length ``dt`` and ``Z = dt [[F, G, g], [0, 0, 0]]`` (the
generator over ``[x_d, u, 1]``), one step and the step's mean state are exactly

    step = top rows of expm(Z) = [phi_0(X), phi_1(X) K],
    mean = top rows of (1/dt) int_0^dt expm(Z t/dt) dt = top rows of phi_1(Z)
         = [phi_1(X), phi_2(X) K],

with ``X = dt F``, ``K = dt [G, g]`` and ``phi_k(X) = sum_i X^i / (i + k)!``. They are
computed by scaling and squaring on the blocks (:func:`phi_blocks`): a Taylor polynomial at
``Y = X / 2^s``, then ``s`` doublings

    phi_0(2Y) = phi_0(Y)^2,       phi_1(2Y) = (I + phi_0(Y)) phi_1(Y) / 2,
    [phi_1 K](2Y, 2K) = (I + phi_0) [phi_1 K],
    [phi_2 K](2Y, 2K) = ((I + phi_0) [phi_2 K] + [phi_1 K]) / 2,

which never forms the ``(n_d + n_u + 1)``-square generator. ``phi_1(X)`` itself (the mean's
state block) is not formed either: only products with it are needed (the energy price's row
before the solve, the plan's mean states after it), and ``phi_1(2Y) = phi_1(Y) (I +
phi_0(Y)) / 2`` applies it to rows or columns level by level from the kept ``phi_0`` of each
level (:class:`HoldMaps`). A doubling then costs one ``n_d``-square product and one
``n_d x 2 (n_u + 1)``; the polynomial and the doublings run compiled (numba, ``cache=True``,
BLAS products). The numbers are those of one exponential of Van Loan's augmented matrix
``[[Z, I], [0, 0]]`` (to rounding; see the tests).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from ccdmpc.linearization.linearize import LinearModel

#: Taylor polynomial of ``phi_2`` at ``||X / 2^s||_1 <= SCALED_NORM``: degree
#: ``4 * TAYLOR_BLOCKS - 1``, evaluated by Paterson-Stockmeyer in powers of ``Y^4``; the first
#: omitted term is ``1 / 22! < 1e-21`` relative.
TAYLOR_BLOCKS = 5
SCALED_NORM = 1.0


def eliminate_algebraic(A: np.ndarray, B: np.ndarray, capacitance: np.ndarray,
                        r: np.ndarray, dyn: np.ndarray, alg: np.ndarray):
    """``(F, H, (M, N, c))``: ``x_d' = F x_d + H [u; 1]`` and ``x_a = M x_d + N u + c``.

    Parameters
    ----------
    A, B : ndarray
        Dense ``A_p`` (n, n) and ``B_p`` (n, m).
    capacitance : ndarray
        ``C_p`` (n,), nonzero on ``dyn``.
    r : ndarray
        Offset ``V_p x_s + W_p`` (n,).
    dyn, alg : ndarray of int
        Dynamic and algebraic states of the prediction model.
    """
    n_d, m = dyn.size, B.shape[1]
    if alg.size:
        lu = sla.lu_factor(A[np.ix_(alg, alg)], check_finite=False)
        K = sla.lu_solve(lu, np.hstack([A[np.ix_(alg, dyn)], B[alg], r[alg][:, None]]),
                         check_finite=False)
        M, N, c = -K[:, :n_d], -K[:, n_d:n_d + m], -K[:, -1]
        A_da = A[np.ix_(dyn, alg)]
        F = A[np.ix_(dyn, dyn)] + A_da @ M
        H = np.hstack([B[dyn], r[dyn][:, None]]) + A_da @ np.hstack([N, c[:, None]])
    else:
        M, N, c = np.zeros((0, n_d)), np.zeros((0, m)), np.zeros(0)
        F, H = A[np.ix_(dyn, dyn)], np.hstack([B[dyn], r[dyn][:, None]])
    inv_c = (1.0 / capacitance[dyn])[:, None]
    return F * inv_c, H * inv_c, (M, N, c)


class Eliminator:
    """:func:`eliminate_algebraic` for one model's fixed Jacobian pattern: the blocks are
    scattered straight from the linearization's values (no sparse matrix, no fancy
    indexing of a dense one).

    Parameters
    ----------
    pattern : JacobianPattern
    dyn, alg : ndarray of int
        Dynamic and algebraic states of the prediction model.
    m : int
        Number of inputs.
    """

    def __init__(self, pattern, dyn: np.ndarray, alg: np.ndarray, m: int) -> None:
        n = int(max(dyn.max(initial=-1), alg.max(initial=-1))) + 1
        where = np.full(n, -1)
        is_alg = np.zeros(n, dtype=bool)
        is_alg[alg] = True
        where[dyn] = np.arange(dyn.size)
        where[alg] = np.arange(alg.size)
        self.dyn, self.alg, self.m = dyn, alg, m
        ra, ca = pattern.rows_a, pattern.cols_a
        self.a_blocks = {}
        for name, (rows_alg, cols_alg) in {"aa": (True, True), "ad": (True, False),
                                           "da": (False, True), "dd": (False, False)}.items():
            k = np.flatnonzero((is_alg[ra] == rows_alg) & (is_alg[ca] == cols_alg))
            self.a_blocks[name] = (k, where[ra[k]], where[ca[k]])
        rb, cb = pattern.rows_b, pattern.cols_b
        self.b_blocks = {}
        for name, rows_alg in (("a", True), ("d", False)):
            k = np.flatnonzero(is_alg[rb] == rows_alg)
            self.b_blocks[name] = (k, where[rb[k]], cb[k])

    def __call__(self, lin: LinearModel, r: np.ndarray):
        """``(F, H, (M, N, c))`` of :func:`eliminate_algebraic` for ``lin`` and offset
        ``r``."""
        na, nd, m = self.alg.size, self.dyn.size, self.m
        sizes = {"a": na, "d": nd}
        blocks = {}
        for name, (k, i, j) in self.a_blocks.items():
            block = np.zeros((sizes[name[0]], sizes[name[1]]))
            block[i, j] = lin.a_values[k]
            blocks[name] = block
        rhs_a = np.zeros((na, nd + m + 1))  # [A_ad, B_a, r_a]
        rhs_a[:, :nd] = blocks["ad"]
        H = np.zeros((nd, m + 1))  # [B_d, r_d]
        for name, target in (("a", rhs_a[:, nd:nd + m]), ("d", H[:, :m])):
            k, i, j = self.b_blocks[name]
            target[i, j] = lin.b_values[k]
        rhs_a[:, -1] = r[self.alg]
        H[:, -1] = r[self.dyn]
        F = blocks["dd"]
        if na:
            lu, piv, info = lapack.dgetrf(blocks["aa"])
            inverse, info_inv = lapack.dgetri(lu, piv)[:2] if info == 0 else (None, info)
            if info or info_inv:
                raise np.linalg.LinAlgError("the algebraic block is singular")
            K = -(inverse @ rhs_a)  # LAPACK's inverse and one product: faster than getrs
            F = F + blocks["da"] @ K[:, :nd]
            H = H + blocks["da"] @ K[:, nd:]
            M, N, c = K[:, :nd], K[:, nd:nd + m], K[:, -1]
        else:
            M, N, c = np.zeros((0, nd)), np.zeros((0, m)), np.zeros(0)
        inv_c = (1.0 / lin.C[self.dyn])[:, None]
        return F * inv_c, H * inv_c, (M, N, c)


@dataclass
class HoldMaps:
    """One step's maps over ``[x_d, u, 1]``: ``x_{j+1} = step @ z`` and the step's mean
    ``xbar_j = phi_1 x_j + mean_input @ [u; 1]``.

    Attributes
    ----------
    step : ndarray, shape (n_d, n_d + m + 1)
        ``[Phi, Gamma, o]``.
    mean_input : ndarray, shape (n_d, m + 1)
        The mean's input and offset block ``phi_2(X) K``.
    alg_map : tuple
        ``(M, N, c)``: ``x_a = M x_d + N u + c``.
    """

    step: np.ndarray
    mean_input: np.ndarray
    alg_map: tuple
    phi1_base: np.ndarray  # phi_1 at the smallest scale, or phi_1 itself (no levels)
    levels: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # phi_0 of
    # each level before its doubling

    def mean_left(self, rows: np.ndarray) -> np.ndarray:
        """``rows @ phi_1``."""
        out = np.ascontiguousarray(rows @ self.phi1_base)
        return _levels_left(out, self.levels) if len(self.levels) else out

    def mean_right(self, cols: np.ndarray) -> np.ndarray:
        """``phi_1 @ cols``."""
        out = np.ascontiguousarray(self.phi1_base @ cols)
        return _levels_right(out, self.levels) if len(self.levels) else out

    @property
    def mean(self) -> np.ndarray:
        """The full mean map ``[phi_1, mean_input]``."""
        return np.hstack([self.mean_right(np.eye(self.step.shape[0])), self.mean_input])


def scaling_exponent(X2: np.ndarray, X3: np.ndarray) -> int:
    """The least ``s`` with ``alpha / 2^s <= SCALED_NORM``, ``alpha = max(||X^2||^(1/2),
    ||X^3||^(1/3))`` (1-norms): every power ``Y^i``, i >= 2, is a product of squares and
    at most one cube, so ``||Y^i|| <= (alpha / 2^s)^i`` bounds the Taylor tail (Al-Mohy and
    Higham's argument); sharper than ``||X||`` for the non-normal linearizations here."""
    if X2.size == 0:
        return 0
    alpha = max(float(np.abs(X2).sum(axis=0).max()) ** 0.5,
                float(np.abs(X3).sum(axis=0).max()) ** (1.0 / 3.0))
    return max(0, int(np.ceil(np.log2(alpha / SCALED_NORM)))) if alpha > SCALED_NORM else 0


def phi_blocks(X: np.ndarray, K: np.ndarray):
    """``(phi_0(X), phi_1(X) K, phi_2(X) K, phi_1(X / 2^s), levels)`` by scaling and
    squaring (module docstring); ``levels[i]`` is the ``phi_0`` before doubling ``i``."""
    k = K.shape[1]
    X2 = X @ X
    X3 = X2 @ X
    s = scaling_exponent(X2, X3)
    Y2 = X2 * 4.0 ** -s
    factorial = np.cumprod(np.concatenate([[1.0], np.arange(1.0, 4 * TAYLOR_BLOCKS + 2)]))
    expo, W, phi1, levels = _phi_kernel(
        X * 2.0 ** -s, Y2, X3 * 8.0 ** -s, Y2 @ Y2, np.ascontiguousarray(K * 2.0 ** -s),
        1.0 / factorial[2:], TAYLOR_BLOCKS, s)
    return expo, W[:, :k], W[:, k:], phi1, levels


@numba.njit(cache=True, nogil=True)
def _phi_kernel(Y, Y2, Y3, Y4, Ks, c, blocks, s):  # pragma: no cover - compiled
    """The Taylor polynomials at ``Y`` (Paterson-Stockmeyer in ``Y^4``; ``c[i] =
    1 / (i + 2)!``) and ``s`` doublings; the products are BLAS's (numba's ``@``)."""
    n, k = Y.shape[0], Ks.shape[1]
    j = blocks - 1
    phi2 = c[4 * j + 1] * Y + c[4 * j + 2] * Y2 + c[4 * j + 3] * Y3
    for i in range(n):
        phi2[i, i] += c[4 * j]
    for j in range(blocks - 2, -1, -1):
        block = c[4 * j + 1] * Y + c[4 * j + 2] * Y2 + c[4 * j + 3] * Y3
        for i in range(n):
            block[i, i] += c[4 * j]
        phi2 = Y4 @ phi2 + block
    phi1 = Y @ phi2
    for i in range(n):
        phi1[i, i] += 1.0
    expo = Y @ phi1
    for i in range(n):
        expo[i, i] += 1.0
    W = np.empty((n, 2 * k))  # [phi_1 K | phi_2 K] at the current scale
    W[:, :k] = phi1 @ Ks
    W[:, k:] = phi2 @ Ks
    levels = np.empty((s, n, n))
    for level in range(s):
        T = expo @ W
        for a in range(n):
            for b in range(k):
                T[a, b] += W[a, b]
                T[a, k + b] = ((T[a, k + b] + W[a, k + b]) + W[a, b]) * 0.5
        levels[level] = expo
        expo = expo @ expo
        W = T
    return expo, W, phi1, levels


@numba.njit(cache=True, nogil=True)
def _levels_left(out, levels):  # pragma: no cover - compiled
    """``out @ phi_1`` from ``out @ phi_1(Y)``: ``phi_1(2Y) = phi_1(Y) (I + phi_0(Y)) / 2``
    level by level."""
    for i in range(levels.shape[0]):
        out = 0.5 * (out + out @ levels[i])
    return out


@numba.njit(cache=True, nogil=True)
def _levels_right(out, levels):  # pragma: no cover - compiled
    """``phi_1 @ out`` from ``phi_1(Y) @ out``, level by level."""
    for i in range(levels.shape[0]):
        out = 0.5 * (out + levels[i] @ out)
    return out


def exact_hold_maps(lin: LinearModel, dyn: np.ndarray, alg: np.ndarray, dt: float,
                    r: np.ndarray, method: str = "exact"):
    """``(step, mean, (M, N, c))`` (see :func:`hold_maps`): ``step`` is the top rows of
    ``E(dt)`` and ``mean`` of the step's mean of ``E(t)`` (over ``[x_d, u, 1]``)."""
    maps = hold_maps(lin, dyn, alg, dt, r, method)
    return maps.step, maps.mean, maps.alg_map


def hold_maps(lin: LinearModel, dyn: np.ndarray, alg: np.ndarray, dt: float,
              r: np.ndarray, method: str = "exact",
              eliminator: Eliminator | None = None) -> HoldMaps:
    """The maps of one held step of the linearization ``lin`` (offset ``r``).

    The retries for a linearization with a strongly unstable mode (e.g. an unloaded engine
    on the steep part of its torque curve), whose exact powers over the horizon reach 1e10
    and make the QP numerically infeasible: ``method = "clipped"`` caps the growth rate of
    every mode at ``1 / dt`` (the eigenvalues' real parts, eigenvectors kept; every other
    mode is exact), ``"backward_euler"`` is the backward-Euler step (its end state as the
    step's mean). ``eliminator`` (built once for ``lin``'s pattern) does the algebraic
    elimination faster; without it, :func:`eliminate_algebraic` does."""
    if eliminator is None:
        F, H, alg_map = eliminate_algebraic(lin.A.toarray(), lin.B.toarray(), lin.C, r, dyn,
                                            alg)
    else:
        F, H, alg_map = eliminator(lin, r)
    n_d = dyn.size
    if method == "clipped":
        lam, vec = np.linalg.eig(F)
        capped = np.minimum(lam.real, 1.0 / dt) + 1j * lam.imag
        F = np.real(vec @ np.diag(capped) @ np.linalg.solve(vec, np.eye(n_d)))
    if method == "backward_euler":
        step = sla.solve(np.eye(n_d) - dt * F, np.hstack([np.eye(n_d), dt * H]))
        return HoldMaps(step, step[:, n_d:], alg_map, step[:, :n_d])
    expo, p1, p2, phi1, levels = phi_blocks(dt * F, dt * H)
    return HoldMaps(np.hstack([expo, p1]), p2, alg_map, phi1, levels)
