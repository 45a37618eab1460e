"""The runs of a cross-cycle validation: a problem's base design on each cycle at the
plant's tolerance and at each rerun tolerance, and a comparison problem's base design on
the same cycles.

:func:`plan_runs` turns a manifest (:mod:`ccdmpc.study.cycle_validation_manifest`) into
:class:`Run` s, each with the settings of its base manifest, the cycle and the plant
tolerance; :func:`run_all` runs those whose record ``<out>/runs/<key>.json`` is missing
or of another identity (evaluation version, model version, settings) on a spawn pool,
each record written the moment its run ends (:mod:`ccdmpc.study.run_records`), so a
killed job continues where it stopped. :mod:`ccdmpc.results.cycle_validation_report`
reads the records; it never simulates.

A record (:func:`evaluate_run`) holds ``key``, ``role`` (``"subject"`` or
``"comparison"``), ``problem``, ``cycle``, ``tolerance`` (None: the base manifest's plant),
the identity, and ``figures``: the robustness report's figures (:data:`KEPT` and the
``audit.`` / ``check.`` ones), :data:`KEPT_MORE`, ``audit.`` :data:`KEPT_AUDIT_MORE`, one
``max_violation.<bound>`` per bound and ``process_wall_s``; ``max_violation`` and
``bounded_ranges`` (``{bound: [min, max]}`` over the hold boundaries) as the metrics hold
them.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

from ccdmpc.closedloop.cycle import DriveCycle
from ccdmpc.closedloop.loop import ClosedLoopSettings
from ccdmpc.closedloop.record import jsonable
from ccdmpc.integrate.plant import PlantSettings
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.objectives.settings import ObjectiveSettings
from ccdmpc.study.cycle_validation_manifest import CycleValidationManifest
from ccdmpc.study.manifest_tables import resolve_cycle
from ccdmpc.study.robustness import KEPT, KEPT_AUDIT, KEPT_CHECK
from ccdmpc.study.run_records import (
    is_current,
    read_record,
    record_path,
    run_in_pool,
    write_record,
)
from ccdmpc.study.simulation_manifest import load_simulation_manifest
from ccdmpc.study.versions import EVALUATION_VERSION, canonical, cycle_digest, model_version

#: Figures kept besides the robustness report's :data:`KEPT`.
KEPT_MORE = ("simulated_s", "mpc_compiles")
#: Energy-audit figures kept besides the robustness report's :data:`KEPT_AUDIT`.
KEPT_AUDIT_MORE = ("supplied_MJ", "stored_MJ", "stored_charge_state_MJ", "dissipated_MJ",
                   "balance_residual_MJ")
#: The two roles of a run.
SUBJECT, COMPARISON = "subject", "comparison"


@dataclass(frozen=True)
class Run:
    """One closed loop of the validation."""

    key: str
    role: str
    problem: str
    cycle: DriveCycle
    tolerance: float | None
    design: dict[str, float]
    controller: MPCSettings
    plant: PlantSettings
    objectives: ObjectiveSettings
    limits: ClosedLoopSettings
    identity: dict


def run_key(role: str, cycle: str, tolerance: float | None) -> str:
    """``<role>__<cycle>__default`` or ``<role>__<cycle>__tol<tolerance>``."""
    return f"{role}__{cycle}__{'default' if tolerance is None else f'tol{tolerance:g}'}"


def _identity(problem: str, cycle: DriveCycle, design, controller, plant, objectives,
              limits) -> dict:
    settings = canonical({"problem": problem, "cycle": cycle_digest(cycle), "design": design,
                          "controller": controller, "plant": plant, "objectives": objectives,
                          "limits": limits})
    return {"evaluation_version": EVALUATION_VERSION, "model_version": model_version(problem),
            "settings": settings}


def _runs_of(role: str, base: Path, cycles: list[DriveCycle],
             tolerances: tuple[float | None, ...], until_s: float | None) -> list[Run]:
    from ccdmpc.study.evaluate import problem_model

    manifest = load_simulation_manifest(base)
    problem_model(manifest.problem, manifest.design, f"{base}: [design]")
    limits = manifest.limits if until_s is None else dataclasses.replace(
        manifest.limits, until_s=until_s)
    runs = []
    for cycle in cycles:
        for tol in tolerances:
            plant = manifest.plant if tol is None else dataclasses.replace(
                manifest.plant, rtol=tol, atol=tol)
            identity = _identity(manifest.problem, cycle, manifest.design,
                                 manifest.controller, plant, manifest.objectives, limits)
            runs.append(Run(run_key(role, cycle.name, tol), role, manifest.problem, cycle,
                            tol, dict(manifest.design), manifest.controller, plant,
                            manifest.objectives, limits, identity))
    return runs


def plan_runs(manifest: CycleValidationManifest, until_s: float | None = None) -> list[Run]:
    """Every run: the base design on each cycle at the base manifest's plant tolerance and
    at each rerun tolerance, then the comparison's base design on each cycle at its
    manifest's tolerance. ``until_s`` cuts every closed loop (a quick look)."""
    cycles = [resolve_cycle(c, manifest.path.parent, f"{manifest.path}: cycles")
              for c in manifest.cycles]
    runs = _runs_of(SUBJECT, manifest.base, cycles, (None, *manifest.tolerances), until_s)
    if manifest.comparison_base is not None:
        runs += _runs_of(COMPARISON, manifest.comparison_base, cycles, (None,), until_s)
    return runs


def evaluate_run(run: Run) -> dict:
    """Run one closed loop; its record (see the module docstring)."""
    from ccdmpc.study.evaluate import evaluate_design

    t0 = time.perf_counter()
    result = evaluate_design(run.problem, run.design, run.cycle, run.controller, run.plant,
                             run.objectives, run.limits)
    metrics = result.metrics
    audit, check = metrics.get("energy_audit", {}), metrics.get("prediction_check", {})
    figures = {k: metrics.get(k) for k in (*KEPT, *KEPT_MORE)}
    figures["status"], figures["reason"] = result.status, result.reason
    figures.update({f"audit.{k}": audit.get(k) for k in (*KEPT_AUDIT, *KEPT_AUDIT_MORE)})
    figures.update({f"check.{k}": check.get(k) for k in KEPT_CHECK})
    violations = metrics.get("max_violation", {})
    figures.update({f"max_violation.{k}": v for k, v in violations.items()})
    figures["process_wall_s"] = time.perf_counter() - t0
    return jsonable({"key": run.key, "role": run.role, "problem": run.problem,
                     "cycle": run.cycle.name, "tolerance": run.tolerance, **run.identity,
                     "figures": figures, "max_violation": violations,
                     "bounded_ranges": metrics.get("bounded_ranges", {})})


def run_and_keep(run: Run, folder: str) -> str:
    """Run ``run`` and write its record into ``folder`` (atomically); returns its key."""
    write_record(folder, run.key, evaluate_run(run))
    return run.key


def missing(runs: list[Run], folder: Path) -> list[Run]:
    """The runs whose record in ``folder`` is absent or of another identity."""
    return [r for r in runs if not is_current(read_record(folder, r.key), r.identity)]


def run_all(manifest: CycleValidationManifest, out: Path, workers: int | None = None,
            until_s: float | None = None, echo: Callable[[str], None] = print,
            executor: Callable[[int], Executor] | None = None) -> dict[str, dict]:
    """Run every planned run that ``out/runs`` does not hold yet; ``{key: record}`` of
    every planned run, in plan order. ``executor``: see :func:`run_in_pool`."""
    folder = Path(out) / "runs"
    folder.mkdir(parents=True, exist_ok=True)
    runs = plan_runs(manifest, until_s)
    todo = missing(runs, folder)
    echo(f"{len(runs)} runs, {len(runs) - len(todo)} already done, {len(todo)} to run")
    # the longest cycles and the tightest tolerances first, so the pool ends together
    todo.sort(key=lambda r: (-r.cycle.duration_s, r.tolerance or 1.0))
    run_in_pool(run_and_keep, [(r, str(folder)) for r in todo],
                workers or manifest.workers, echo, executor)
    return {r.key: read_record(folder, r.key) for r in runs
            if record_path(folder, r.key).exists()}
