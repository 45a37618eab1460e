"""Writing the runs made again of stored evaluations: tolerance reruns, cross-evaluations
and the figure re-simulations (a mixin of :class:`ccdmpc.study.store.Store`).

Each method commits one row in its own transaction and returns False if the row was
already stored (the keys are content-addressed: same key, same numbers).
"""

from __future__ import annotations

import json
from collections.abc import Mapping

from ccdmpc.study.store_schema import now


class StoreRuns:
    """The ``add_*`` methods of the run tables (``reruns``, ``cross_evaluations``,
    ``figure_runs``); the class using it provides ``db`` and ``transaction()``."""

    def add_rerun(self, *, key: str, of_key: str, study: str, rtol: float, atol: float,
                  problem: str, model_version: str, code_version: str, settings_hash: str,
                  design: Mapping, payload: Mapping) -> bool:
        """Commit one rerun of the stored evaluation ``of_key`` (one transaction).

        ``payload`` is what :func:`ccdmpc.study.worker.run_evaluation` returns. Returns
        False if the rerun ``key`` was already stored.
        """
        with self.transaction():
            cur = self.db.execute(
                "INSERT INTO reruns (key, of_key, study, rtol, atol, problem, model_version, "
                "code_version, settings_hash, design, status, reason, metrics, wall_s, "
                "worker, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                "ON CONFLICT(key) DO NOTHING",
                (key, of_key, study, float(rtol), float(atol), problem, model_version,
                 code_version, settings_hash, json.dumps(design), payload["status"],
                 payload["reason"], json.dumps(payload.get("metrics") or {}, sort_keys=True),
                 float(payload.get("wall_s", 0.0)), str(payload.get("worker", "")), now()))
            return cur.rowcount == 1

    def add_cross_evaluation(self, row: Mapping, payload: Mapping) -> bool:
        """Commit one run of a cross-evaluation (:mod:`ccdmpc.study.cross_evaluation`).

        ``row`` holds the columns of ``cross_evaluations`` before ``status`` (``key``,
        ``of_key``, ``study``, ``cycle``, ``rtol``, ``atol``, ``study_tolerance``,
        ``source``, ``problem``, ``model_version``, ``code_version``, ``settings_hash``,
        ``design``); ``payload`` is what :func:`ccdmpc.study.worker.run_evaluation`
        returns. Returns False if the (``of_key``, ``key``) row was already stored.
        """
        names = ("key", "of_key", "study", "cycle", "rtol", "atol", "study_tolerance",
                 "source", "problem", "model_version", "code_version", "settings_hash")
        values = [row[n] for n in names] + [
            json.dumps(row["design"]), payload["status"], payload["reason"],
            json.dumps(payload.get("metrics") or {}, sort_keys=True),
            float(payload.get("wall_s", 0.0)), str(payload.get("worker", "")), now()]
        columns = (*names, "design", "status", "reason", "metrics", "wall_s", "worker",
                   "created_at")
        with self.transaction():
            cur = self.db.execute(
                f"INSERT INTO cross_evaluations ({', '.join(columns)}) VALUES "
                f"({', '.join('?' * len(columns))}) ON CONFLICT(of_key, key) DO NOTHING",
                values)
            return cur.rowcount == 1

    def add_figure_run(self, *, of_key: str, study: str, problem: str, code_version: str,
                       status: str, metrics: Mapping, series: Mapping | None,
                       wall_s: float) -> bool:
        """Commit the re-simulation of the stored evaluation ``of_key`` that a figure draws
        (:mod:`ccdmpc.study.figure_runs`): its metrics and the plotted ``series``
        (:meth:`ccdmpc.study.figures.RunSeries.to_json`; None for a failed run)."""
        with self.transaction():
            cur = self.db.execute(
                "INSERT INTO figure_runs (of_key, study, problem, code_version, status, "
                "metrics, series, wall_s, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) "
                "ON CONFLICT(of_key) DO NOTHING",
                (of_key, study, problem, code_version, status,
                 json.dumps(dict(metrics), sort_keys=True),
                 json.dumps(series, separators=(",", ":")), float(wall_s), now()))
            return cur.rowcount == 1
