"""``ccdmpc simulate``: one closed-loop evaluation from a manifest, with its outputs.

A manifest with a cycle set runs one closed loop per cycle; each cycle's outputs go to
``OUT/<cycle>/`` and the aggregate ``metrics.json`` (:mod:`ccdmpc.study.cycle_set`) to
``OUT``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from ccdmpc.closedloop.loop import run_closed_loop
from ccdmpc.closedloop.record import ClosedLoopResult
from ccdmpc.objectives import metric_names
from ccdmpc.study.cycle_set import CycleSetResult, run_cycle_set
from ccdmpc.study.evaluate import composed_problem, evaluate_design, problem_model
from ccdmpc.study.figures import plot_run
from ccdmpc.study.simulation_manifest import SimulationManifest, load_simulation_manifest

#: What the summary prints after the objectives and their totals (:func:`metric_names`).
RUN_SUMMARY_KEYS = ("mean_abs_speed_error_mph", "mpc_calls", "mpc_failures", "mpc_compiles",
                    "wall_s", "linearize_s", "mpc_wall_s", "plant_s")


def summary_table(result: ClosedLoopResult | CycleSetResult,
                  names: Sequence[str] | None = None) -> str:
    """A plain-text summary of a run's metrics (of a cycle set: the aggregate, then one
    line per cycle); ``names`` are its objective metrics (default: the paper's objectives
    and the totals, :func:`metric_names`)."""
    names = tuple(names) if names is not None else metric_names()
    lines = [f"status: {result.status}" + (f" ({result.reason})" if result.reason else "")]
    for key in (*names, *RUN_SUMMARY_KEYS):
        value = result.metrics.get(key)
        if value is None:
            continue
        lines.append(f"  {key:<26} {value:.6g}" if isinstance(value, float)
                     else f"  {key:<26} {value}")
    for name, value in result.metrics.get("max_violation", {}).items():
        lines.append(f"  max_violation {name:<40} {value:.4g}")
    weights = result.metrics.get("cycle_weights", {})
    for name, metrics in result.metrics.get("per_cycle", {}).items():
        figures = ", ".join(f"{k} {metrics[k]:.4g}" for k in (*names,
                                                               "mean_abs_speed_error_mph")
                            if isinstance(metrics.get(k), float))
        lines.append(f"  cycle {name} (weight {weights.get(name, float('nan')):g}): "
                     f"{metrics['status']}, {figures}")
    return "\n".join(lines)


def _progress_bar(t_end: float, show: bool, label: str):
    bar = tqdm(total=round(t_end, 3), unit="s", disable=not show, desc=label,
               bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]")

    def advance(t, total):
        bar.update(round(t, 3) - bar.n)

    return bar, advance


def _t_end(cycle, until_s: float | None) -> float:
    return cycle.duration_s if until_s is None else min(cycle.duration_s, until_s)


def simulate_manifest(manifest_path, out: Path | None = None, cycle: str | None = None,
                      until_s: float | None = None,
                      progress: bool = True) -> ClosedLoopResult | CycleSetResult:
    """Validate the manifest, run it, print a summary and write the outputs."""
    manifest = load_simulation_manifest(manifest_path, cycle_override=cycle,
                                        until_override=until_s)
    if manifest.cycle_set is not None:
        return _simulate_cycle_set(manifest, out, progress)
    model, spec = problem_model(manifest.problem, manifest.design,
                              f"{manifest.path}: [design]")
    bar, advance = _progress_bar(_t_end(manifest.cycle, manifest.limits.until_s), progress,
                                 "closed loop")
    result = run_closed_loop(model, spec, manifest.cycle, manifest.controller, manifest.plant,
                             manifest.objectives, manifest.limits, progress=advance)
    bar.close()
    print(summary_table(result, manifest.objectives.metric_names()))
    if out is not None:
        result.save(out)
        _figure(result, manifest, Path(out), manifest.cycle.name)
        print(f"wrote {out}/metrics.json, trajectories.csv, inputs.csv, trajectories.png")
    return result


def _figure(result: ClosedLoopResult, manifest: SimulationManifest, folder: Path,
            cycle_name: str) -> None:
    if result.times_s.size > 1:
        composed = composed_problem(manifest.problem)
        plot_run(result, composed.spec, folder / "trajectories.png",
                 states=composed.problem.figure_states,
                 title=f"{manifest.path.stem}: {cycle_name}")


def _simulate_cycle_set(manifest: SimulationManifest, out: Path | None,
                        progress: bool) -> CycleSetResult:
    """One closed loop per cycle of the set (each as :func:`evaluate_design` runs it in a
    study), the aggregate summary, and the outputs."""
    problem_model(manifest.problem, manifest.design, f"{manifest.path}: [design]")

    def run_one(cycle):
        bar, advance = _progress_bar(_t_end(cycle, manifest.limits.until_s), progress,
                                     cycle.name)
        try:
            return evaluate_design(manifest.problem, manifest.design, cycle,
                                   manifest.controller, manifest.plant, manifest.objectives,
                                   manifest.limits, progress=advance)
        finally:
            bar.close()

    result = run_cycle_set(manifest.cycle_set, run_one, manifest.objectives)
    print(summary_table(result, manifest.objectives.metric_names()))
    if out is not None:
        result.save(out)
        for name, run in result.runs.items():
            _figure(run, manifest, Path(out) / name, name)
        print(f"wrote {out}/metrics.json (the aggregate) and, for each of "
              f"{', '.join(result.runs)}: {out}/<cycle>/metrics.json, trajectories.csv, "
              "inputs.csv, trajectories.png")
    return result
