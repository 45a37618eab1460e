"""What a worker runs: one closed-loop evaluation, returned as plain JSON-able data.

:func:`run_evaluation` is a top-level function of an importable module taking one
picklable :class:`EvaluationTask`, so it works in spawned processes and on Dask workers.
It never raises for a design's sake: any exception becomes a failed evaluation with the
exception as its reason. A task with a cycle set runs one closed loop per cycle
(:func:`ccdmpc.study.cycle_set.run_cycle_set`). Workers never touch the store; the parent
process writes.
"""

from __future__ import annotations

import os
import socket
import time
import warnings
from dataclasses import dataclass

from ccdmpc.closedloop.cycle import DriveCycle
from ccdmpc.closedloop.loop import ClosedLoopSettings
from ccdmpc.closedloop.record import jsonable
from ccdmpc.integrate.plant import PlantSettings
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.objectives.settings import ObjectiveSettings
from ccdmpc.study.cycle_set import CycleSet, run_cycle_set
from ccdmpc.study.evaluate import evaluate_design
from ccdmpc.study.versions import evaluation_version, model_version

_model_versions: dict[str, str] = {}


def worker_versions(problem: str) -> tuple[str, str]:
    """(model version, evaluation version) as seen by this worker (cached per process)."""
    if problem not in _model_versions:
        _model_versions[problem] = model_version(problem)
    return _model_versions[problem], evaluation_version()


@dataclass(frozen=True)
class EvaluationTask:
    """Everything one evaluation needs (the controller already carries phi): one ``cycle``,
    or a ``cycle_set`` (then ``cycle`` is None)."""

    key: str
    problem: str
    plant_design: dict
    controller: MPCSettings
    plant: PlantSettings
    objectives: ObjectiveSettings
    limits: ClosedLoopSettings
    cycle: DriveCycle | None
    cycle_set: CycleSet | None = None


def _evaluate(task: EvaluationTask):
    """The task's closed loop, or its closed loops over the cycle set, aggregated."""
    if task.cycle_set is None:
        return evaluate_design(task.problem, task.plant_design, task.cycle, task.controller,
                               task.plant, task.objectives, task.limits)
    return run_cycle_set(
        task.cycle_set,
        lambda cycle: evaluate_design(task.problem, task.plant_design, cycle, task.controller,
                                      task.plant, task.objectives, task.limits),
        task.objectives or ObjectiveSettings())


def run_evaluation(task: EvaluationTask) -> dict:
    """Run one evaluation.

    Returns ``{"key", "status", "reason", "metrics", "wall_s", "worker", "model_version",
    "code_version"}``; the versions let the parent refuse results of workers that run other
    code (a Dask cluster with another checkout).
    """
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = _evaluate(task)
            status, reason, metrics = result.status, result.reason, jsonable(result.metrics)
        except Exception as exc:  # a design may break anything; never the study
            status, reason, metrics = "failed", f"{type(exc).__name__}: {exc}", {}
    messages = sorted({str(w.message).splitlines()[0][:200] for w in caught})
    metrics["warnings"] = {"count": len(caught), "messages": messages}
    try:
        model, code = worker_versions(task.problem)
    except Exception as exc:
        model, code = f"unavailable ({type(exc).__name__}: {exc})", evaluation_version()
    return {"key": task.key, "status": status, "reason": reason, "metrics": metrics,
            "wall_s": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}",
            "model_version": model, "code_version": code}


def failed_evaluation(task: EvaluationTask, reason: str, wall_s: float = 0.0) -> dict:
    """A failed evaluation of ``task`` of exactly the shape :func:`run_evaluation` returns
    for a failed closed loop, made by the calling process for an evaluation that never
    returned (its worker process died); ``worker`` names the calling process."""
    try:
        model, code = worker_versions(task.problem)
    except Exception as exc:
        model, code = f"unavailable ({type(exc).__name__}: {exc})", evaluation_version()
    return {"key": task.key, "status": "failed", "reason": reason,
            "metrics": {"warnings": {"count": 0, "messages": []}}, "wall_s": wall_s,
            "worker": f"{socket.gethostname()}:{os.getpid()}",
            "model_version": model, "code_version": code}
