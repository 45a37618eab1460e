"""The nonlinear plant: dynamic states integrated by the integrator ``PlantSettings.method``
names (:mod:`ccdmpc.integrate.integrators`; default scipy's BDF, compiled).

Inputs are held constant over each call of :meth:`Plant.hold` (zero-order hold, as an MPC
applies them); the algebraic states are solved inside every right-hand-side evaluation.

The plant lives in the integrator's package, not in :mod:`ccdmpc.model`: it is where a
model meets an integrator. Per hold it builds the model's right-hand side
(:class:`~ccdmpc.model.hold_functions.HoldFunctions`, and the same for compiled code,
:class:`~ccdmpc.model.compiled_rhs.CompiledRHS`), picks the integrator from the registry and
hands it both, with the state it carries from hold to hold (:class:`PlantState`). The model
knows nothing of integrators (it sits on the floor below), and the closed loop reaches the
integrators only through the plant.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ccdmpc.integrate.integrators import check_integrator, integrator_class
from ccdmpc.model.algebraic import AlgebraicWarmStart
from ccdmpc.model.graph_model import AlgebraicSolveError, GraphModel
from ccdmpc.model.hold_functions import HoldFunctions
from ccdmpc.model.quasi_steady import choose_quasi_steady


@dataclass(frozen=True)
class PlantSettings:
    """Integrator settings for the plant.

    Attributes
    ----------
    rtol : float
        Relative tolerance of the integrator.
    atol : float
        Absolute tolerance of the integrator (in each state's own unit).
    max_step_s : float
        Largest step, s (``inf`` lets the integrator choose).
    quasi_steady_below_s : float or None
        Make quasi-steady (zero capacitance) the states that carry modes faster than this
        time constant, s, at the initial operating point, where doing so leaves every
        slower eigenvalue within 1 % (:mod:`ccdmpc.model.quasi_steady`). ``None`` keeps the
        full model (the paper's plant).
    method : str
        The integrator (:mod:`ccdmpc.integrate.integrators`): ``"bdf"`` (default, scipy's BDF
        with compiled steps) or a registered one.
    """

    rtol: float = 1e-5
    atol: float = 1e-5
    max_step_s: float = float("inf")
    quasi_steady_below_s: float | None = None
    method: str = "bdf"

    def __post_init__(self) -> None:
        check_integrator(self.method)
        if not (self.rtol > 0 and self.atol > 0 and self.max_step_s > 0):
            raise ValueError("rtol, atol and max_step_s must be > 0")
        if self.quasi_steady_below_s is not None and not self.quasi_steady_below_s > 0:
            raise ValueError("quasi_steady_below_s must be > 0 or None")


#: ``states_and_flows(XD, times) -> (states, flows)``: full states and edge flows at rows of
#: dynamic states ``XD`` of a hold (one row per time).
StatesAndFlows = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class HoldResult:
    """Outcome of integrating one hold period.

    ``states_and_flows`` (a successful hold's) measures the hold afterwards: the full states
    and edge flows at any of its dynamic states (the samples, the steps) with the hold's
    input, through the hold's own compiled right-hand side when it has one. It leaves the
    plant's state as it was; the energy audit calls it before the next hold.
    """

    success: bool
    x: np.ndarray  # full state at the end (algebraic consistent)
    message: str
    n_rhs: int
    n_jac: int
    sample_times: np.ndarray | None = None
    samples: np.ndarray | None = None  # dynamic states at sample_times, (k, n_dynamic)
    step_times: np.ndarray | None = None  # accepted integrator steps in (t0, t1]
    step_states: np.ndarray | None = None  # dynamic states there, (k, n_dynamic)
    states_and_flows: StatesAndFlows | None = None


@dataclass
class PlantState:
    """What one plant carries from hold to hold (a run's; used by one thread at a time).

    Attributes
    ----------
    algebraic : AlgebraicWarmStart
        Where the next algebraic solve starts: the last hold's algebraic states and the
        algebraic Jacobian's LU at the last input.
    integrator : dict
        The integrator's own workspace (``"bdf"`` keeps its Newton-matrix factorization
        plans there).
    """

    algebraic: AlgebraicWarmStart
    integrator: dict = field(default_factory=dict)


class Plant:
    """Integrates a :class:`GraphModel` between controller calls.

    Parameters
    ----------
    model : GraphModel
        The plant model (its design already set). States are exchanged in its layout.
    settings : PlantSettings, optional
    compiled : bool
        Evaluate through :class:`~ccdmpc.model.hold_functions.HoldFunctions` (compiled
        kernels); False uses :class:`GraphModel`'s Python path (the oracle).
    warm : AlgebraicWarmStart, optional
        The algebraic warm start to carry on from (the run's, when ``model`` has already
        solved the run's initial state with it); a fresh one by default.
    """

    def __init__(self, model: GraphModel, settings: PlantSettings | None = None,
                 compiled: bool = True, warm: AlgebraicWarmStart | None = None) -> None:
        self.model = model
        self.settings = settings or PlantSettings()
        self.compiled = compiled
        self.state = PlantState(model.warm_start() if warm is None else warm)

    @classmethod
    def at_operating_point(cls, model: GraphModel, settings: PlantSettings | None,
                           x: np.ndarray, u: np.ndarray, xs: np.ndarray,
                           warm: AlgebraicWarmStart | None = None) -> Plant:
        """A plant for ``model``, reduced (``quasi_steady_below_s``) at ``(x, u, xs)``.

        The reduced model keeps the full state layout; only which states are algebraic
        changes, so states pass between the plant and the controller unchanged. ``warm``
        is ``model``'s warm start so far: the plant carries it on when it keeps ``model``
        (a reduced model starts afresh).
        """
        settings = settings or PlantSettings()
        if settings.quasi_steady_below_s is None:
            return cls(model, settings, warm=warm)
        chosen = choose_quasi_steady(model, x, u, xs, settings.quasi_steady_below_s)
        if chosen.size:
            return cls(model.with_quasi_steady(chosen), settings)
        return cls(model, settings, warm=warm)

    def consistent(self, x: np.ndarray, u: np.ndarray, xs: np.ndarray) -> np.ndarray:
        """``x`` with the plant model's algebraic states solved, from this plant's warm
        start (:meth:`GraphModel.consistent`)."""
        return self.model.consistent(x, u, xs, warm=self.state.algebraic)

    def _functions(self, u: np.ndarray):
        """This hold's right-hand side and Jacobian, and its :class:`HoldFunctions` when
        they are compiled (else None: the model's Python path)."""
        model, warm = self.model, self.state.algebraic
        functions = HoldFunctions(model, u, warm) if self.compiled else None
        if functions is not None and functions.s.supported:
            return functions.rhs, functions.jac, functions

        def rhs(t, xd):
            return model.dynamic_derivative(xd, u, model.sink_values(t), warm)

        def jac(t, xd):
            return model.dynamic_jacobian(xd, u, model.sink_values(t), warm)

        return rhs, jac, functions

    def _measure(self, u: np.ndarray, functions: HoldFunctions | None) -> StatesAndFlows:
        """The hold's :attr:`HoldResult.states_and_flows`."""
        if functions is not None:
            return functions.states_and_flows
        model, warm = self.model, self.state.algebraic

        def states_and_flows(XD, times):
            pairs = [model.full_state_and_flows(xd, u, model.sink_values(t), warm)
                     for xd, t in zip(XD, times, strict=True)]
            return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

        return states_and_flows

    def hold(self, t0: float, t1: float, x: np.ndarray, u: np.ndarray,
             sample_times: np.ndarray | None = None) -> HoldResult:
        """Integrate from ``t0`` to ``t1`` with the input ``u`` held; ``x`` is the full state.

        ``sample_times`` (within ``(t0, t1]``) are returned as dynamic-state samples (from
        the integrator's own interpolant, which does not change its steps), and so are the
        accepted steps themselves.
        """
        model = self.model
        u = np.asarray(u, dtype=float)
        x = np.asarray(x, float)
        rhs, jac, functions = self._functions(u)
        compiled = functions is not None and functions.s.supported
        if sample_times is not None:
            sample_times = np.asarray(sample_times, float)
        solver = None
        y0 = x[model.dynamic_index]
        try:
            kernel = functions.compiled_rhs(y0) if compiled else None
            solver = integrator_class(self.settings.method)(
                rhs, jac, t0, y0, t1, self.settings, compiled=kernel,
                workspace=self.state.integrator)
            ok, message, step_times, step_states, samples = solver.run(sample_times)
        except (AlgebraicSolveError, FloatingPointError, np.linalg.LinAlgError) as exc:
            n_rhs, n_jac = (0, 0) if solver is None else (solver.nfev, solver.njev)
            return HoldResult(False, x, f"{type(exc).__name__}: {exc}", n_rhs, n_jac)
        n_rhs, n_jac = solver.nfev, solver.njev
        if not ok:
            return HoldResult(False, x, message, n_rhs, n_jac)
        xd = step_states[-1]
        if not np.all(np.isfinite(xd)):
            return HoldResult(False, x, "non-finite state", n_rhs, n_jac)
        try:
            full = self._end_state(t1, xd, u, functions if compiled else None)
        except AlgebraicSolveError as exc:
            return HoldResult(False, x, str(exc), n_rhs, n_jac)
        if samples is not None:
            samples[sample_times == step_times[-1]] = xd  # the final step, not its interpolant
        return HoldResult(True, full, "ok", n_rhs, n_jac, sample_times, samples, step_times,
                          step_states, self._measure(u, functions))

    def _end_state(self, t1: float, xd: np.ndarray, u: np.ndarray,
                   functions: HoldFunctions | None) -> np.ndarray:
        """The full state at the hold's end ``(t1, xd)``; the warm start left there."""
        model = self.model
        if functions is None:
            return model.full_state(xd, u, model.sink_values(t1), warm=self.state.algebraic)
        functions.rhs(t1, xd)
        full = functions.z[: model.n_states].copy()
        functions.finish()
        return full

    def simulate(self, t_eval: np.ndarray, x0: np.ndarray, inputs: np.ndarray):
        """Open-loop run: ``inputs[k]`` held on ``[t_eval[k], t_eval[k+1])``.

        Returns
        -------
        times, states, ok, message
            ``states[k]`` is the full state at ``t_eval[k]``.
        """
        t_eval = np.asarray(t_eval, dtype=float)
        u0 = np.asarray(inputs[0], float)
        x = self.consistent(np.asarray(x0, float), u0, self.model.sink_values(t_eval[0]))
        states = [x]
        for k in range(t_eval.size - 1):
            result = self.hold(t_eval[k], t_eval[k + 1], x, inputs[k])
            if not result.success:
                return t_eval[: k + 1], np.array(states), False, result.message
            x = result.x
            states.append(x)
        return t_eval, np.array(states), True, "ok"
