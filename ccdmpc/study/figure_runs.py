"""The re-simulations that Figs. 5-6 draw, run once and stored (``ccdmpc reruns``).

The four designs of the co-design comparison (:func:`ccdmpc.study.reader.best_designs`:
the initial design, the optimized plant, sequential and simultaneous) are run again with
their study's own settings, and what the figures plot of each run
(:class:`ccdmpc.study.figures.RunSeries`) is stored in the store's ``figure_runs`` table
with the run's metrics. ``ccdmpc tables`` draws the figures from those rows
(:mod:`ccdmpc.results.run_figures`) and never simulates. A design is re-simulated once per
evaluation key (a new best design of a study is a new key).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

from ccdmpc.closedloop.record import jsonable
from ccdmpc.objectives import MINIMIZED_TOTAL
from ccdmpc.study import versions
from ccdmpc.study.evaluate import composed_problem, evaluate_design
from ccdmpc.study.figures import run_series
from ccdmpc.study.reader import DESIGNS, StoreReader, best_designs, read_studies
from ccdmpc.study.reported import study_of
from ccdmpc.study.reruns import RerunPlan, checked_manifest
from ccdmpc.study.store import Store
from ccdmpc.study.study_manifest import StudyManifest

#: The most bounded states a figure shows when the problem names none.
DEFAULT_FIGURE_STATES = 3


@dataclass(frozen=True)
class FigureRun:
    """One design to re-simulate: its stored row, study, roles and the study's manifest."""

    of_key: str
    study: str
    roles: tuple[str, ...]
    row: dict
    manifest: StudyManifest
    stored: bool


class FigureRunPlan(RerunPlan):
    """The re-simulations of the store's reported designs (``runs``: :class:`FigureRun`,
    ``todo``: those not stored yet), and the roles skipped (why)."""


def plan_figure_runs(store_path, names: dict | None = None) -> FigureRunPlan:
    """The figure re-simulation of each of the four designs of ``store_path``
    (``names``: study role -> study name, as ``ccdmpc tables`` takes them)."""
    studies = read_studies(store_path, names)
    designs = best_designs(studies)
    code, model_versions = versions.evaluation_version(), {}
    with StoreReader(store_path) as reader:
        stored = reader.figure_runs(row["key"] for row in designs.values() if row is not None)
    plan, by_key = FigureRunPlan(store_path), {}
    for role in DESIGNS:
        row = designs.get(role)
        if row is None:
            plan.skipped[role] = "not in the store"
            continue
        study = studies[study_of(role)]
        manifest, why = checked_manifest(study.record, row, code, model_versions)
        if manifest is None or manifest.cycle_set is not None:
            plan.skipped[role] = why or ("its study runs several cycles (re-simulate it "
                                         "with `ccdmpc simulate`)")
            continue
        if row["key"] in by_key:
            by_key[row["key"]] = dataclasses.replace(
                by_key[row["key"]], roles=(*by_key[row["key"]].roles, role))
            continue
        done = row["key"] in stored and stored[row["key"]]["code_version"] == code
        by_key[row["key"]] = FigureRun(row["key"], study.name, (role,), row, manifest, done)
    plan.runs = list(by_key.values())
    return plan


def describe_figure_runs(plan: FigureRunPlan) -> list[str]:
    """Lines of text: each design's figure re-simulation (stored or to run), the skipped."""
    lines = [f"{len(plan.runs)} figure re-simulations of the reported designs, "
             f"{len(plan.runs) - len(plan.todo)} stored, {len(plan.todo)} to run"]
    lines += [f"  {'/'.join(r.roles)} (study {r.study!r}, evaluation {r.of_key[:12]}): "
              f"{'stored' if r.stored else 'to run'}" for r in plan.runs]
    lines += [f"  skipped {role}: {why}" for role, why in plan.skipped.items()]
    return lines


def run_figure_runs(plan: FigureRunPlan, log=print) -> int:
    """Re-simulate the designs of ``plan`` not stored yet, one after the other in this
    process, each stored as it finishes; returns the number run."""
    if not plan.todo:
        return 0
    store = Store.open(plan.store)
    try:
        for k, run in enumerate(plan.todo, start=1):
            manifest, row = run.manifest, run.row
            controller = dataclasses.replace(manifest.controller, **row["design"]["controller"])
            start = time.perf_counter()
            result = evaluate_design(manifest.problem, row["design"]["plant"], manifest.cycle,
                                     controller, manifest.plant, manifest.objectives,
                                     manifest.limits)
            composed = composed_problem(manifest.problem)
            states = (composed.problem.figure_states
                      or tuple(b.state for b in composed.spec.bounds)[:DEFAULT_FIGURE_STATES])
            ok = result.status == "ok" and result.times_s.size > 1
            store.add_figure_run(
                of_key=run.of_key, study=run.study, problem=manifest.problem,
                code_version=versions.evaluation_version(),
                status="ok" if ok else "failed", metrics=jsonable(result.metrics),
                series=run_series(result, composed.spec, states).to_json() if ok else None,
                wall_s=time.perf_counter() - start)
            log(f"[{k}/{len(plan.todo)}] figure run of {'/'.join(run.roles)}: "
                f"{'ok' if ok else 'failed'} ({time.perf_counter() - start:.1f} s)")
            stored, again = row["metrics"].get(MINIMIZED_TOTAL), result.metrics.get(MINIMIZED_TOTAL)
            if ok and stored != again:
                log(f"note: {'/'.join(run.roles)} re-simulated {MINIMIZED_TOTAL} = {again} "
                    f"differs from the stored {stored}")
    finally:
        store.close()
    return len(plan.todo)
