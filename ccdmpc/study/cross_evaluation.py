"""``ccdmpc cross-evaluate``: the best design of each named study on each drive cycle alone.

A design found on one cycle, or on several at once (a study whose manifest has ``[run]
cycles``), is run on each cycle of :data:`CYCLES` by itself, with its study's settings
(controller, plant, objectives, ``until_s`` and the limits; the one cycle in place of the
study's cycle or cycles), once at the study's own plant tolerance and once at ``rtol =
atol`` = each of :data:`TOLERANCES`: designs x cycles x (1 + tolerances) closed loops, 4 x
3 x 5 = 60 for the four studies of :data:`STUDIES`.

Every run is keyed like any evaluation (:func:`ccdmpc.study.versions.evaluation_key` of the
model version, the evaluation version, the settings hash of the one-cycle manifest at that
tolerance, and the design) and stored in the store's ``cross_evaluations`` table under the
key of the design's stored evaluation (``of_key``) the moment it finishes; a stored run is
never run again, so a killed ``ccdmpc cross-evaluate`` continues where it stopped. A run
whose key the store already holds as a successful row - the study's own evaluation on its
own cycle, one of its reruns (:mod:`ccdmpc.study.reruns`), or the same run stored for
another study whose best design is the same - is copied from that row, not simulated
(``source`` names the table). A row of another evaluation version has another key: it is
never read as this code's.

Bad input is a one-line :class:`CrossEvaluationError`: a study that is not in the store,
is not finished or has no successful design, whose best design is of another evaluation
or model version, or whose manifest cannot be read or changed; two studies run with other
settings than each other (their designs would not be compared on equal terms); a cycle
named twice.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ccdmpc.closedloop.cycle import DriveCycle
from ccdmpc.study import versions
from ccdmpc.study.evaluate import composed_problem
from ccdmpc.study.executors import ExecutionError, make_executor
from ccdmpc.study.manifest_tables import check_vehicle_limits, resolve_cycle
from ccdmpc.study.reader import StoreReader
from ccdmpc.study.reported import RERUN_TOLERANCES
from ccdmpc.study.reruns import checked_manifest, rerun_manifest
from ccdmpc.study.store import Store
from ccdmpc.study.study_manifest import StudyManifest
from ccdmpc.study.worker import EvaluationTask

#: The studies whose best designs are cross-evaluated by default (their names in the store).
STUDIES = ("plant_only", "sequential", "simultaneous", "robust")
#: The cycles each design runs on by default (built-in names).
CYCLES = ("udds", "hwfet", "us06")
#: Plant tolerances (``rtol = atol``) of the reruns, besides the study's own.
TOLERANCES = RERUN_TOLERANCES
#: The settings of a study that differ only by its cycle or cycles.
CYCLE_SETTINGS = ("cycle", "cycles")


class CrossEvaluationError(ValueError):
    """A cross-evaluation cannot be run as asked (one line: what and which study)."""


@dataclass(frozen=True)
class CrossDesign:
    """The best design of one study: its stored evaluation ``row`` and the manifest the
    study ran with (checked to have the stored settings)."""

    study: str
    row: dict
    manifest: StudyManifest
    model_version: str


@dataclass(frozen=True)
class CrossRun:
    """One closed loop of a cross-evaluation: design ``of_key`` of ``study`` on ``cycle``
    with the plant at ``rtol``, ``atol`` (``study_tolerance``: the study's own plant
    settings). ``stored``: the store holds it; ``source``: the table of an ok row of the
    same key to copy ("" when it must be simulated)."""

    key: str
    of_key: str
    study: str
    cycle: str
    rtol: float
    atol: float
    study_tolerance: bool
    design: dict
    task: EvaluationTask
    model_version: str
    settings_hash: str
    stored: bool = False
    source: str = ""

    def row(self, source: str, code_version: str) -> dict:
        """The columns of its ``cross_evaluations`` row before the figures."""
        return {"key": self.key, "of_key": self.of_key, "study": self.study,
                "cycle": self.cycle, "rtol": self.rtol, "atol": self.atol,
                "study_tolerance": int(self.study_tolerance), "source": source,
                "problem": self.task.problem, "model_version": self.model_version,
                "code_version": code_version, "settings_hash": self.settings_hash,
                "design": self.design}


@dataclass
class CrossPlan:
    """What ``ccdmpc cross-evaluate`` would run: every run, and the stored ok rows of the
    same keys elsewhere (``copies``: key -> (table, row))."""

    store: Path
    designs: list[CrossDesign]
    cycles: tuple[str, ...]
    tolerances: tuple[float, ...]
    runs: list[CrossRun] = field(default_factory=list)
    copies: dict[str, tuple[str, dict]] = field(default_factory=dict)

    @property
    def todo(self) -> list[CrossRun]:
        """The runs not in the store yet (copied or simulated)."""
        return [r for r in self.runs if not r.stored]


def cycle_name(value: str) -> str:
    """The name of the cycle a manifest names by ``value`` (a CSV: its file stem)."""
    return Path(value).stem if value.endswith(".csv") or "/" in value else value


def _run_table(text: str) -> dict | None:
    try:
        return tomllib.loads(text).get("run", {})
    except tomllib.TOMLDecodeError:
        return None


def manifest_cycle_weights(text: str) -> dict[str, float]:
    """``{cycle name: w_c}`` of a study manifest's ``[run] cycles``, in its order (empty
    for a single-cycle manifest or one that cannot be read)."""
    run = _run_table(text)
    if run is None or not isinstance(run.get("cycles"), dict):
        return {}
    return {cycle_name(str(k)): float(v) for k, v in run["cycles"].items()}


def manifest_cycles(text: str) -> tuple[str, ...]:
    """The names of the cycle or cycles of a study manifest's text, in order (empty when
    it cannot be read)."""
    run = _run_table(text)
    if run is None:
        return ()
    if isinstance(run.get("cycles"), dict):
        return tuple(manifest_cycle_weights(text))
    return (cycle_name(str(run.get("cycle", "udds"))),)


def parse_cycles(values, base: Path | None = None) -> tuple[DriveCycle, ...]:
    """Drive cycles from built-in names or CSV paths (relative to ``base``, default the
    current folder); names must differ.

    Raises
    ------
    ManifestError
        A cycle cannot be read.
    CrossEvaluationError
        No cycle, or two of one name.
    """
    base = Path.cwd() if base is None else Path(base)
    cycles = tuple(resolve_cycle(str(v), base, f"--cycles {v}") for v in values)
    names = [c.name for c in cycles]
    if not cycles:
        raise CrossEvaluationError("--cycles: expected one or more cycles")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise CrossEvaluationError(f"--cycles: two cycles are named {twice[0]!r}")
    return cycles


def best_design(reader: StoreReader, name: str, code: str,
                model_versions: dict) -> CrossDesign:
    """The best design of study ``name`` and the manifest it may be run with.

    Raises
    ------
    CrossEvaluationError
        See the module docstring.
    """
    study = reader.stored_study(name)
    if not study.exists:
        known = ", ".join(reader.study_names()) or "none"
        raise CrossEvaluationError(f"{reader.path}: study {name!r} is not in the store "
                                   f"(its studies: {known})")
    if study.record["status"] != "finished":
        raise CrossEvaluationError(f"{reader.path}: study {name!r} is not finished, so it "
                                   "has no best design yet (`ccdmpc optimize "
                                   f"{study.record['manifest_path']} --resume`)")
    row = study.best()
    if row is None:
        raise CrossEvaluationError(f"{reader.path}: study {name!r} has no successful "
                                   "evaluation, so no best design")
    manifest, why = checked_manifest(study.record, row, code, model_versions)
    if manifest is None:
        raise CrossEvaluationError(f"study {name!r}: its best design cannot be run again: "
                                   f"{why}")
    return CrossDesign(name, row, manifest, model_versions[manifest.problem])


def _comparable(designs: list[CrossDesign]) -> None:
    """Raise :class:`CrossEvaluationError` unless every study ran with the first one's
    settings, its cycle or cycles aside."""
    def settings(d):
        return {k: v for k, v in d.manifest.settings().items() if k not in CYCLE_SETTINGS}

    first = settings(designs[0])
    for d in designs[1:]:
        other = settings(d)
        for key in first:
            if first[key] != other.get(key):
                raise CrossEvaluationError(
                    f"studies {designs[0].study!r} and {d.study!r} ran with other {key} "
                    f"settings ({versions.digest(first[key])[:12]} vs "
                    f"{versions.digest(other.get(key))[:12]}); their designs are not "
                    "compared on one cycle")


def _runs(design: CrossDesign, cycles, tolerances, code: str) -> list[CrossRun]:
    """The runs of one design: each cycle at the study's tolerance, then each of
    ``tolerances``."""
    m, row = design.manifest, design.row
    plant, controller = row["design"]["plant"], row["design"]["controller"]
    out = []
    for cycle in cycles:
        for tolerance in (None, *tolerances):
            again = m if tolerance is None else rerun_manifest(m, tolerance)
            again = dataclasses.replace(again, cycle=cycle, cycle_set=None)
            settings = again.settings_hash()
            key = versions.evaluation_key(design.model_version, code, settings, plant,
                                          controller)
            task = EvaluationTask(
                key=key, problem=again.problem, plant_design=dict(plant),
                controller=dataclasses.replace(again.controller, **controller),
                plant=again.plant, objectives=again.objectives, limits=again.limits,
                cycle=cycle)
            out.append(CrossRun(key, row["key"], design.study, cycle.name,
                                float(again.plant.rtol), float(again.plant.atol),
                                tolerance is None, row["design"], task,
                                design.model_version, settings))
    return out


def _copies(reader: StoreReader, keys: set[str], of_keys) -> dict[str, tuple[str, dict]]:
    """The stored ok rows of ``keys`` in the evaluation cache, the reruns of ``of_keys``
    and the cross-evaluation table, by key (the first table found wins)."""
    found: dict[str, tuple[str, dict]] = {}
    sources = (("evaluations", reader.evaluations(keys).values()),
               ("reruns", reader.reruns(of_keys)),
               ("cross_evaluations", reader.cross_evaluations()))
    for table, rows in sources:
        for row in rows:
            if row["key"] in keys and row["status"] == "ok" and row["key"] not in found:
                found[row["key"]] = (table, row)
    return found


def plan_cross_evaluation(store_path, studies=STUDIES, cycles=None,
                          tolerances=TOLERANCES) -> CrossPlan:
    """Every run of the best designs of ``studies`` on each of ``cycles`` (default: the
    built-in :data:`CYCLES`) at the study's plant tolerance and each of ``tolerances``; a
    design two studies share is planned once under its evaluation key.

    Raises
    ------
    CrossEvaluationError, ManifestError, StoreError
        Bad input (see the module docstring), a cycle the problem's vehicle cannot follow,
        a missing or foreign store.
    """
    store_path = Path(store_path)
    studies = tuple(studies)
    if not studies:
        raise CrossEvaluationError("--studies: expected one or more study names")
    if len(set(studies)) != len(studies):
        twice = next(s for s in studies if studies.count(s) > 1)
        raise CrossEvaluationError(f"--studies: study {twice!r} is named twice")
    cycles = parse_cycles(CYCLES if cycles is None else cycles)
    code, model_versions = versions.evaluation_version(), {}
    with StoreReader(store_path) as reader:
        designs = [best_design(reader, name, code, model_versions) for name in studies]
        _comparable(designs)
        problem = designs[0].manifest.problem
        check_vehicle_limits(composed_problem(problem).problem.vehicle_limits, problem,
                             cycles, "--cycles")
        plan = CrossPlan(store_path, designs, tuple(c.name for c in cycles),
                         tuple(float(t) for t in tolerances))
        runs: dict[tuple[str, str], CrossRun] = {}
        for design in designs:
            for run in _runs(design, cycles, plan.tolerances, code):
                runs.setdefault((run.of_key, run.key), run)
        of_keys = [d.row["key"] for d in designs]
        stored = {(r["of_key"], r["key"]) for r in reader.cross_evaluations(of_keys)}
        plan.copies = _copies(reader, {r.key for r in runs.values()}, of_keys)
    plan.runs = [dataclasses.replace(r, stored=ident in stored,
                                     source=plan.copies.get(r.key, ("",))[0])
                 for ident, r in runs.items()]
    return plan


def describe(plan: CrossPlan) -> list[str]:
    """Lines of text: the counts, then each design's runs per cycle (stored, to copy, to
    run)."""
    todo = plan.todo
    copied = sum(1 for r in todo if r.source)
    n = len(plan.designs), len(plan.cycles), 1 + len(plan.tolerances)
    lines = [f"{len(plan.runs)} closed loops ({n[0]} designs x {n[1]} cycles x {n[2]} plant "
             f"tolerances, a design two studies share counted once): "
             f"{len(plan.runs) - len(todo)} stored, {copied} to copy from the store's rows "
             f"of the same key, {len(todo) - copied} to run"]
    for design in plan.designs:
        row = design.row
        lines.append(f"  {design.study}: evaluation {row['key'][:12]} (generation "
                     f"{row.get('first_generation', '-')})")
        for cycle in plan.cycles:
            runs = [r for r in plan.runs if r.of_key == row["key"] and r.cycle == cycle]
            lines.append(f"    {cycle}, rtol = atol: " + ", ".join(
                f"{r.rtol:g} " + ("stored" if r.stored else
                                  f"from {r.source}" if r.source else "to run")
                for r in runs))
    return lines


def run_cross_evaluation(plan: CrossPlan, workers: int = 2, log=print) -> tuple[int, int]:
    """Store the runs of ``plan`` not stored yet: copy those with a source, simulate the
    others (each key once, each stored as it finishes); returns (copied, simulated).

    Raises
    ------
    ExecutionError
        The workers broke down, or one runs other code (what finished is stored).
    """
    todo = plan.todo
    if not todo:
        return 0, 0
    code = versions.evaluation_version()
    store = Store.open(plan.store)
    try:
        copied = 0
        for r in (r for r in todo if r.source):
            table, row = plan.copies[r.key]
            copied += store.add_cross_evaluation(r.row(table, code), row)
        simulated = _simulate(store, [r for r in todo if not r.source], workers, code, log)
    finally:
        store.close()
    log(f"copied {copied} runs from the store's rows of the same key, simulated {simulated} "
        "closed loops (the report: ccdmpc tables)")
    return copied, simulated


def _simulate(store: Store, runs: list[CrossRun], workers: int, code: str, log) -> int:
    """Simulate each key of ``runs`` once and store every run of it; returns the number of
    closed loops run."""
    by_key: dict[str, list[CrossRun]] = {}
    for r in runs:
        by_key.setdefault(r.key, []).append(r)
    if not by_key:
        return 0
    executor = make_executor("processes", workers)
    done = 0
    try:
        for payload in executor.run([rs[0].task for rs in by_key.values()]):
            if payload.get("code_version") != code:
                raise ExecutionError(f"worker {payload.get('worker')} runs evaluation "
                                     f"version {payload.get('code_version')}; results are "
                                     "never mixed")
            for r in by_key[payload["key"]]:
                store.add_cross_evaluation(r.row("simulated", code), payload)
            done += 1
            first = by_key[payload["key"]][0]
            log(f"[{done}/{len(by_key)}] {first.study} on {first.cycle} at rtol = atol "
                f"{first.rtol:g}: {payload['status']} ({payload['wall_s']:.1f} s)")
    finally:
        executor.close()
    return done
