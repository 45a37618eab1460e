"""The algebraic states of a :class:`~ccdmpc.model.graph_model.GraphModel`: their solve,
and the dynamic right-hand side and Jacobian with them eliminated (the Python path).

:class:`AlgebraicStates` is a part of :class:`GraphModel` (a mixin): it uses the model's
residual pass and Jacobian values. The plant's compiled path
(:mod:`ccdmpc.model.hold_functions`) reproduces these to rounding and falls back on them.

Where a solve starts is the caller's: an :class:`AlgebraicWarmStart` (the last solve's
algebraic states and the algebraic Jacobian's LU at the last input), which a run's plant
owns and passes to every solve of its run. Without one a solve starts afresh, as in a new
model.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from ccdmpc.model.contributions import edge_flows_into, residual_and_scale
from ccdmpc.model.elimination import eliminated_block

_getrs = lapack.dgetrs


class AlgebraicSolveError(RuntimeError):
    """The algebraic states could not be solved (singular or non-converging Newton)."""


@dataclass
class AlgebraicWarmStart:
    """Where the algebraic solves of one run start (mutable: one per run, one thread).

    Attributes
    ----------
    guess : ndarray
        The algebraic states the next solve of a dynamic state starts from (the last one's).
    lu : tuple or None
        ``(input bytes, (lu, piv))``: the algebraic Jacobian's LU (``scipy.linalg.lu_factor``)
        at that input, reused while the input stays (the algebraic rows are usually linear in
        the algebraic states, with a Jacobian that depends on the input and the design only).
    """

    guess: np.ndarray
    lu: tuple | None = None


class AlgebraicStates:
    """Algebraic solve and eliminated dynamics of a graph model (see the module text)."""

    def warm_start(self) -> AlgebraicWarmStart:
        """A fresh warm start for this model's solves: zero algebraic states, no LU."""
        return AlgebraicWarmStart(np.zeros(self.algebraic_index.size))

    # -- algebraic states ------------------------------------------------------------
    def _algebraic_layout(self):
        if getattr(self, "_alg_layout", None) is None:
            rows, cols, _, _ = self._pattern()
            pos = np.full(self.n_states, -1)
            pos[self.algebraic_index] = np.arange(self.algebraic_index.size)
            sel = np.flatnonzero((cols < self.n_states) & (pos[rows] >= 0)
                                 & (pos[np.minimum(cols, self.n_states - 1)] >= 0))
            self._alg_layout = (sel, pos[rows[sel]], pos[cols[sel]])
        return self._alg_layout

    def _residual_with_scale(self, x, u, xs, alpha=None) -> tuple[np.ndarray, np.ndarray]:
        """Residual and, per row, the sum of the magnitudes of its terms (before any
        cancellation inside an edge's polynomial: the scale of its rounding error).

        ``alpha`` (the edge parameters at this point) may be passed when known."""
        z = np.concatenate([x, xs])
        u = np.asarray(u, dtype=float)
        if alpha is None:
            alpha, _ = self._alphas(z, u, gradients=False)
        f = np.empty(self.n_states)
        scale = np.empty(self.n_states)
        c = self.packed.contributions
        residual_and_scale(z, u, alpha * self.psi, c.rows64, c.edges64, c.tails, c.heads,
                           c.inputs, c.signs, c.coef, f, scale)
        return f, scale

    def solve_algebraic(self, x: np.ndarray, u: np.ndarray, xs: np.ndarray, *,
                        tol: float = 1e-10, max_iter: int = 25,
                        alpha: np.ndarray | None = None,
                        warm: AlgebraicWarmStart | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Consistent ``x`` (algebraic states solved) and the residual ``f`` there.

        Newton's method with the analytic algebraic Jacobian; one step when the algebraic
        rows are linear in the algebraic states. Converged when every algebraic residual
        is below ``tol`` times the sum of the magnitudes of the flows in its balance.

        ``alpha``, the edge parameters at ``x``, may be passed when they read no algebraic
        state (they are then the same at the solution). ``warm`` gives the LU at this input,
        when it has it, and keeps the one this solve factorizes.

        Raises
        ------
        AlgebraicSolveError
            If the algebraic Jacobian is singular or Newton does not converge.
        """
        x = np.array(x, dtype=float)
        u = np.asarray(u, dtype=float)
        xs = np.asarray(xs, dtype=float)
        ia = self.algebraic_index
        if ia.size == 0:
            return x, self.residual(x, u, xs)
        layout = self._algebraic_layout()
        # Fast path: the algebraic rows are usually linear in the algebraic states with a
        # Jacobian that depends on the inputs and design only (g_a = G(x_d, u) + H x_a).
        # Reuse its LU factorization for this input and verify the result; fall back to
        # full Newton when the check fails.
        cached = None if warm is None else warm.lu
        if cached is not None and cached[0] == u.tobytes():
            f = self._step_with_lu(x, u, xs, cached[1], alpha, tol)
            if f is not None:
                return x, f
        return self._newton(x, u, xs, layout, tol, max_iter, warm)

    def _step_with_lu(self, x, u, xs, lu, alpha, tol) -> np.ndarray | None:
        """One Newton step on the algebraic states of ``x`` (in place) with the algebraic
        Jacobian's ``lu`` at this input; the residual there when it passes the acceptance
        test, else None."""
        ia = self.algebraic_index
        if self.packed.alpha_reads_algebraic:
            alpha = None
        elif alpha is None:
            alpha = self._alphas(np.concatenate([x, xs]), u, gradients=False)[0]
        f, _ = self._residual_with_scale(x, u, xs, alpha)
        lu, piv = lu
        x[ia] -= _getrs(lu, piv, f[ia])[0]
        f, scale = self._residual_with_scale(x, u, xs, alpha)
        if np.all(np.abs(f[ia]) <= tol * scale[ia] + 1e-300):
            return f
        return None

    def _newton(self, x, u, xs, layout, tol, max_iter, warm) -> tuple[np.ndarray, np.ndarray]:
        """Newton's method on the algebraic states of ``x`` (in place), factorizing the
        algebraic Jacobian at every iterate (``warm`` keeps the last LU)."""
        ia, n_a = self.algebraic_index, self.algebraic_index.size
        sel, r, c = layout
        rows, _, inverse, _ = self._pattern()
        for _ in range(max_iter):
            f, (_, _, vals) = self._evaluate(x, u, xs, jacobian=True)
            values = np.bincount(inverse, weights=np.concatenate([vals, np.zeros(self.n_states)]),
                                 minlength=rows.size)
            jaa = np.zeros((n_a, n_a))
            jaa[r, c] = values[sel]
            if not np.all(np.isfinite(jaa)) or not np.all(np.isfinite(f[ia])):
                raise AlgebraicSolveError(f"{self.graph.name}: non-finite algebraic residual "
                                          "or Jacobian")
            with warnings.catch_warnings():
                warnings.simplefilter("error", sla.LinAlgWarning)
                try:
                    lu = sla.lu_factor(jaa, check_finite=False)
                    step = sla.lu_solve(lu, f[ia], check_finite=False)
                except (sla.LinAlgError, sla.LinAlgWarning, ValueError) as exc:
                    raise AlgebraicSolveError(
                        f"{self.graph.name}: algebraic Jacobian singular ({exc})"
                    ) from exc
            if not np.all(np.isfinite(step)):
                raise AlgebraicSolveError(f"{self.graph.name}: algebraic Jacobian singular")
            if warm is not None:
                warm.lu = (u.tobytes(), lu)
            x[ia] -= step
            f, scale = self._residual_with_scale(x, u, xs)
            scale = scale[ia]
            if np.all(np.abs(f[ia]) <= tol * scale + 1e-300) or np.max(np.abs(step)) <= \
                    1e-14 * (1.0 + np.max(np.abs(x[ia]))):
                return x, f
        raise AlgebraicSolveError(
            f"{self.graph.name}: algebraic Newton did not converge in {max_iter} iterations"
        )

    def consistent(self, x: np.ndarray, u: np.ndarray, xs: np.ndarray, *, tol: float = 1e-10,
                   max_iter: int = 25, warm: AlgebraicWarmStart | None = None) -> np.ndarray:
        """Return ``x`` with its algebraic states solved so that ``f_a(x) = 0`` (starting from
        its own algebraic states; ``warm`` as in :meth:`solve_algebraic`)."""
        return self.solve_algebraic(x, u, xs, tol=tol, max_iter=max_iter, warm=warm)[0]

    # -- dynamic right-hand side -----------------------------------------------------
    def _full_state_and_residual(self, x_dynamic, u, xs, guess=None, warm=None):
        warm = self.warm_start() if warm is None else warm
        x = np.zeros(self.n_states)
        x[self.dynamic_index] = x_dynamic
        x[self.algebraic_index] = warm.guess if guess is None else guess
        x, f = self.solve_algebraic(x, u, xs, warm=warm)
        warm.guess = x[self.algebraic_index]
        return x, f

    def full_state(self, x_dynamic: np.ndarray, u, xs, guess: np.ndarray | None = None,
                   warm: AlgebraicWarmStart | None = None):
        """Assemble ``x`` from dynamic states and consistent algebraic states (solved from
        ``guess``, else from ``warm``'s, which keeps the result)."""
        return self._full_state_and_residual(x_dynamic, u, xs, guess, warm)[0]

    def full_state_and_flows(self, x_dynamic, u, xs, warm: AlgebraicWarmStart | None = None
                             ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`full_state` and :meth:`edge_flows` there, sharing the edge parameters.

        A measurement: it starts from ``warm`` and leaves it as it was (the plant's
        right-hand sides reuse it, so measuring a run never changes its rounding).
        """
        warm = self.warm_start() if warm is None else warm
        saved = (warm.guess, warm.lu)
        try:
            return self._full_state_and_flows(x_dynamic, u, xs, warm)
        finally:
            warm.guess, warm.lu = saved

    def _full_state_and_flows(self, x_dynamic, u, xs, warm) -> tuple[np.ndarray, np.ndarray]:
        u = np.asarray(u, dtype=float)
        x = np.zeros(self.n_states)
        x[self.dynamic_index] = x_dynamic
        x[self.algebraic_index] = warm.guess
        alpha = None
        if not self.packed.alpha_reads_algebraic:
            alpha = self._alphas(np.concatenate([x, xs]), u, gradients=False)[0]
        x, _ = self.solve_algebraic(x, u, xs, alpha=alpha, warm=warm)
        z = np.concatenate([x, xs])
        if alpha is None:
            alpha = self._alphas(z, u, gradients=False)[0]
        flows = np.empty(self.n_edges)
        p = self.packed.flows
        edge_flows_into(z, u, alpha * self.psi, p.tails, p.heads, p.inputs, p.coef, flows)
        return x, flows

    def dynamic_derivative(self, x_dynamic, u, xs,
                           warm: AlgebraicWarmStart | None = None) -> np.ndarray:
        """``dx_d/dt`` with the algebraic states eliminated (solved from ``warm``)."""
        x, f = self._full_state_and_residual(x_dynamic, u, xs, warm=warm)
        c = self.packed.capacitance_base * self.psi_c
        for i, param in self.packed.nonlinear_capacitances:
            c[i] = float(param.function(float(x[i]))) * self.psi_c[i]
        idx = self.dynamic_index
        return f[idx] / c[idx]

    def dynamic_jacobian(self, x_dynamic, u, xs,
                         warm: AlgebraicWarmStart | None = None) -> np.ndarray:
        """Analytic ``d(dx_d/dt)/dx_d`` with the algebraic states eliminated (dense; solved
        from ``warm``)."""
        x = self.full_state(x_dynamic, u, xs, warm=warm)
        f, values = self.residual_and_jacobian_values(x, u, xs)
        rows, cols, _, _ = self._pattern()
        on_x = cols < self.n_states
        jx = np.zeros((self.n_states, self.n_states))
        jx[rows[on_x], cols[on_x]] = values[on_x]
        c, dc = self.capacitances(x)
        d, a = self.dynamic_index, self.algebraic_index
        jdd = eliminated_block(jx, d, a)
        xdot = f[d] / c[d]
        jdd = jdd / c[d][:, None]
        jdd[np.diag_indices_from(jdd)] -= xdot * dc[d] / c[d]
        return jdd
