"""The SQLite store under concurrent writers and readers, and its refusals."""

import multiprocessing
import sqlite3
import subprocess
import sys
import time

import pytest
from study_helpers import hammer_store, snapshot

from ccdmpc.study.store import SCHEMA_VERSION, Store, StoreError


def test_concurrent_writers_and_a_reader_lose_nothing(tmp_path):
    store_path = tmp_path / "concurrent.sqlite"
    Store.open(store_path).close()
    n, shared, writers = 150, 40, 3
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(writers) as pool:
        pending = pool.starmap_async(hammer_store, [(str(store_path), w, n, shared)
                                                    for w in range(writers)])
        reads = 0
        reader = Store.open_readonly(store_path)
        while not pending.ready():  # read while they write (WAL: readers never block)
            reader.db.execute("SELECT COUNT(*) FROM evaluations").fetchone()
            reads += 1
            time.sleep(0.005)
        reader.close()
        inserted = pending.get(timeout=900)
    assert reads > 0
    assert sum(inserted) == shared + writers * (n - shared)  # each shared key once
    db = sqlite3.connect(store_path)
    assert db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0] == sum(inserted)
    assert db.execute("SELECT SUM(n_simulated) FROM sessions").fetchone()[0] == writers * n
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0] == str(
        SCHEMA_VERSION)
    db.close()


def test_two_studies_run_at_once_on_one_store(manifest, tmp_path):
    """Same settings, so both race for the same cache keys; both finish, same answers."""
    store = tmp_path / "shared.sqlite"
    paths = [manifest({"study": {"name": name}}, name=f"{name}.toml") for name in ("p", "q")]
    procs = [subprocess.Popen([sys.executable, "-m", "ccdmpc.cli", "optimize", str(p),
                               "--store", str(store), "--quiet"], cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for p in paths]
    for proc in procs:
        _, err = proc.communicate(timeout=1200)
        assert proc.returncode == 0, err
    a, b = snapshot(store, "p"), snapshot(store, "q")
    assert a["members"] == b["members"] and a["generations"] == b["generations"]
    db = sqlite3.connect(store)
    unique = db.execute("SELECT COUNT(DISTINCT key) FROM study_members").fetchone()[0]
    stored = db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    db.close()
    assert stored == unique


def test_read_only_open_creates_nothing(tmp_path):
    with pytest.raises(StoreError, match="store not found"):
        Store.open_readonly(tmp_path / "none.sqlite")
    assert not (tmp_path / "none.sqlite").exists()
    empty = tmp_path / "empty.sqlite"
    sqlite3.connect(empty).close()
    with pytest.raises(StoreError, match="not a ccdmpc store"):
        Store.open_readonly(empty)
