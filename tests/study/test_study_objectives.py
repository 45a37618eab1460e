"""A study that minimizes an objective of a user's module (outside ccdmpc, on ``sys.path``):
the toy GA runs with it, and the values the store holds are those of an independent
computation - the stored designs re-simulated without the module and the input effort
summed by hand over their holds."""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import sqlite3

import pytest

from ccdmpc.objectives import ObjectiveSettings
from ccdmpc.study.evaluate import evaluate_design
from ccdmpc.study.manifest_tables import ManifestError
from ccdmpc.study.optimize import run_study
from ccdmpc.study.study_manifest import load_study_manifest

PAPER = ("J_st", "J_sc", "J_en", "J_size")
WEIGHT = 2.0


def effort_by_hand(result) -> float:
    """``1e-3 * sum_k dt_k ||u_k||^2`` over the holds of a closed-loop record."""
    total = 0.0
    for k in range(len(result.times_s) - 1):
        dt = result.times_s[k + 1] - result.times_s[k]
        total += dt * sum(u * u for u in result.inputs[k])
    return 1e-3 * total


def stored_members(store, study: str) -> list[tuple]:
    with sqlite3.connect(f"{store.resolve().as_uri()}?mode=ro", uri=True) as db:
        return db.execute(
            "SELECT e.status, e.design, e.metrics, e.J_effort, e.J_tot_m1, e.settings_hash "
            "FROM study_members m JOIN evaluations e ON e.key = m.key WHERE m.study = ? "
            "ORDER BY m.position", (study,)).fetchall()


def test_a_study_minimizes_and_stores_a_declared_objective(manifest, objective_module):
    module = objective_module()
    changes = {"objectives": {"module": module, "w_effort": WEIGHT},
               "algorithm": {"n_gen": 1, "objectives": ["J_effort"]}}
    path = manifest(changes)
    summary = run_study(path, progress=False)
    assert summary.n_simulated == summary.n_evaluations == 4
    rows = stored_members(path.parent / "store.sqlite", "toy")
    ok = [r for r in rows if r[0] == "ok"]
    assert len(ok) >= 2
    study = load_study_manifest(path)
    assert {r[5] for r in rows} == {study.settings_hash()}
    without = manifest({"algorithm": {"n_gen": 1}}, name="without.toml")
    assert load_study_manifest(without).settings_hash() != study.settings_hash()
    for _, design, metrics, column, total, _ in ok:
        design, metrics = json.loads(design), json.loads(metrics)
        controller = dataclasses.replace(study.controller, **design["controller"])
        again = evaluate_design(study.problem, design["plant"], study.cycle, controller,
                                study.plant, ObjectiveSettings(), study.limits)
        expected = effort_by_hand(again)
        assert expected > 0
        assert column == metrics["J_effort"] == pytest.approx(expected, rel=1e-12)
        assert all(again.metrics[n] == metrics[n] for n in PAPER)
        assert total == pytest.approx(sum(0.5 * metrics[n] for n in PAPER)
                                      + WEIGHT * expected, rel=1e-12)
    assert summary.best_metrics["J_effort"] == min(json.loads(r[2])["J_effort"] for r in ok)


def test_worker_processes_import_the_module_too(manifest, objective_module, tmp_path):
    module = objective_module()
    path = manifest({"objectives": {"module": module},
                     "algorithm": {"n_gen": 1, "objectives": ["J_effort"]}})
    run_study(path, store_path=tmp_path / "serial.sqlite", workers=1, progress=False)
    run_study(path, store_path=tmp_path / "two.sqlite", workers=2, progress=False)
    serial = stored_members(tmp_path / "serial.sqlite", "toy")
    two = stored_members(tmp_path / "two.sqlite", "toy")
    assert [r[0] for r in two] == [r[0] for r in serial]
    assert [r[3] for r in two] == [r[3] for r in serial]
    assert any(r[3] is not None for r in two)
    with sqlite3.connect(tmp_path / "two.sqlite") as db:
        workers = {w for (w,) in db.execute("SELECT worker FROM evaluations")}
    assert f"{socket.gethostname()}:{os.getpid()}" not in workers  # computed by the workers


def test_a_study_of_an_undeclared_objective_is_a_one_line_error(manifest):
    path = manifest({"algorithm": {"objectives": ["J_effort"]}})
    with pytest.raises(ManifestError, match="unknown objective 'J_effort'.*name the module "
                                            "in \\[objectives\\]") as info:
        load_study_manifest(path)
    assert "\n" not in str(info.value)
