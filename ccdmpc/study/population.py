"""One population of a study, evaluated: served from the store where it can be, simulated on
the executor otherwise, each result committed the moment it arrives, outcomes back in
population order (:class:`PopulationEvaluator`, the ``batch_evaluate`` of
:class:`ccdmpc.design.problem.CoDesignProblem`)."""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, field

from ccdmpc.design.problem import Outcome
from ccdmpc.design.space import DesignPoint
from ccdmpc.study import versions
from ccdmpc.study.executors import ExecutionError
from ccdmpc.study.store import Store
from ccdmpc.study.study_manifest import StudyManifest
from ccdmpc.study.worker import EvaluationTask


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
                              limits=m.limits, cycle=m.cycle, cycle_set=m.cycle_set)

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
                session=self.session, objectives=self.manifest.objectives.objective_names())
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
