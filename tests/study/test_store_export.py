"""The text export of a store: the round trip, appending only what changed, atomic writes,
and a study recovered from the export alone and resumed.

Oracles: the stores' rows read with sqlite3 (every table, every column) and the export's
lines read with json, neither through ccdmpc's export code.
"""

import json
import os
import sqlite3
from pathlib import Path

import pytest
from study_helpers import snapshot

import ccdmpc.study.store_export as store_export
import ccdmpc.study.worker as worker
from ccdmpc.cli import main
from ccdmpc.study.optimize import run_study
from ccdmpc.study.store import StoreError

TABLES = ("meta", "studies", "sessions", "evaluations", "study_members", "generations",
          "progress", "reruns", "cross_evaluations", "figure_runs")


def rows(store: Path) -> dict:
    """Every row of every table of ``store`` as a sorted list of dicts (sqlite3)."""
    db = sqlite3.connect(f"{store.resolve().as_uri()}?mode=ro", uri=True)
    try:
        out = {}
        present = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE "
                                            "type = 'table'")}
        for table in TABLES:
            if table not in present:
                out[table] = []
                continue
            cur = db.execute(f"SELECT * FROM {table}")
            names = [c[0] for c in cur.description]
            out[table] = sorted((dict(zip(names, r, strict=True)) for r in cur.fetchall()),
                                key=lambda d: json.dumps(d, sort_keys=True))
        return out
    finally:
        db.close()


def files(folder: Path) -> list[str]:
    """The files of ``folder``, without SQLite's WAL and shared-memory files."""
    return sorted(p.name for p in folder.iterdir() if not p.name.endswith(("-wal", "-shm")))


def lines(path: Path) -> list[dict]:
    return [json.loads(text) for text in path.read_text().splitlines()]


def interrupted_study(path, store, after: int, monkeypatch):
    """Run the study of ``path`` until ``after`` evaluations are stored, then Ctrl-C."""
    real, calls = worker.evaluate_design, []

    def stopping(*args, **kwargs):
        if len(calls) == after:
            raise KeyboardInterrupt
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(worker, "evaluate_design", stopping)
    with pytest.raises(KeyboardInterrupt):
        run_study(path, store_path=store, workers=1, progress=False)
    monkeypatch.setattr(worker, "evaluate_design", real)


def test_round_trip_gives_the_same_rows_and_keys(manifest, tmp_path, capsys):
    store, export = tmp_path / "s.sqlite", tmp_path / "s.jsonl"
    assert main(["optimize", str(manifest()), "--store", str(store), "--quiet"]) == 0
    from ccdmpc.study.store import Store
    writer = Store.open(store)  # a figure re-simulation, as ccdmpc reruns stores it
    key = writer.db.execute("SELECT key FROM evaluations LIMIT 1").fetchone()[0]
    assert writer.add_figure_run(of_key=key, study="toy", problem="toys.thermal_loop",
                                 code_version="c", status="ok", metrics={"J_st": 0.5},
                                 series={"times_s": [0.0, 1.0]}, wall_s=1.0)
    writer.close()
    assert main(["export-store", str(store), str(export)]) == 0
    assert "appended" in capsys.readouterr().out
    written = lines(export)
    assert [r["row"]["of_key"] for r in written if r.get("table") == "figure_runs"] == [key]
    assert written[0]["format"] == "ccdmpc-store-export"
    original = rows(store)
    evaluations = [r for r in written if r.get("table") == "evaluations"]
    assert len(evaluations) == len(original["evaluations"]) == 12  # one line each
    assert all(text == json.dumps(json.loads(text), sort_keys=True)
               for text in export.read_text().splitlines())  # sorted keys
    rebuilt = tmp_path / "rebuilt.sqlite"
    assert main(["import-store", str(export), str(rebuilt)]) == 0
    assert rows(rebuilt) == original
    assert snapshot(rebuilt, "toy") == snapshot(store, "toy")
    # the rebuilt store serves the cache: the study replays without a closed loop
    summary = run_study(manifest(), store_path=rebuilt, resume=True, workers=1,
                        progress=False)
    assert summary.n_simulated == 0 and summary.n_from_store == 12


def test_export_appends_only_what_changed_and_a_rerun_changes_nothing(manifest, tmp_path,
                                                                      monkeypatch):
    store, export = tmp_path / "s.sqlite", tmp_path / "s.jsonl"
    interrupted_study(manifest(), store, 5, monkeypatch)
    first = store_export.export_store(store, export)
    assert first["evaluations"] == {"put": 5, "delete": 0}
    before = export.read_bytes()
    mtime = os.stat(export).st_mtime_ns
    assert store_export.export_store(store, export) == {}  # idempotent: file untouched
    assert export.read_bytes() == before and os.stat(export).st_mtime_ns == mtime

    run_study(manifest(), store_path=store, resume=True, workers=1, progress=False)
    second = store_export.export_store(store, export)
    after = export.read_bytes()
    assert after.startswith(before)  # appended, the old lines as they were
    new = lines(export)[len(before.decode().splitlines()):]
    assert sum(r["table"] == "evaluations" for r in new) == 12 - 5
    assert second["evaluations"]["put"] == 7
    # the study row changed (finished): one more line for it, the last one wins
    studies = [r["row"] for r in lines(export)[1:] if r["table"] == "studies"]
    assert [s["status"] for s in studies] == ["running", "finished"]
    rebuilt = tmp_path / "rebuilt.sqlite"
    store_export.import_store(export, rebuilt)
    assert rows(rebuilt) == rows(store)


def test_an_unfinished_study_is_recovered_from_the_export_and_resumed(manifest, tmp_path,
                                                                      monkeypatch):
    reference = tmp_path / "reference.sqlite"
    run_study(manifest(), store_path=reference, workers=1, progress=False)
    store, export = tmp_path / "work" / "s.sqlite", tmp_path / "s.jsonl"
    interrupted_study(manifest(), store, 7, monkeypatch)
    store_export.export_store(store, export)
    clone = tmp_path / "clone" / "s.sqlite"  # a fresh checkout has the export only
    store_export.import_store(export, clone)
    summary = run_study(manifest(), store_path=clone, resume=True, workers=1, progress=False)
    assert summary.n_simulated == 12 - 7
    assert snapshot(clone, "toy") == snapshot(reference, "toy")


def test_import_refuses_an_existing_store_unless_replaced(manifest, tmp_path, capsys):
    store, export = tmp_path / "s.sqlite", tmp_path / "s.jsonl"
    assert main(["optimize", str(manifest()), "--store", str(store), "--quiet"]) == 0
    store_export.export_store(store, export)
    other = tmp_path / "other.sqlite"
    other.write_bytes(b"keep me")
    assert main(["import-store", str(export), str(other)]) == 2
    assert "--replace" in capsys.readouterr().err and other.read_bytes() == b"keep me"
    assert main(["import-store", str(export), str(other), "--replace"]) == 0
    assert rows(other) == rows(store)
    assert files(tmp_path) == ["m.toml", "other.sqlite", "s.jsonl", "s.sqlite"]


def test_a_failed_write_leaves_the_previous_export_whole(manifest, tmp_path, monkeypatch):
    store, export = tmp_path / "s.sqlite", tmp_path / "s.jsonl"
    interrupted_study(manifest(), store, 3, monkeypatch)
    store_export.export_store(store, export)
    before = export.read_bytes()
    run_study(manifest(), store_path=store, resume=True, workers=1, progress=False)

    def broken(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store_export.os, "replace", broken)
    with pytest.raises(StoreError, match="cannot write the export"):
        store_export.export_store(store, export)
    assert export.read_bytes() == before
    assert files(tmp_path) == ["m.toml", "s.jsonl", "s.sqlite"]  # no temporary file left
    monkeypatch.undo()
    assert store_export.export_store(store, export)["evaluations"]["put"] == 12 - 3


def test_a_cut_or_foreign_export_is_one_line_and_exit_2(manifest, tmp_path, capsys):
    store, export = tmp_path / "s.sqlite", tmp_path / "s.jsonl"
    assert main(["optimize", str(manifest()), "--store", str(store), "--quiet"]) == 0
    store_export.export_store(store, export)
    text = export.read_text()
    export.write_text(text + '{"op": "put", "table": "evalu')
    for argv in (["export-store", str(store), str(export)],
                 ["import-store", str(export), str(tmp_path / "n.sqlite")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "cut short" in err and err.count("\n") == 1
    export.write_text('{"something": "else"}\n')
    assert main(["import-store", str(export), str(tmp_path / "n.sqlite")]) == 2
    assert "not a ccdmpc store export" in capsys.readouterr().err
    assert not (tmp_path / "n.sqlite").exists()


def test_the_export_of_one_store_refuses_another(manifest, tmp_path, capsys):
    export = tmp_path / "s.jsonl"
    for name in ("a", "b"):
        assert main(["optimize", str(manifest({"algorithm": {"n_gen": 1}})), "--store",
                     str(tmp_path / f"{name}.sqlite"), "--quiet"]) == 0
    db = sqlite3.connect(tmp_path / "b.sqlite")
    with db:  # two stores made within one second: tell them apart
        db.execute("UPDATE meta SET value = '2000-01-01T00:00:00+00:00' WHERE key = "
                   "'created_at'")
    db.close()
    store_export.export_store(tmp_path / "a.sqlite", export)
    before = export.read_bytes()
    assert main(["export-store", str(tmp_path / "b.sqlite"), str(export)]) == 2
    assert "the export of another store" in capsys.readouterr().err
    assert export.read_bytes() == before
    rebuilt = tmp_path / "rebuilt.sqlite"  # a store rebuilt from the export is the same one
    store_export.import_store(export, rebuilt)
    assert store_export.export_store(rebuilt, export) == {}
