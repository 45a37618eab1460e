"""``ccdmpc optimize``: run a co-design study from a manifest, with a store, cache and resume.

How a run goes
--------------
1. The manifest is validated completely (problem, variables, bounds, choices, settings,
   the referenced study of ``from_study``) before the store is created or written.
2. The study is registered (or, with ``--resume``, checked against the stored one: model
   version, evaluation version, manifest settings and study definition must all agree).
3. pymoo's GA / NSGA-II runs ask-and-tell from generation 1. Each population is one batch:
   every design is keyed (model version, evaluation version, settings hash, design values);
   designs already in the store are read, the others run on the executor, and each result
   is committed the moment it arrives. The batch goes back to pymoo in population order.

The algorithm is deterministic given its seed and the evaluation results, so a resumed run
(after ``kill -9`` at any moment) replays the same generations, is served every finished
evaluation from the store, simulates only what was missing, and ends exactly where an
uninterrupted run ends. The number of workers and the backend cannot change the result.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ccdmpc.design.problem import CoDesignProblem, Outcome, build_algorithm
from ccdmpc.design.space import DesignPoint, DesignSpace
from ccdmpc.objectives import minimized_objective
from ccdmpc.study import versions
from ccdmpc.study.best_design import best_design, best_of
from ccdmpc.study.executors import ExecutionError, make_executor
from ccdmpc.study.manifest import ManifestError
from ccdmpc.study.store import Store, StoreError
from ccdmpc.study.study_manifest import StudyManifest, load_study_manifest
from ccdmpc.study.worker import EvaluationTask


@dataclass
class StudySummary:
    """What a finished run reports."""

    name: str
    store: Path
    best_key: str | None
    best_design: dict | None
    best_metrics: dict | None
    optimum_keys: list[str]
    n_evaluations: int
    n_simulated: int
    n_from_store: int
    n_failed: int
    elapsed_s: float


def resolve_from_study(manifest: StudyManifest, store_path: Path, model_version: str) -> dict:
    """Values of ``from_study`` variables: the best design of the named study (read-only)."""
    ref = manifest.variables.from_study
    where = f"{manifest.path}: [variables] from_study"
    if not store_path.is_file():
        raise ManifestError(f"{where}: study {ref.study!r} not found: store {store_path} does "
                            "not exist (run that study first)")
    store = Store.open_readonly(store_path)
    try:
        other = store.study(ref.study)
        if other is None:
            raise ManifestError(f"{where}: study {ref.study!r} not found in {store_path}; "
                                f"stored studies: {store.study_names()}")
        if other["status"] != "finished":
            raise ManifestError(f"{where}: study {ref.study!r} is not finished (resume it "
                                "first)")
        if other["problem"] != manifest.problem:
            raise ManifestError(f"{where}: study {ref.study!r} is of problem "
                                f"{other['problem']!r}, not {manifest.problem!r}")
        if other["model_version"] != model_version:
            raise ManifestError(f"{where}: study {ref.study!r} was run with another model "
                                "version; results are never mixed: rerun it")
        if len(other["objectives"]) != 1:
            raise ManifestError(f"{where}: study {ref.study!r} has several objectives "
                                f"({other['objectives']}); it has no single best design")
        best = best_design(store.members(ref.study), other["objectives"])
    finally:
        store.close()
    if best is None:
        raise ManifestError(f"{where}: study {ref.study!r} has no successful evaluation")
    values = {**best["design"]["plant"], **best["design"]["controller"]}
    return {name: float(values[name]) for name in ref.variables}


def format_duration(seconds: float | None) -> str:
    """``H:MM:SS`` (``?`` for an unknown time)."""
    if seconds is None or not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


@dataclass
class PopulationEvaluator:
    """Evaluate a population: store first, executor for the rest, results in order."""

    store: Store
    executor: object
    manifest: StudyManifest
    model_version: str
    code_version: str
    settings_hash: str
    session: int
    progress: bool = True
    generation: int = 0
    n_simulated: int = 0
    n_from_store: int = 0
    n_failed: int = 0
    n_evaluations: int = 0
    rows: dict = field(default_factory=dict)
    members: list = field(default_factory=list)
    out: object = None

    def key(self, point: DesignPoint) -> str:
        return versions.evaluation_key(self.model_version, self.code_version,
                                       self.settings_hash, point.plant, point.controller)

    def task(self, key: str, point: DesignPoint) -> EvaluationTask:
        m = self.manifest
        controller = dataclasses.replace(m.controller, **point.controller)
        return EvaluationTask(key=key, problem=m.problem, plant_design=dict(point.plant),
                              controller=controller, plant=m.plant, objectives=m.objectives,
                              limits=m.limits, cycle=m.cycle)

    def _check_worker(self, payload: dict) -> None:
        """Refuse results of a worker process that runs other code than this process."""
        if payload.get("worker") == f"{socket.gethostname()}:{os.getpid()}":
            return  # evaluated here: the same code by construction
        if payload.get("code_version") != self.code_version or payload.get(
                "model_version") != self.model_version:
            raise ExecutionError(
                f"worker {payload.get('worker')} runs other code (evaluation version "
                f"{payload.get('code_version')}, model version "
                f"{str(payload.get('model_version'))[:16]}; this run: {self.code_version}, "
                f"{self.model_version[:16]}); results are never mixed")

    def __call__(self, points: list[DesignPoint]) -> list[Outcome]:
        keys = [self.key(p) for p in points]
        stored = self.store.evaluations(keys)
        todo: dict[str, DesignPoint] = {}
        for key, point in zip(keys, points, strict=True):
            if key not in stored and key not in todo:
                todo[key] = point
        served = len(set(keys)) - len(todo)
        if served:
            self.store.count_session(self.session, from_store=served)
        self.n_from_store += served
        if todo:
            tasks = [self.task(k, p) for k, p in todo.items()]
            self._run(tasks, todo, stored)
        self.store.add_members(self.manifest.name, self.generation, keys)
        self.n_evaluations += len(keys)
        self.members.extend((self.generation, pos, k) for pos, k in enumerate(keys))
        outcomes = []
        for key in keys:
            row = stored[key]
            self.rows[key] = row
            outcomes.append(Outcome(row["status"], row["metrics"], row["reason"]))
        return outcomes

    def _run(self, tasks, todo, stored) -> None:
        done, last_print, t0 = 0, time.monotonic(), time.monotonic()
        bar = None
        if self.progress and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=len(tasks), desc=f"generation {self.generation}", unit="eval",
                       leave=False)
        for payload in self.executor.run(tasks):
            self._check_worker(payload)
            key = payload["key"]
            point = todo[key]
            design = {"plant": point.plant, "controller": point.controller}
            self.store.add_evaluation(
                key=key, problem=self.manifest.problem, model_version=self.model_version,
                code_version=self.code_version, settings_hash=self.settings_hash,
                design=design, payload=payload, study=self.manifest.name,
                session=self.session)
            stored[key] = self.store.evaluations([key])[key]
            self.n_simulated += 1
            self.n_failed += payload["status"] != "ok"
            done += 1
            if bar is not None:
                bar.update(1)
            elif self.progress and (time.monotonic() - last_print > 30 or done == len(tasks)):
                print(f"  generation {self.generation}: {done}/{len(tasks)} simulated "
                      f"({format_duration(time.monotonic() - t0)})", file=self.out, flush=True)
                last_print = time.monotonic()
        if bar is not None:
            bar.close()


def _study_record(manifest: StudyManifest, space: DesignSpace, model_version: str,
                  code_version: str, settings_hash: str) -> dict:
    a = manifest.algorithm
    definition = {
        "problem": manifest.problem,
        "settings_hash": settings_hash,
        "algorithm": {"name": a.name, "pop_size": a.pop_size, "n_gen": a.n_gen,
                      "seed": a.seed},
        "objectives": list(a.objectives),
        "free": list(space.free),
        "fixed": {k: space.fixed[k] for k in sorted(space.fixed)},
        "from_study": (dataclasses.asdict(manifest.variables.from_study)
                       if manifest.variables.from_study else None),
    }
    return {"name": manifest.name, "problem": manifest.problem, "algorithm": a.name,
            "objectives": list(a.objectives), "definition": json.loads(json.dumps(definition)),
            "model_version": model_version, "code_version": code_version,
            "settings_hash": settings_hash, "manifest_path": str(manifest.path),
            "manifest_text": manifest.text}


def prepare(manifest_path, store_path=None) -> tuple:
    """Validate everything that can be validated before the store is touched."""
    manifest = load_study_manifest(manifest_path)
    store_path = Path(store_path) if store_path is not None else manifest.execution.store
    model_version = versions.model_version(manifest.problem)
    code_version = versions.evaluation_version()
    settings_hash = manifest.settings_hash()
    fixed = dict(manifest.variables.fixed)
    if manifest.variables.from_study is not None:
        fixed.update(resolve_from_study(manifest, store_path, model_version))
    try:
        space = DesignSpace.from_model(manifest.design_variables, manifest.variables.free,
                                       fixed, manifest.controller_choices)
    except ValueError as exc:
        raise ManifestError(f"{manifest.path}: [variables] {exc}") from None
    if store_path.exists():  # refuse a wrong store before anything is written
        Store.open_readonly(store_path).close()
    return manifest, store_path, space, model_version, code_version, settings_hash


def run_study(manifest_path, *, resume: bool = False, workers: int | None = None,
              store_path=None, backend: str | None = None, progress: bool = True,
              out=None) -> StudySummary:
    """Run (or resume) the study of ``manifest_path``; returns its summary."""
    out = out or sys.stdout
    manifest, store_path, space, model_v, code_v, settings_hash = prepare(manifest_path,
                                                                          store_path)
    workers = workers or manifest.execution.workers
    backend = backend or manifest.execution.backend
    record = _study_record(manifest, space, model_v, code_v, settings_hash)
    store = Store.open(store_path)
    executor = None
    session = None
    outcome = "error"
    try:
        existed = store.begin_study(record, resume)
        session = store.start_session(manifest.name, backend, workers, existed)
        executor = make_executor(backend, workers, manifest.execution.scheduler)
        summary = _optimize(manifest, space, store, executor, model_v, code_v, settings_hash,
                            session, progress, out, existed, workers, backend)
        outcome = "finished"
        return summary
    except KeyboardInterrupt:
        outcome = "interrupted"
        raise
    finally:
        if executor is not None:
            executor.close()
        if session is not None:
            try:
                store.end_session(session, outcome)
                if outcome != "finished":
                    store.release_study(manifest.name)
            except Exception:  # never hide the original error
                pass
        store.close()


def _optimize(manifest, space, store, executor, model_v, code_v, settings_hash, session,
              progress, out, resumed, workers, backend) -> StudySummary:
    a = manifest.algorithm
    evaluator = PopulationEvaluator(store, executor, manifest, model_v, code_v, settings_hash,
                               session, progress=progress, out=out)
    problem = CoDesignProblem(space, a.objectives, evaluator)
    algorithm = build_algorithm(a.name, a.pop_size, space)
    algorithm.setup(problem, termination=("n_gen", a.n_gen), seed=a.seed, verbose=False)
    t_start = time.monotonic()
    gen_times: list[float] = []
    if progress:
        print(f"study {manifest.name!r}: {a.name} pop {a.pop_size} x {a.n_gen} generations, "
              f"{space.n_var} free variables {list(space.free)}; objectives "
              f"{list(a.objectives)}; {workers} worker(s) on {backend}; store {store.path}"
              + (" (resuming)" if resumed else ""), file=out, flush=True)
    while algorithm.has_next():
        t_gen = time.monotonic()
        simulated_before = evaluator.n_simulated
        infills = algorithm.ask()
        evaluator.generation = int(algorithm.n_iter)
        algorithm.evaluator.eval(problem, infills, algorithm=algorithm)
        algorithm.tell(infills=infills)
        gen = evaluator.generation
        opt_keys = [evaluator.key(space.decode(x)) for x in algorithm.opt.get("X")]
        rows = [evaluator.rows[k] for _, _, k in evaluator.members]
        label = minimized_objective(a.objectives)
        best = best_design(rows, a.objectives)
        best_value = best["metrics"][label] if best else None
        if evaluator.n_simulated > simulated_before:
            gen_times.append(time.monotonic() - t_gen)
        left = a.n_gen - gen
        eta = (sum(gen_times) / len(gen_times) * left) if gen_times else (
            0.0 if left == 0 else None)
        elapsed = time.monotonic() - t_start
        record = {
            "n_generations": a.n_gen, "n_evaluations": evaluator.n_evaluations,
            "n_planned": a.pop_size * a.n_gen, "n_simulated": evaluator.n_simulated,
            "n_from_store": evaluator.n_from_store,
            "n_failed": sum(row["status"] != "ok" for row in rows),
            "best_objective": label, "best_key": best["key"] if best else None,
            "best_value": best_value, "elapsed_s": elapsed,
            "rate_per_hour": (evaluator.n_simulated / elapsed * 3600.0
                              if evaluator.n_simulated and elapsed > 0 else None),
            "remaining_s": eta}
        store.record_generation(manifest.name, gen, evaluator.n_evaluations,
                                best["key"] if best else None, best_value, opt_keys,
                                time.monotonic() - t_gen, session=session, progress=record)
        if progress:
            best_text = "none feasible yet" if best is None else (
                f"{best_value:.6g}" + (f" (J_tot_m1 {best['metrics'].get('J_tot_m1'):.4g})"
                                       if best["metrics"].get("J_tot_m1") is not None else ""))
            front = f"  front {len(opt_keys)}" if len(a.objectives) > 1 else ""
            print(f"[{manifest.name}] gen {gen:>3}/{a.n_gen}  evals "
                  f"{evaluator.n_evaluations}/{a.pop_size * a.n_gen} (simulated "
                  f"{evaluator.n_simulated}, from store {evaluator.n_from_store}, failed "
                  f"{evaluator.n_failed})  best {label} {best_text}{front}  elapsed "
                  f"{format_duration(time.monotonic() - t_start)}  remaining ~"
                  f"{format_duration(eta)}", file=out, flush=True)
    rows = [evaluator.rows[k] for _, _, k in evaluator.members]
    objective = minimized_objective(a.objectives)
    best = best_design(rows, a.objectives)
    opt_keys = [evaluator.key(space.decode(x)) for x in algorithm.opt.get("X")]
    result = {"best_key": best["key"] if best else None, "best_objective": objective,
              "best_value": best["metrics"][objective] if best else None,
              "optimum_keys": opt_keys, "n_evaluations": evaluator.n_evaluations,
              "n_unique": len({k for _, _, k in evaluator.members})}
    store.finish_study(manifest.name, result)
    elapsed = time.monotonic() - t_start
    if progress:
        if best is None:
            print(f"study {manifest.name!r} finished: no successful evaluation", file=out)
        else:
            design = {**best["design"]["plant"], **best["design"]["controller"]}
            print(f"study {manifest.name!r} finished: best {objective} = "
                  f"{best['metrics'][objective]:.6g} at "
                  + ", ".join(f"{k} = {v:.4g}" for k, v in design.items()), file=out)
    return StudySummary(
        name=manifest.name, store=store.path, best_key=result["best_key"],
        best_design=best["design"] if best else None,
        best_metrics=best["metrics"] if best else None, optimum_keys=opt_keys,
        n_evaluations=evaluator.n_evaluations, n_simulated=evaluator.n_simulated,
        n_from_store=evaluator.n_from_store, n_failed=evaluator.n_failed, elapsed_s=elapsed)


__all__ = ["ExecutionError", "StoreError", "StudySummary", "best_of", "prepare", "run_study"]
