"""The controller and integrator seams: a toy backend and a toy integrator, each added by
one registration line, run through the closed loop and the plant."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ccdmpc.closedloop import DriveCycle, run_closed_loop
from ccdmpc.integrate.integrators import INTEGRATORS, register_integrator
from ccdmpc.integrate.plant import Plant, PlantSettings
from ccdmpc.model import build_model
from ccdmpc.mpc import MPCSettings, make_controller, register_qp_path
from ccdmpc.mpc.backends import QP_PATHS
from ccdmpc_problems.toys import battery_bus
from tests.oracles import register_oracles


class RecordingBackend:
    """Wraps the condensed backend and records each call's reference."""

    calls: list = []

    def __init__(self, model, spec, settings, prediction_algebraic):
        from dataclasses import replace

        self.inner = make_controller(model, spec, replace(settings, backend="condensed"),
                                     prediction_algebraic)
        self.prediction_algebraic = self.inner.prediction_algebraic
        self.hold_stage_offset = self.inner.hold_stage_offset

    compile_count = property(lambda self: self.inner.compile_count)
    retries = property(lambda self: self.inner.retries)

    def solve(self, lin, x_now, u_last, reference, sinks):
        RecordingBackend.calls.append(np.array(reference))
        return self.inner.solve(lin, x_now, u_last, reference, sinks)


class RadauIntegrator:
    """scipy's ``solve_ivp(method="Radau")`` behind the integrator interface."""

    def __init__(self, rhs, jac, t0, y0, t1, settings, compiled=None, workspace=None):
        self.args = (rhs, (t0, t1), y0)
        self.options = {"jac": jac, "rtol": settings.rtol, "atol": settings.atol,
                        "max_step": settings.max_step_s}
        self.nfev = self.njev = 0

    def run(self, sample_times):
        sol = solve_ivp(*self.args, method="Radau", dense_output=True, **self.options)
        self.nfev, self.njev = sol.nfev, sol.njev
        samples = None if sample_times is None or not len(sample_times) \
            else sol.sol(sample_times).T
        return sol.success, sol.message, sol.t[1:], sol.y.T[1:], samples


class CompiledRadauIntegrator(RadauIntegrator):
    """Radau whose right-hand side is the hold's compiled one (never the Python ``rhs`` it
    is given), with the evaluations and their calls back into Python counted."""

    counts: dict = {}

    def __init__(self, rhs, jac, t0, y0, t1, settings, compiled=None, workspace=None):
        assert compiled is not None, "the plant hands a compiled model its compiled rhs"
        counts = CompiledRadauIntegrator.counts

        def counting(name, function):
            def call(*args):
                counts[name] = counts.get(name, 0) + 1
                return function(*args)
            return call

        hooks = ("set_point", "solve", "solve_in_python")
        counted = replace(compiled, **{k: counting(k, getattr(compiled, k)) for k in hooks})
        super().__init__(counting("evaluations", counted), jac, t0, y0, t1, settings)


@pytest.fixture
def registered():
    backends, integrators = dict(QP_PATHS), dict(INTEGRATORS)
    register_qp_path("recording", RecordingBackend)  # the one registration line
    register_integrator("radau", RadauIntegrator)  # the one registration line
    register_integrator("compiled_radau", CompiledRadauIntegrator)
    CompiledRadauIntegrator.counts = {}
    register_oracles()
    RecordingBackend.calls = []
    yield
    QP_PATHS.clear()
    QP_PATHS.update(backends)
    INTEGRATORS.clear()
    INTEGRATORS.update(integrators)


def test_a_registered_backend_runs_the_closed_loop(registered):
    model = build_model(battery_bus.build_system())
    cycle = DriveCycle("toy", np.array([0, 4.0]), np.array([0, 8.0]))
    settings = MPCSettings(dt_s=0.5)
    runs = {b: run_closed_loop(model, battery_bus.control_spec(), cycle,
                               MPCSettings(dt_s=0.5, backend=b))
            for b in ("condensed", "recording", "sparse_hold", "direct_clarabel")}
    assert settings.qp_path == "condensed"
    assert all(r.ok for r in runs.values())
    assert len(RecordingBackend.calls) == runs["recording"].metrics["mpc_calls"] == 4
    # the wrapped backend solves the same QPs: equal to rounding (1e-13 measured)
    np.testing.assert_allclose(runs["recording"].states, runs["condensed"].states,
                               rtol=1e-10, atol=1e-10)
    assert RecordingBackend.calls[1][0] == pytest.approx(2.0 * 10.0)  # 2 mph at t = 1 s, x10
    for other in ("sparse_hold", "direct_clarabel"):  # the same QP, posed otherwise
        np.testing.assert_allclose(runs[other].states, runs["condensed"].states, rtol=1e-4,
                                   atol=1e-6)


def test_a_registered_integrator_holds_like_the_default(registered):
    model = build_model(battery_bus.build_system())
    u, xs = model.input_nominal.copy(), model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs)
    u = np.clip(1.3 * u, model.input_lower, model.input_upper)  # a step in the inputs
    samples = np.array([0.25, 0.5, 1.0])
    tight = {"rtol": 1e-9, "atol": 1e-9}
    holds = {m: Plant(model, PlantSettings(method=m, **tight)).hold(0.0, 1.0, x, u, samples)
             for m in ("bdf", "radau")}
    assert all(h.success for h in holds.values())
    assert holds["radau"].n_rhs > 0 and holds["radau"].step_times[-1] == 1.0
    scale = 1.0 + np.abs(holds["bdf"].x)
    assert np.max(np.abs(holds["radau"].x - holds["bdf"].x) / scale) < 1e-6
    assert np.max(np.abs(holds["radau"].samples - holds["bdf"].samples)
                  / (1.0 + np.abs(holds["bdf"].samples))) < 1e-5
    assert np.max(np.abs(holds["bdf"].x - x) / (1.0 + np.abs(x))) > 1e-4  # it did move


def test_a_registered_integrator_can_evaluate_the_compiled_kernel(registered):
    """The plant hands every integrator the hold's compiled right-hand side: one that
    evaluates only it holds like the default to 1e-6, and its evaluations solve in the
    compiled kernel (Python is called back only for the first factorization)."""
    model = build_model(battery_bus.build_system())
    u, xs = model.input_nominal.copy(), model.sink_values(0.0)
    x = model.consistent(model.initial_state, u, xs)
    u = np.clip(1.3 * u, model.input_lower, model.input_upper)
    tight = {"rtol": 1e-9, "atol": 1e-9}
    holds = {m: Plant(model, PlantSettings(method=m, **tight)).hold(0.0, 1.0, x, u)
             for m in ("bdf", "compiled_radau")}
    assert all(h.success for h in holds.values())
    counts = CompiledRadauIntegrator.counts
    assert counts["evaluations"] == holds["compiled_radau"].n_rhs > 10
    assert counts.get("solve", 0) <= 1 and counts.get("solve_in_python", 0) == 0
    scale = 1.0 + np.abs(holds["bdf"].x)
    assert np.max(np.abs(holds["compiled_radau"].x - holds["bdf"].x) / scale) < 1e-6
    assert np.max(np.abs(holds["bdf"].x - x) / (1.0 + np.abs(x))) > 1e-4  # it did move


@pytest.mark.parametrize("make, message", [
    (lambda: PlantSettings(method="euler"), "method must be one of .'bdf'"),
    (lambda: MPCSettings(backend="qp"), "backend must be 'auto' or one of .'condensed'"),
    (lambda: MPCSettings(backend="condensed", discretization="forward_euler"),
     "backend 'condensed' supports discretization .'exact_hold',., not 'forward_euler'"),
])
def test_unknown_backends_and_integrators_are_one_line_errors(make, message):
    with pytest.raises(ValueError, match=message) as info:
        make()
    assert "\n" not in str(info.value)
