"""``ccdmpc simulate``: one closed-loop evaluation from a manifest, with its outputs."""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from ccdmpc.closedloop.loop import run_closed_loop
from ccdmpc.closedloop.record import ClosedLoopResult
from ccdmpc.objectives import metric_names
from ccdmpc.study.evaluate import composed_problem, problem_model
from ccdmpc.study.figures import plot_run
from ccdmpc.study.manifest import load_simulation_manifest

#: What the summary prints after the objectives and their totals (:func:`metric_names`).
RUN_SUMMARY_KEYS = ("mean_abs_speed_error_mph", "mpc_calls", "mpc_failures", "mpc_compiles",
                    "wall_s", "linearize_s", "mpc_wall_s", "plant_s")


def summary_table(result: ClosedLoopResult) -> str:
    """A plain-text summary of a run's metrics."""
    lines = [f"status: {result.status}" + (f" ({result.reason})" if result.reason else "")]
    for key in (*metric_names(), *RUN_SUMMARY_KEYS):
        value = result.metrics.get(key)
        if value is None:
            continue
        lines.append(f"  {key:<26} {value:.6g}" if isinstance(value, float)
                     else f"  {key:<26} {value}")
    for name, value in result.metrics.get("max_violation", {}).items():
        lines.append(f"  max_violation {name:<40} {value:.4g}")
    return "\n".join(lines)


def simulate_manifest(manifest_path, out: Path | None = None, cycle: str | None = None,
                      until_s: float | None = None, progress: bool = True) -> ClosedLoopResult:
    """Validate the manifest, run it, print a summary and write the outputs."""
    manifest = load_simulation_manifest(manifest_path, cycle_override=cycle,
                                        until_override=until_s)
    model, spec = problem_model(manifest.problem, manifest.design,
                              f"{manifest.path}: [design]")
    t_end = manifest.cycle.duration_s if manifest.limits.until_s is None else min(
        manifest.cycle.duration_s, manifest.limits.until_s)
    bar = tqdm(total=round(t_end, 3), unit="s", disable=not progress, desc="closed loop",
               bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]")

    def advance(t, total):
        bar.update(round(t, 3) - bar.n)

    result = run_closed_loop(model, spec, manifest.cycle, manifest.controller, manifest.plant,
                             manifest.objectives, manifest.limits, progress=advance)
    bar.close()
    print(summary_table(result))
    if out is not None:
        result.save(out)
        states = composed_problem(manifest.problem).problem.figure_states
        if result.times_s.size > 1:
            plot_run(result, spec, Path(out) / "trajectories.png", states=states,
                     title=f"{manifest.path.stem}: {manifest.cycle.name}")
        print(f"wrote {out}/metrics.json, trajectories.csv, inputs.csv, trajectories.png")
    return result
