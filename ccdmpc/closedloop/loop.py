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
from ccdmpc.closedloop.prediction_check import PredictionCheck
from ccdmpc.closedloop.record import ClosedLoopResult
from ccdmpc.linearization.linearize import linearize
from ccdmpc.model.energy import EnergyAccounting
from ccdmpc.model.graph_model import AlgebraicSolveError, GraphModel
from ccdmpc.model.plant import Plant, PlantSettings
from ccdmpc.mpc.controllers import make_mpc
from ccdmpc.mpc.reduction import choose_model_reduction, choose_time_scale_reduction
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


def _dense_hold(plant: Plant, t0: float, x0: np.ndarray, u: np.ndarray, result):
    """Full states and edge flows at a hold's start (with its input), at its samples and at
    its accepted integrator steps (which resolve the fast transients), in time order.

    Returns the times, states, flows and the mask of the rows that are samples.
    """
    plant_model = plant.model
    dyn = [np.asarray(x0)[plant_model.dynamic_index][None, :]]
    times = [np.array([t0])]
    for t, x in ((result.sample_times, result.samples), (result.step_times, result.step_states)):
        if t is not None and len(t):
            times.append(np.asarray(t, float))
            dyn.append(np.asarray(x, float))
    t_all, first = np.unique(np.concatenate(times), return_index=True)
    x_all = np.concatenate(dyn)[first]
    is_sample = np.isin(t_all, result.sample_times) if result.sample_times is not None \
        else np.zeros(t_all.size, bool)
    functions = plant.last_functions
    if functions is not None and np.array_equal(functions.u, u):
        states, flows = functions.states_and_flows(x_all, t_all)
        return t_all, states, flows, is_sample
    pairs = [plant_model.full_state_and_flows(xd, u, plant_model.sink_values(s))
             for xd, s in zip(x_all, t_all, strict=True)]
    return t_all, np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]), is_sample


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
    mpc_settings = mpc_settings or MPCSettings()
    objective_settings = objective_settings or ObjectiveSettings()
    loop_settings = loop_settings or ClosedLoopSettings()
    spec.validate(model)
    names = list(model.state_names)
    dt, N = mpc_settings.dt_s, mpc_settings.horizon
    t_end = cycle.duration_s if loop_settings.until_s is None else min(cycle.duration_s,
                                                                       loop_settings.until_s)
    scale = spec.tracked.reference_per_cycle_unit
    track = names.index(spec.tracked.state)
    bound_idx = np.array([names.index(b.state) for b in spec.bounds], dtype=int)
    energy_idx = np.array([model.edge_names.index(e) for e in spec.energy_edges], dtype=int)

    u = model.input_nominal.copy()
    for name, value in spec.initial_inputs.items():
        u[model.input_names.index(name)] = value
    acc = ObjectiveAccumulator(spec.tracked.objective_weight,
                               [b.lower for b in spec.bounds], [b.upper for b in spec.bounds],
                               [b.weight for b in spec.bounds])
    timings = {"linearize_s": 0.0, "mpc_setup_s": 0.0, "mpc_solve_s": 0.0, "mpc_wall_s": 0.0,
               "plant_s": 0.0, "objectives_s": 0.0, "reduction_s": 0.0}
    counters = {"mpc_calls": 0, "mpc_failures": 0, "mpc_compiles": 0, "plant_rhs": 0,
                "plant_jac": 0, "plant_steps": 0}
    times, states, applied = [0.0], [], []
    failure_statuses: dict[str, int] = {}
    status, reason = "ok", ""

    def power_of(x_full, u_now, t_now):
        if energy_idx.size == 0:
            return 0.0
        flows = model.edge_flows(x_full, u_now, model.sink_values(t_now))
        return float(flows[energy_idx].sum())

    try:
        x = model.consistent(model.initial_state, u, model.sink_values(0.0))
        t_red = time.perf_counter()
        plant = Plant.at_operating_point(model, plant_settings, x, u, model.sink_values(0.0))
        plant_model = plant.model
        x = plant_model.consistent(x, u, model.sink_values(0.0))
        timings["plant_reduction_s"] = time.perf_counter() - t_red
        dyn_pos = {int(i): k for k, i in enumerate(plant_model.dynamic_index)}
        t_lin = time.perf_counter()
        lin = linearize(model, x, u, model.sink_values(0.0))
        timings["linearize_s"] += time.perf_counter() - t_lin
        t_red = time.perf_counter()
        keep = tuple(int(i) for i in np.concatenate(
            [[track], bound_idx, [names.index(s) for s in spec.prediction_dynamic]])
            if int(i) in dyn_pos)
        if mpc_settings.reduction_method == "eigen":
            pred_alg = choose_model_reduction(lin, dt, model.algebraic, keep_dynamic=keep)
        elif mpc_settings.reduction_method == "time_scale":
            ties = tuple(names.index(t.state) for t in spec.ties)
            pred_alg = choose_time_scale_reduction(lin, mpc_settings.fastest_mode_s,
                                                   model.algebraic, keep + ties)
        else:
            pred_alg = model.algebraic.copy()
        timings["reduction_s"] += time.perf_counter() - t_red
        mpc = make_mpc(model, spec, mpc_settings, pred_alg)
        counters["mpc_compiles"] += mpc.compile_count
    except (AlgebraicSolveError, RuntimeError, np.linalg.LinAlgError) as exc:
        return ClosedLoopResult.failure(f"setup: {exc}", time.perf_counter() - wall0)

    accounting = spec.energy or EnergyAccounting()
    audit = EnergyAudit(plant_model, accounting, x)
    check = PredictionCheck(
        None if accounting.charge_state is None else names.index(accounting.charge_state),
        None if accounting.battery_current_state is None
        else names.index(accounting.battery_current_state))
    energy_row = np.zeros(model.n_edges)
    energy_row[energy_idx] = 1.0
    states.append(x.copy())
    acc.add_power([0.0], [power_of(x, u, 0.0)])
    t = 0.0
    last_plan, last_plan_used = None, 0
    energy_every = max(1, int(round(objective_settings.energy_sample_interval_s
                                    / objective_settings.sample_interval_s)))
    sample_counter = 0
    while t < t_end - 1e-9 and status == "ok":
        stage_times = t + dt * np.arange(N + 1)
        t_lin = time.perf_counter()
        xs_now = model.sink_values(t)
        lin = linearize(model, x, u, xs_now)
        timings["linearize_s"] += time.perf_counter() - t_lin
        sinks = np.array([model.sink_values(s) for s in stage_times[:N]])
        t_mpc = time.perf_counter()
        plan = mpc.solve(lin, x, u, cycle.speed(stage_times) * scale, sinks,
                         mpc_settings.tracking_weight)
        timings["mpc_wall_s"] += time.perf_counter() - t_mpc
        timings["mpc_setup_s"] += plan.setup_s
        timings["mpc_solve_s"] += plan.solve_s
        counters["mpc_calls"] += 1
        if plan.success:
            queue = list(plan.inputs[: mpc_settings.inputs_applied])
            last_plan, last_plan_used = plan, mpc_settings.inputs_applied
            full_holds = int(np.floor((t_end - t) / dt + 1e-9))
            if full_holds >= len(queue):
                check.start_call(x, plan.states, len(queue), mpc.hold_stage_offset,
                                 plan.hold_means)
        else:
            counters["mpc_failures"] += 1
            failure_statuses[plan.status] = failure_statuses.get(plan.status, 0) + 1
            if (loop_settings.max_mpc_failures is not None
                    and counters["mpc_failures"] > loop_settings.max_mpc_failures):
                status, reason = "failed", f"more than {loop_settings.max_mpc_failures} MPC " \
                                           "fallbacks"
                break
            queue = []
            for _ in range(mpc_settings.inputs_applied):
                if last_plan is not None and last_plan_used < N:
                    queue.append(last_plan.inputs[last_plan_used])
                    last_plan_used += 1
                else:
                    queue.append(u.copy())
        for u_next in queue:
            if t >= t_end - 1e-9:
                break
            u_next = np.clip(u_next, model.input_lower, model.input_upper)
            t1 = min(t + dt, t_end)
            grid = _grid(t, t1, objective_settings.sample_interval_s)
            t_pl = time.perf_counter()
            result = plant.hold(t, t1, x, u_next, grid)
            timings["plant_s"] += time.perf_counter() - t_pl
            counters["plant_rhs"] += result.n_rhs
            counters["plant_jac"] += result.n_jac
            counters["plant_steps"] += 0 if result.step_times is None else len(result.step_times)
            if not result.success:
                status, reason = "failed", f"plant integration failed at t={t:.3f} s: " \
                                           f"{result.message}"
                break
            t_obj = time.perf_counter()
            hold_t, hold_x, hold_flows, on_grid = _dense_hold(plant, t, x, u_next, result)
            audit.add_hold(hold_t, hold_x, hold_flows)
            check.add_hold(hold_t, hold_x)
            if np.any(on_grid):
                ts = hold_t[on_grid]
                tracked, bounded = hold_x[on_grid, track], hold_x[on_grid][:, bound_idx]
                acc.add_samples(tracked - cycle.speed(ts) * scale, bounded)
                idx = np.arange(sample_counter + 1, sample_counter + ts.size + 1)
                pick = np.flatnonzero(idx % energy_every == 0)
                acc.add_power(ts[pick], hold_flows[on_grid][pick] @ energy_row)
                sample_counter += ts.size
                reason = _range_violation(spec, names, hold_t, hold_x)
            timings["objectives_s"] += time.perf_counter() - t_obj
            x, u, t = result.x, u_next, t1
            if t1 - hold_t[0] < dt - 1e-9:
                check.end_call(x, complete=False)
            times.append(t)
            states.append(x.copy())
            applied.append(u.copy())
            if progress is not None:
                progress(t, t_end)
            if reason:
                status = "failed"
                break
        check.end_call(x, complete=status == "ok")
        if (loop_settings.wall_time_limit_s is not None
                and time.perf_counter() - wall0 > loop_settings.wall_time_limit_s):
            status, reason = "failed", f"wall-time limit {loop_settings.wall_time_limit_s} s"

    metrics = objective_metrics(RunData(
        acc, model.design, spec.size_weights, np.array(times), np.array(states),
        np.array(applied).reshape(len(applied), model.n_inputs), model.state_names,
        model.input_names), objective_settings.weights, failed=status != "ok")
    metrics["mean_abs_speed_error_mph"] = acc.mean_abs_error / scale * MPS_TO_MPH
    metrics["max_violation"] = {(b.name or b.state): float(v)
                                for b, v in zip(spec.bounds, acc.max_violation, strict=True)}
    held = np.array(states)
    metrics["bounded_ranges"] = {(b.name or b.state): [float(held[:, i].min()),
                                                        float(held[:, i].max())]
                                 for b, i in zip(spec.bounds, bound_idx, strict=True)}
    metrics["simulated_s"] = float(t)
    metrics.update(counters)
    metrics["mpc_failure_statuses"] = failure_statuses
    metrics["mpc_retries"] = mpc.retries
    metrics["prediction_dynamic_states"] = int((~mpc.prediction_algebraic).sum())
    metrics["plant_dynamic_states"] = int(plant_model.dynamic_index.size)
    metrics["energy_audit"] = audit.result(x)
    metrics["prediction_check"] = check.result()
    metrics.update(timings)
    metrics["wall_s"] = time.perf_counter() - wall0
    return ClosedLoopResult(
        status=status, reason=reason, metrics=metrics,
        times_s=np.array(times), states=np.array(states),
        inputs=np.array(applied).reshape(len(applied), model.n_inputs),
        reference=cycle.speed(np.array(times)) * scale,
        state_names=model.state_names, input_names=model.input_names,
        design=dict(model.design),
    )
