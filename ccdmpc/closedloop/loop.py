"""One closed-loop evaluation: MPC calls, the plant between them, objectives on the way.

Timeline (paper Sec. V.A): at a call at time ``t_k`` the plan ``u_{k+1|k} .. u_{k+Np|k}``
is computed from the measured state and the last input; its first ``inputs_applied``
inputs are held for ``dt`` each, then the controller is called again.

Failures never crash the caller: a failed QP applies the next unused input of the last
successful plan (or holds the last input when there is none) and is counted; an
integrator or algebraic failure ends the run with ``status = "failed"`` and its reason.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ccdmpc.closedloop.cycle import MPS_TO_MPH, DriveCycle
from ccdmpc.closedloop.energy_audit import EnergyAudit
from ccdmpc.closedloop.hold_nodes import measure_hold
from ccdmpc.closedloop.prediction_check import PredictionCheck
from ccdmpc.closedloop.record import ClosedLoopResult
from ccdmpc.closedloop.setup import LoopSetup, set_up
from ccdmpc.integrate.plant import PlantSettings
from ccdmpc.linearization.linearize import linearize
from ccdmpc.model.energy import EnergyAccounting
from ccdmpc.model.graph_model import AlgebraicSolveError, GraphModel
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.mpc.spec import ControlSpec
from ccdmpc.objectives import ObjectiveAccumulator, ObjectiveSettings, RunData, objective_metrics


@dataclass(frozen=True)
class ClosedLoopSettings:
    """Run-level settings.

    Attributes
    ----------
    until_s : float or None
        Stop after this much of the cycle, s (None: the whole cycle).
    max_mpc_failures : int or None
        End the run as failed after this many QP fallbacks (None: never).
    wall_time_limit_s : float or None
        End the run as failed when it has taken longer than this, s.
    """

    until_s: float | None = None
    max_mpc_failures: int | None = None
    wall_time_limit_s: float | None = None

    def __post_init__(self) -> None:
        if self.until_s is not None and not self.until_s > 0:
            raise ValueError("until_s must be > 0")


def _grid(t0: float, t1: float, step: float) -> np.ndarray:
    """Multiples of ``step`` in ``(t0, t1]`` (robust to rounding)."""
    first = np.floor(t0 / step + 1e-9) + 1
    last = np.floor(t1 / step + 1e-9)
    return np.arange(first, last + 1) * step if last >= first else np.zeros(0)


def _range_violation(spec: ControlSpec, names: list[str], times, states) -> str:
    """The reason text of the first sample outside a physical range ('' when none)."""
    for r in spec.physical_ranges:
        values = states[:, names.index(r.state)]
        bad = np.flatnonzero((values < r.lower) | (values > r.upper))
        if bad.size:
            k = int(bad[0])
            return (f"{r.name or r.state} left its physical range [{r.lower:g}, {r.upper:g}] "
                    f"at t = {times[k]:.2f} s (value {values[k]:.4g})")
    return ""


def run_closed_loop(model: GraphModel, spec: ControlSpec, cycle: DriveCycle,
                    mpc_settings: MPCSettings | None = None,
                    plant_settings: PlantSettings | None = None,
                    objective_settings: ObjectiveSettings | None = None,
                    loop_settings: ClosedLoopSettings | None = None,
                    progress: Callable[[float, float], None] | None = None) -> ClosedLoopResult:
    """Run the MPC-controlled plant over ``cycle`` and return an immutable record."""
    wall0 = time.perf_counter()
    spec.validate(model)
    run = _Run(model, spec, cycle, mpc_settings or MPCSettings(),
               objective_settings or ObjectiveSettings(), loop_settings or ClosedLoopSettings())
    try:
        setup = set_up(model, spec, run.mpc_settings, plant_settings, run.u, run.timings)
    except (AlgebraicSolveError, RuntimeError, np.linalg.LinAlgError) as exc:
        return ClosedLoopResult.failure(f"setup: {exc}", time.perf_counter() - wall0)
    run.begin(setup)
    while run.t < run.t_end - 1e-9 and run.status == "ok":
        queue = run.call_controller()
        if queue is None:
            break
        run.apply(queue, progress)
        run.check.end_call(run.x, complete=run.status == "ok")
        limit = run.loop_settings.wall_time_limit_s
        if limit is not None and time.perf_counter() - wall0 > limit:
            run.status, run.reason = "failed", f"wall-time limit {limit} s"
    return run.result(wall0)


class _Run:
    """One run's state between its steps: the time, state and last input, the controller's
    last plan, the objective accumulators, the records, counters and timings."""

    def __init__(self, model: GraphModel, spec: ControlSpec, cycle: DriveCycle,
                 mpc_settings: MPCSettings, objective_settings: ObjectiveSettings,
                 loop_settings: ClosedLoopSettings) -> None:
        self.model, self.spec, self.cycle = model, spec, cycle
        self.mpc_settings, self.objective_settings = mpc_settings, objective_settings
        self.loop_settings = loop_settings
        self.names = list(model.state_names)
        until = loop_settings.until_s
        self.t_end = cycle.duration_s if until is None else min(cycle.duration_s, until)
        self.scale = spec.tracked.reference_per_cycle_unit
        self.track = self.names.index(spec.tracked.state)
        self.bound_idx = np.array([self.names.index(b.state) for b in spec.bounds], dtype=int)
        self.energy_idx = np.array([model.edge_names.index(e) for e in spec.energy_edges],
                                   dtype=int)
        self.u = model.input_nominal.copy()
        for name, value in spec.initial_inputs.items():
            self.u[model.input_names.index(name)] = value
        self.acc = ObjectiveAccumulator(spec.tracked.objective_weight,
                                        [b.lower for b in spec.bounds],
                                        [b.upper for b in spec.bounds],
                                        [b.weight for b in spec.bounds])
        self.timings = {"linearize_s": 0.0, "mpc_setup_s": 0.0, "mpc_solve_s": 0.0,
                        "mpc_wall_s": 0.0, "plant_s": 0.0, "objectives_s": 0.0,
                        "audit_nodes_s": 0.0, "reduction_s": 0.0}
        self.counters = {"mpc_calls": 0, "mpc_failures": 0, "mpc_compiles": 0,
                         "plant_rhs": 0, "plant_jac": 0, "plant_steps": 0}
        self.times, self.states, self.applied = [0.0], [], []
        self.failure_statuses: dict[str, int] = {}
        self.status, self.reason = "ok", ""

    def begin(self, setup: LoopSetup) -> None:
        """Start from ``setup``: the audit, the prediction check, the first samples."""
        model, spec = self.model, self.spec
        self.x, self.plant, self.mpc = setup.x, setup.plant, setup.mpc
        self.counters["mpc_compiles"] += self.mpc.compile_count
        accounting = spec.energy or EnergyAccounting()
        self.audit = EnergyAudit(self.plant.model, accounting, self.x)
        self.check = PredictionCheck(
            None if accounting.charge_state is None
            else self.names.index(accounting.charge_state),
            None if accounting.battery_current_state is None
            else self.names.index(accounting.battery_current_state))
        self.energy_row = np.zeros(model.n_edges)
        self.energy_row[self.energy_idx] = 1.0
        self.states.append(self.x.copy())
        power = 0.0
        if self.energy_idx.size:
            flows = model.edge_flows(self.x, self.u, model.sink_values(0.0))
            power = float(flows[self.energy_idx].sum())
        self.acc.add_power([0.0], [power])
        self.t = 0.0
        self.last_plan, self.last_plan_used = None, 0
        settings = self.objective_settings
        self.energy_every = max(1, int(round(settings.energy_sample_interval_s
                                             / settings.sample_interval_s)))
        self.sample_counter = 0
        sampled = {self.track, *self.bound_idx.tolist(),
                   *(self.names.index(r.state) for r in spec.physical_ranges)}
        self.full_samples = bool(self.plant.model.algebraic[sorted(sampled)].any())

    def call_controller(self) -> list | None:
        """One MPC call at ``t``: the inputs to hold next (the plan's first
        ``inputs_applied``, or on a failed QP the last plan's unused ones); None when the
        run ends on too many fallbacks."""
        model, settings = self.model, self.mpc_settings
        dt, N = settings.dt_s, settings.horizon
        stage_times = self.t + dt * np.arange(N + 1)
        t_lin = time.perf_counter()
        lin = linearize(model, self.x, self.u, model.sink_values(self.t))
        self.timings["linearize_s"] += time.perf_counter() - t_lin
        sinks = np.array([model.sink_values(s) for s in stage_times[:N]])
        t_mpc = time.perf_counter()
        plan = self.mpc.solve(lin, self.x, self.u, self.cycle.speed(stage_times) * self.scale,
                              sinks)
        self.timings["mpc_wall_s"] += time.perf_counter() - t_mpc
        self.timings["mpc_setup_s"] += plan.setup_s
        self.timings["mpc_solve_s"] += plan.solve_s
        self.counters["mpc_calls"] += 1
        if plan.success:
            queue = list(plan.inputs[: settings.inputs_applied])
            self.last_plan, self.last_plan_used = plan, settings.inputs_applied
            full_holds = int(np.floor((self.t_end - self.t) / dt + 1e-9))
            if full_holds >= len(queue):
                self.check.start_call(self.x, plan.states, len(queue),
                                      self.mpc.hold_stage_offset, plan.hold_means)
            return queue
        self.counters["mpc_failures"] += 1
        self.failure_statuses[plan.status] = self.failure_statuses.get(plan.status, 0) + 1
        most = self.loop_settings.max_mpc_failures
        if most is not None and self.counters["mpc_failures"] > most:
            self.status, self.reason = "failed", f"more than {most} MPC fallbacks"
            return None
        queue = []
        for _ in range(settings.inputs_applied):
            if self.last_plan is not None and self.last_plan_used < N:
                queue.append(self.last_plan.inputs[self.last_plan_used])
                self.last_plan_used += 1
            else:
                queue.append(self.u.copy())
        return queue

    def apply(self, queue: list, progress) -> None:
        """Hold each input of ``queue`` for ``dt`` (the last hold ends at the cycle's end),
        recording states and objectives; stops on a failure."""
        dt = self.mpc_settings.dt_s
        for u_next in queue:
            if self.t >= self.t_end - 1e-9:
                break
            u_next = np.clip(u_next, self.model.input_lower, self.model.input_upper)
            t0, t1 = self.t, min(self.t + dt, self.t_end)
            result = self._integrate(t0, t1, u_next)
            if not result.success:
                self.status, self.reason = "failed", f"plant integration failed at " \
                                                     f"t={t0:.3f} s: {result.message}"
                break
            hold_t = self._record_hold(t0, t1, result)
            self.x, self.u, self.t = result.x, u_next, t1
            if t1 - hold_t[0] < dt - 1e-9:
                self.check.end_call(self.x, complete=False)
            self.times.append(self.t)
            self.states.append(self.x.copy())
            self.applied.append(self.u.copy())
            if progress is not None:
                progress(self.t, self.t_end)
            if self.reason:
                self.status = "failed"
                break

    def _integrate(self, t0: float, t1: float, u_next: np.ndarray):
        """One plant hold on ``[t0, t1]``, its counters and time recorded."""
        grid = _grid(t0, t1, self.objective_settings.sample_interval_s)
        t_pl = time.perf_counter()
        result = self.plant.hold(t0, t1, self.x, u_next, grid)
        self.timings["plant_s"] += time.perf_counter() - t_pl
        self.counters["plant_rhs"] += result.n_rhs
        self.counters["plant_jac"] += result.n_jac
        self.counters["plant_steps"] += 0 if result.step_times is None \
            else len(result.step_times)
        return result

    def _record_hold(self, t0: float, t1: float, result) -> np.ndarray:
        """The hold's dense states into the audit, the prediction check and the objectives
        (and a physical-range violation into ``reason``); returns the hold's times.

        ``objectives_s`` times all of it; ``audit_nodes_s`` the part before the objective
        terms (the nodes' states and flows, J_en's among them, the audit, the prediction
        check and the nodes' range check)."""
        t_obj = time.perf_counter()
        n_grid = 0 if result.sample_times is None else len(result.sample_times)
        idx = np.arange(self.sample_counter + 1, self.sample_counter + n_grid + 1)
        points = measure_hold(self.plant.model, t0, self.x, result,
                              idx % self.energy_every == 0, self.full_samples)
        hold_t = points.node_times
        self.audit.add_hold(hold_t, points.node_states, points.node_flows,
                            points.node_weights)
        self.check.add_hold(hold_t, points.node_states, points.node_weights)
        self.reason = _range_violation(self.spec, self.names, hold_t, points.node_states)
        self.timings["audit_nodes_s"] += time.perf_counter() - t_obj
        if n_grid:
            ts, xs = points.sample_times, points.sample_states
            self.acc.add_samples(xs[:, self.track] - self.cycle.speed(ts) * self.scale,
                                 xs[:, self.bound_idx])
            rows = points.energy_rows
            self.acc.add_power(hold_t[rows], points.node_flows[rows] @ self.energy_row)
            self.sample_counter += n_grid
            self.reason = self.reason or _range_violation(self.spec, self.names, ts, xs)
        self.timings["objectives_s"] += time.perf_counter() - t_obj
        return hold_t

    def result(self, wall0: float) -> ClosedLoopResult:
        """The run's record: objectives, validation figures, counters and timings."""
        model, spec, acc, mpc = self.model, self.spec, self.acc, self.mpc
        objective_settings = self.objective_settings
        metrics = objective_metrics(RunData(
            acc, model.design, spec.size_weights, np.array(self.times), np.array(self.states),
            np.array(self.applied).reshape(len(self.applied), model.n_inputs),
            model.state_names, model.input_names), objective_settings.weights,
            failed=self.status != "ok", objectives=objective_settings.objectives())
        metrics["mean_abs_speed_error_mph"] = acc.mean_abs_error / self.scale * MPS_TO_MPH
        metrics["max_violation"] = {(b.name or b.state): float(v)
                                    for b, v in zip(spec.bounds, acc.max_violation,
                                                    strict=True)}
        held = np.array(self.states)
        metrics["bounded_ranges"] = {(b.name or b.state): [float(held[:, i].min()),
                                                            float(held[:, i].max())]
                                     for b, i in zip(spec.bounds, self.bound_idx, strict=True)}
        metrics["simulated_s"] = float(self.t)
        metrics.update(self.counters)
        metrics["mpc_failure_statuses"] = self.failure_statuses
        metrics["mpc_retries"] = mpc.retries
        metrics["prediction_dynamic_states"] = int((~mpc.prediction_algebraic).sum())
        metrics["plant_dynamic_states"] = int(self.plant.model.dynamic_index.size)
        metrics["energy_audit"] = self.audit.result(self.x)
        metrics["prediction_check"] = self.check.result()
        metrics.update(self.timings)
        metrics["wall_s"] = time.perf_counter() - wall0
        times = np.array(self.times)
        return ClosedLoopResult(
            status=self.status, reason=self.reason, metrics=metrics,
            times_s=times, states=np.array(self.states),
            inputs=np.array(self.applied).reshape(len(self.applied), model.n_inputs),
            reference=self.cycle.speed(times) * self.scale,
            state_names=model.state_names, input_names=model.input_names,
            design=dict(model.design),
        )
