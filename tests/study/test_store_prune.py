"""``ccdmpc prune-store``: the rows of other evaluation versions leave the store, the file
shrinks, nothing the kept version uses goes, and the export follows with delete lines.

The store is built by hand with two evaluation versions; what must remain is listed here
and checked with sqlite3.
"""

import hashlib
import json
import sqlite3

import pytest

from ccdmpc.cli import main
from ccdmpc.study.store import Store
from ccdmpc.study.store_export import export_store, import_store
from ccdmpc.study.store_prune import prune_store, version_matches

OLD, NEW = "9+python3.11+numpy2", "10+python3.11+numpy2"
BULK = "x" * 40_000  # makes the stale rows weigh, so that VACUUM visibly shrinks the file


def study(store, name, version, keys, bulk=""):
    store.begin_study({"name": name, "problem": "toy", "algorithm": "ga",
                       "objectives": ["J_tot_m4"], "definition": {}, "model_version": "m",
                       "code_version": version, "settings_hash": "s", "manifest_path": "x",
                       "manifest_text": ""}, resume=False)
    session = store.start_session(name, "serial", 1, False)
    for i, key in enumerate(keys):
        store.add_evaluation(key=key, problem="toy", model_version="m", code_version=version,
                             settings_hash="s", design={"plant": {"x": float(i)},
                                                        "controller": {}},
                             payload={"status": "ok", "reason": "", "metrics": {
                                 "J_tot_m4": float(i), "note": bulk}},
                             study=name, session=session)
    store.add_members(name, 1, keys)
    store.record_generation(name, 1, len(keys), keys[0], 0.0, [keys[0]], 1.0, session=session,
                            progress={"n_generations": 1, "n_evaluations": len(keys),
                                      "n_planned": len(keys), "n_simulated": len(keys),
                                      "n_from_store": 0, "n_failed": 0, "elapsed_s": 1.0})
    return session


def rerun(store, key, of_key, version):
    store.add_rerun(key=key, of_key=of_key, study="any", rtol=2e-6, atol=2e-6, problem="toy",
                    model_version="m", code_version=version, settings_hash="t",
                    design={"plant": {}, "controller": {}},
                    payload={"status": "ok", "reason": "", "metrics": {}})


def cross(store, key, of_key, version):
    store.add_cross_evaluation(
        {"key": key, "of_key": of_key, "study": "any", "cycle": "c", "rtol": 1e-5,
         "atol": 1e-5, "study_tolerance": 1, "source": "simulated", "problem": "toy",
         "model_version": "m", "code_version": version, "settings_hash": "t",
         "design": {"plant": {}, "controller": {}}},
        {"status": "ok", "reason": "", "metrics": {}})


def figure_run(store, of_key, version):
    store.add_figure_run(of_key=of_key, study="any", problem="toy", code_version=version,
                         status="ok", metrics={}, series={"times_s": [0.0]}, wall_s=1.0)


@pytest.fixture
def two_versions(tmp_path):
    path = tmp_path / "s.sqlite"
    store = Store.open(path)
    study(store, "old", OLD, ["o1", "o2", "o3"], bulk=BULK)
    study(store, "new", NEW, ["n1", "n2"])
    session = store.start_session("new", "serial", 1, True)
    store.add_evaluation(key="loose", problem="toy", model_version="m", code_version=OLD,
                         settings_hash="s", design={"plant": {}, "controller": {}},
                         payload={"status": "ok", "reason": "", "metrics": {"b": BULK}},
                         study="new", session=session)
    rerun(store, "r-kept", "n1", NEW)       # stays
    rerun(store, "r-stale", "n2", OLD)      # another version: goes
    rerun(store, "r-of-old", "o1", NEW)     # its evaluation goes, so does it
    cross(store, "c-kept", "n1", NEW)       # stays
    cross(store, "c-kept", "n2", NEW)       # the same run of another design: stays
    cross(store, "c-stale", "n1", OLD)      # another version: goes
    cross(store, "c-of-old", "o2", NEW)     # its evaluation goes, so does it
    figure_run(store, "n1", NEW)            # stays
    figure_run(store, "n2", OLD)            # another version: goes
    figure_run(store, "o3", NEW)            # its evaluation goes, so does it
    store.close()
    return path


def table(path, sql):
    db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
    try:
        return db.execute(sql).fetchall()
    finally:
        db.close()


def test_prune_keeps_the_version_and_everything_it_uses(two_versions, capsys):
    size = two_versions.stat().st_size
    assert main(["prune-store", str(two_versions), "--keep-version", NEW]) == 0
    printed = capsys.readouterr().out
    assert "vacuumed" in printed
    assert table(two_versions, "SELECT name FROM studies") == [("new",)]
    assert sorted(table(two_versions, "SELECT key, code_version FROM evaluations")) == [
        ("n1", NEW), ("n2", NEW)]
    assert sorted(table(two_versions, "SELECT key FROM reruns")) == [("r-kept",)]
    assert sorted(table(two_versions, "SELECT key, of_key FROM cross_evaluations")) == [
        ("c-kept", "n1"), ("c-kept", "n2")]
    assert table(two_versions, "SELECT of_key FROM figure_runs") == [("n1",)]
    for name in ("study_members", "generations", "progress", "sessions"):
        assert {r[0] for r in table(two_versions, f"SELECT study FROM {name}")} == {"new"}
    assert len(table(two_versions, "SELECT * FROM sessions")) == 2
    assert table(two_versions, "PRAGMA foreign_key_check") == []
    assert table(two_versions, "PRAGMA freelist_count") == [(0,)]
    assert two_versions.stat().st_size < size - 3 * len(BULK)  # the stale bulk is gone


def test_dry_run_counts_and_writes_nothing(two_versions):
    digest = hashlib.sha256(two_versions.read_bytes()).hexdigest()
    counted = prune_store(two_versions, NEW, dry_run=True)
    assert hashlib.sha256(two_versions.read_bytes()).hexdigest() == digest
    assert counted == {"progress": 1, "generations": 1, "study_members": 3, "sessions": 1,
                       "studies": 1, "reruns": 2, "cross_evaluations": 2,
                       "figure_runs": 2, "evaluations": 4}
    assert prune_store(two_versions, NEW) == counted
    assert prune_store(two_versions, NEW) == dict.fromkeys(counted, 0)  # nothing left to do


def test_the_declared_version_alone_matches_its_full_versions(two_versions):
    assert version_matches(NEW, "10") and version_matches(NEW, NEW)
    assert not version_matches("100+python3.11", "10") and not version_matches(NEW, "1")
    assert main(["prune-store", str(two_versions), "--keep-version", "9"]) == 0
    assert table(two_versions, "SELECT name FROM studies") == [("old",)]
    assert {r[0] for r in table(two_versions, "SELECT code_version FROM evaluations")} == {OLD}


def test_the_export_follows_a_prune_with_delete_lines(two_versions, tmp_path):
    export = tmp_path / "s.jsonl"
    export_store(two_versions, export)
    n_before = len(export.read_text().splitlines())
    prune_store(two_versions, NEW)
    summary = export_store(two_versions, export)
    new = [json.loads(t) for t in export.read_text().splitlines()[n_before:]]
    deleted = {(r["table"], tuple(r["id"].values())) for r in new if r["op"] == "delete"}
    assert ("evaluations", ("o1",)) in deleted and ("studies", ("old",)) in deleted
    assert summary["evaluations"] == {"put": 0, "delete": 4}
    rebuilt = tmp_path / "rebuilt.sqlite"
    import_store(export, rebuilt)
    for name in ("studies", "evaluations", "reruns", "cross_evaluations", "figure_runs",
                 "study_members", "sessions"):
        assert sorted(table(rebuilt, f"SELECT * FROM {name}")) == sorted(
            table(two_versions, f"SELECT * FROM {name}")), name


def test_a_missing_store_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["prune-store", str(tmp_path / "none.sqlite"), "--keep-version",
                 "current"]) == 2
    err = capsys.readouterr().err
    assert "store not found" in err and err.count("\n") == 1
    assert not (tmp_path / "none.sqlite").exists()
