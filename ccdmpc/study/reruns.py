"""``ccdmpc reruns``: every reported design run again with the plant at other tolerances.

A stored figure is one draw of a closed loop whose numbers move with the plant
integrator's tolerance by more than their printed digits. To show each reported figure
with its spread, every design the tables report (:mod:`ccdmpc.study.reported`) is rerun
with its study's settings, the plant at ``rtol = atol`` = each of :data:`TOLERANCES`; the
tables print each figure with its [min, max] over the stored run and these reruns.

Each rerun is keyed like any evaluation (model version, evaluation version, the study's
settings with the plant tolerance replaced, the design), stored in the store's ``reruns``
table the moment it finishes (:meth:`ccdmpc.study.store.Store.add_rerun`), and never run
again: a killed ``ccdmpc reruns`` continues where it stopped. A design is rerun only
when its stored evaluation is of the running code's evaluation and model versions (a
spread of another version's figures would mix two codes) and its study's manifest still
has the settings it ran with (:func:`ccdmpc.study.resimulate.manifest_as_run`, as for
every re-simulation of a stored design); other designs are skipped with the reason. The
closed loops are the study's own evaluation tasks (:mod:`ccdmpc.study.worker`) on the
study executors (:mod:`ccdmpc.study.executors`), which survive dying workers.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from ccdmpc.study import versions
from ccdmpc.study.executors import ExecutionError, make_executor
from ccdmpc.study.reader import StoreReader, read_studies
from ccdmpc.study.reported import REPORTED, RERUN_TOLERANCES, reported_designs, study_of
from ccdmpc.study.resimulate import ResimulationError, manifest_as_run
from ccdmpc.study.store import Store
from ccdmpc.study.study_manifest import StudyManifest
from ccdmpc.study.worker import EvaluationTask

#: Plant tolerances of the reruns (``rtol = atol``); the stored run is at the study's own.
TOLERANCES = RERUN_TOLERANCES


@dataclass(frozen=True)
class PlannedRerun:
    """One rerun: a reported design (``of_key``) of ``study`` at one plant tolerance.

    ``roles`` are the reported roles showing the design (one design may be two, e.g. the
    initial design and the optimized plant); ``stored`` whether the rerun is in the store.
    """

    key: str
    of_key: str
    study: str
    roles: tuple[str, ...]
    tolerance: float
    stored: bool
    design: dict
    task: EvaluationTask
    model_version: str
    settings_hash: str


@dataclass
class RerunPlan:
    """What ``ccdmpc reruns`` would run: the reruns, and the designs it skips and why."""

    store: object
    runs: list[PlannedRerun] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)

    @property
    def todo(self) -> list[PlannedRerun]:
        """The reruns not in the store yet."""
        return [r for r in self.runs if not r.stored]


def rerun_manifest(manifest: StudyManifest, tolerance: float) -> StudyManifest:
    """``manifest`` with the plant integrator at ``rtol = atol = tolerance``."""
    plant = dataclasses.replace(manifest.plant, rtol=float(tolerance), atol=float(tolerance))
    return dataclasses.replace(manifest, plant=plant)


def checked_manifest(record: dict, row: dict, code: str, model_versions: dict
                     ) -> tuple[StudyManifest | None, str]:
    """The manifest of the study of ``record`` if its stored design ``row`` may be run again
    with it (by this code: evaluation version ``code``; ``model_versions`` caches the model
    version of each problem), else (None, why not)."""
    if row["code_version"] != code:
        return None, (f"evaluated by evaluation version {row['code_version']}, this code is "
                      f"{code} (rerun the study first)")
    try:
        manifest = manifest_as_run(record["name"], record["manifest_path"],
                                   row["settings_hash"])
    except ResimulationError as exc:
        return None, str(exc)
    if manifest.problem not in model_versions:
        model_versions[manifest.problem] = versions.model_version(manifest.problem)
    if row["model_version"] != model_versions[manifest.problem]:
        return None, "evaluated with another model version (rerun the study first)"
    return manifest, ""


def plan_reruns(store_path, names: dict | None = None,
                tolerances=TOLERANCES) -> RerunPlan:
    """The reruns of every reported design of the store at each of ``tolerances``.

    ``names`` maps a study role to another study name (as ``ccdmpc tables`` takes them).
    A design reported in two roles is planned once.
    """
    studies = read_studies(store_path, names)
    designs = reported_designs(studies)
    code, model_versions = versions.evaluation_version(), {}
    with StoreReader(store_path) as reader:
        stored = {r["key"] for r in reader.reruns(row["key"] for row in designs.values()
                                                  if row is not None)}
    plan, by_key = RerunPlan(store_path), {}
    for role in REPORTED:
        row = designs[role]
        if row is None:
            plan.skipped[role] = "not in the store"
            continue
        study = studies[study_of(role)]
        manifest, why = checked_manifest(study.record, row, code, model_versions)
        if manifest is None:
            plan.skipped[role] = why
            continue
        for tolerance in tolerances:
            again = rerun_manifest(manifest, tolerance)
            settings = again.settings_hash()
            design = row["design"]
            key = versions.evaluation_key(model_versions[manifest.problem], code, settings,
                                          design["plant"], design["controller"])
            if key in by_key:
                by_key[key] = dataclasses.replace(by_key[key],
                                                  roles=(*by_key[key].roles, role))
                continue
            controller = dataclasses.replace(again.controller, **design["controller"])
            task = EvaluationTask(key=key, problem=again.problem,
                                  plant_design=dict(design["plant"]), controller=controller,
                                  plant=again.plant, objectives=again.objectives,
                                  limits=again.limits, cycle=again.cycle,
                                  cycle_set=again.cycle_set)
            by_key[key] = PlannedRerun(key, row["key"], study.name, (role,), float(tolerance),
                                       key in stored, design, task,
                                       model_versions[manifest.problem], settings)
    plan.runs = list(by_key.values())
    return plan


def describe(plan: RerunPlan) -> list[str]:
    """Lines of text: each design's reruns (stored or to run), then each skipped design."""
    lines = [f"{len(plan.runs)} reruns of the reported designs, {len(plan.runs) - len(plan.todo)}"
             f" stored, {len(plan.todo)} to run"]
    designs: dict[str, list[PlannedRerun]] = {}
    for r in plan.runs:
        designs.setdefault(r.of_key, []).append(r)
    for runs in designs.values():
        first = runs[0]
        lines.append(f"  {'/'.join(first.roles)} (study {first.study!r}, evaluation "
                     f"{first.of_key[:12]}), rtol = atol: " + ", ".join(
                         f"{r.tolerance:g} {'stored' if r.stored else 'to run'}"
                         for r in runs))
    lines += [f"  skipped {role}: {why}" for role, why in plan.skipped.items()]
    return lines


def run_reruns(plan: RerunPlan, workers: int = 2, log=print) -> int:
    """Run the reruns of ``plan`` not stored yet, each stored as it finishes; returns the
    number run.

    Raises
    ------
    ExecutionError
        The workers broke down, or one runs other code (what finished is stored).
    """
    todo = {r.key: r for r in plan.todo}
    if not todo:
        return 0
    store = Store.open(plan.store)
    executor = make_executor("processes", workers)
    done = 0
    try:
        for payload in executor.run([r.task for r in todo.values()]):
            r = todo[payload["key"]]
            if payload.get("code_version") != versions.evaluation_version():
                raise ExecutionError(f"worker {payload.get('worker')} runs evaluation "
                                     f"version {payload.get('code_version')}; results are "
                                     "never mixed")
            store.add_rerun(key=r.key, of_key=r.of_key, study=r.study, rtol=r.tolerance,
                            atol=r.tolerance, problem=r.task.problem,
                            model_version=r.model_version,
                            code_version=versions.evaluation_version(),
                            settings_hash=r.settings_hash, design=r.design,
                            payload=payload)
            done += 1
            log(f"[{done}/{len(todo)}] {'/'.join(r.roles)} at {r.tolerance:g}: "
                f"{payload['status']} ({payload['wall_s']:.1f} s)")
    finally:
        executor.close()
        store.close()
    return done
