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
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ccdmpc.design.problem import CoDesignProblem, build_algorithm
from ccdmpc.design.space import DesignSpace
from ccdmpc.objectives import minimized_objective
from ccdmpc.study import versions
from ccdmpc.study.best_design import best_design, best_of
from ccdmpc.study.executors import ExecutionError, make_executor
from ccdmpc.study.manifest_tables import ManifestError
from ccdmpc.study.population import PopulationEvaluator, format_duration
from ccdmpc.study.reader import StoreReader
from ccdmpc.study.store import Store, StoreError
from ccdmpc.study.study_manifest import StudyManifest, load_study_manifest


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
    store = StoreReader(store_path)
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


@dataclass(frozen=True)
class PreparedStudy:
    """A validated study, before the store is written: manifest, store, design space and the
    versions its evaluation keys are made of."""

    manifest: StudyManifest
    store_path: Path
    space: DesignSpace
    model_version: str
    code_version: str
    settings_hash: str


def prepare(manifest_path, store_path=None) -> PreparedStudy:
    """Validate everything that can be validated before the store is touched."""
    manifest = load_study_manifest(manifest_path)
    store_path = Path(store_path) if store_path is not None else manifest.execution.store
    model_version = versions.model_version(manifest.problem)
    fixed = dict(manifest.variables.fixed)
    if manifest.variables.from_study is not None:
        fixed.update(resolve_from_study(manifest, store_path, model_version))
    try:
        space = DesignSpace.from_model(manifest.design_variables, manifest.variables.free,
                                       fixed, manifest.controller_choices)
    except ValueError as exc:
        raise ManifestError(f"{manifest.path}: [variables] {exc}") from None
    if store_path.exists():  # refuse a wrong store before anything is written
        StoreReader(store_path).close()
    return PreparedStudy(manifest, store_path, space, model_version,
                         versions.evaluation_version(), manifest.settings_hash())


@dataclass(frozen=True)
class StudySession:
    """One ``ccdmpc optimize`` invocation of a prepared study: where it stores, who
    evaluates, and how it reports (``out``: a text stream, ``progress``: print to it)."""

    study: PreparedStudy
    store: Store
    executor: object
    session: int
    resumed: bool
    workers: int
    backend: str
    progress: bool
    out: object


def run_study(manifest_path, *, resume: bool = False, workers: int | None = None,
              store_path=None, backend: str | None = None, progress: bool = True,
              out=None) -> StudySummary:
    """Run (or resume) the study of ``manifest_path``; returns its summary."""
    study = prepare(manifest_path, store_path)
    manifest = study.manifest
    workers = workers or manifest.execution.workers
    backend = backend or manifest.execution.backend
    record = _study_record(manifest, study.space, study.model_version, study.code_version,
                           study.settings_hash)
    store = Store.open(study.store_path)
    executor = None
    session = None
    outcome = "error"
    try:
        existed = store.begin_study(record, resume)
        session = store.start_session(manifest.name, backend, workers, existed)
        executor = make_executor(backend, workers, manifest.execution.scheduler)
        summary = _optimize(StudySession(study, store, executor, session, existed, workers,
                                         backend, progress, out or sys.stdout))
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


def _optimize(run: StudySession) -> StudySummary:
    """The GA loop: ask, evaluate (cache first), tell, record each generation; finish."""
    study, a = run.study, run.study.manifest.algorithm
    evaluator = PopulationEvaluator(run.store, run.executor, study.manifest,
                                    study.model_version, study.code_version,
                                    study.settings_hash, run.session, progress=run.progress,
                                    out=run.out)
    problem = CoDesignProblem(study.space, a.objectives, evaluator)
    algorithm = build_algorithm(a.name, a.pop_size, study.space)
    algorithm.setup(problem, termination=("n_gen", a.n_gen), seed=a.seed, verbose=False)
    t_start = time.monotonic()
    gen_times: list[float] = []
    if run.progress:
        print(f"study {study.manifest.name!r}: {a.name} pop {a.pop_size} x {a.n_gen} "
              f"generations, {study.space.n_var} free variables {list(study.space.free)}; "
              f"objectives {list(a.objectives)}; {run.workers} worker(s) on {run.backend}; "
              f"store {run.store.path}" + (" (resuming)" if run.resumed else ""),
              file=run.out, flush=True)
    while algorithm.has_next():
        t_gen = time.monotonic()
        simulated_before = evaluator.n_simulated
        infills = algorithm.ask()
        evaluator.generation = int(algorithm.n_iter)
        algorithm.evaluator.eval(problem, infills, algorithm=algorithm)
        algorithm.tell(infills=infills)
        if evaluator.n_simulated > simulated_before:
            gen_times.append(time.monotonic() - t_gen)
        _record_generation(run, evaluator, algorithm, t_start, t_gen, gen_times)
    return _finish(run, evaluator, algorithm, t_start)


def _record_generation(run: StudySession, evaluator: PopulationEvaluator, algorithm,
                       t_start: float, t_gen: float, gen_times: list[float]) -> None:
    """Store the finished generation and the session's progress; print its line."""
    a, name = run.study.manifest.algorithm, run.study.manifest.name
    gen = evaluator.generation
    opt_keys = [evaluator.key(run.study.space.decode(x)) for x in algorithm.opt.get("X")]
    rows = [evaluator.rows[k] for _, _, k in evaluator.members]
    label = minimized_objective(a.objectives)
    best = best_design(rows, a.objectives)
    best_value = best["metrics"][label] if best else None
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
    run.store.record_generation(name, gen, evaluator.n_evaluations,
                                best["key"] if best else None, best_value, opt_keys,
                                time.monotonic() - t_gen, session=run.session, progress=record)
    if run.progress:
        best_text = "none feasible yet" if best is None else (
            f"{best_value:.6g}" + (f" (J_tot_m1 {best['metrics'].get('J_tot_m1'):.4g})"
                                   if best["metrics"].get("J_tot_m1") is not None else ""))
        front = f"  front {len(opt_keys)}" if len(a.objectives) > 1 else ""
        print(f"[{name}] gen {gen:>3}/{a.n_gen}  evals "
              f"{evaluator.n_evaluations}/{a.pop_size * a.n_gen} (simulated "
              f"{evaluator.n_simulated}, from store {evaluator.n_from_store}, failed "
              f"{evaluator.n_failed})  best {label} {best_text}{front}  elapsed "
              f"{format_duration(time.monotonic() - t_start)}  remaining ~"
              f"{format_duration(eta)}", file=run.out, flush=True)


def _finish(run: StudySession, evaluator: PopulationEvaluator, algorithm,
            t_start: float) -> StudySummary:
    """Mark the study finished with its best design and optimum; the summary."""
    a, name = run.study.manifest.algorithm, run.study.manifest.name
    rows = [evaluator.rows[k] for _, _, k in evaluator.members]
    objective = minimized_objective(a.objectives)
    best = best_design(rows, a.objectives)
    opt_keys = [evaluator.key(run.study.space.decode(x)) for x in algorithm.opt.get("X")]
    result = {"best_key": best["key"] if best else None, "best_objective": objective,
              "best_value": best["metrics"][objective] if best else None,
              "optimum_keys": opt_keys, "n_evaluations": evaluator.n_evaluations,
              "n_unique": len({k for _, _, k in evaluator.members})}
    run.store.finish_study(name, result)
    elapsed = time.monotonic() - t_start
    if run.progress:
        if best is None:
            print(f"study {name!r} finished: no successful evaluation", file=run.out)
        else:
            design = {**best["design"]["plant"], **best["design"]["controller"]}
            print(f"study {name!r} finished: best {objective} = "
                  f"{best['metrics'][objective]:.6g} at "
                  + ", ".join(f"{k} = {v:.4g}" for k, v in design.items()), file=run.out)
    return StudySummary(
        name=name, store=run.store.path, best_key=result["best_key"],
        best_design=best["design"] if best else None,
        best_metrics=best["metrics"] if best else None, optimum_keys=opt_keys,
        n_evaluations=evaluator.n_evaluations, n_simulated=evaluator.n_simulated,
        n_from_store=evaluator.n_from_store, n_failed=evaluator.n_failed, elapsed_s=elapsed)


__all__ = ["ExecutionError", "PreparedStudy", "StoreError", "StudySession", "StudySummary",
           "best_of", "prepare", "run_study"]
