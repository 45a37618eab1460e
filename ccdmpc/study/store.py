"""The study store: one embedded SQLite file (stdlib ``sqlite3``, WAL journal).

Who writes
----------
Only the process that runs ``ccdmpc optimize`` (the parent) writes. Worker processes and
Dask workers compute and return plain results; the parent commits each evaluation in its
own transaction the moment it arrives, so a ``kill -9`` loses at most the evaluations
that were still running. Several parents (studies run at the same time against one
store) are safe too: WAL lets readers work during a write, writes take the lock up front
(``BEGIN IMMEDIATE``) and wait for each other (busy timeout), and the cache rows are
content-addressed (same key, same numbers), so a race can only store a row once.

The tables are described in :mod:`ccdmpc.study.store_schema`; the read queries are
:class:`ccdmpc.study.store_queries.StoreQueries`; the rows of runs made again of stored
evaluations are written by :class:`ccdmpc.study.store_runs.StoreRuns`.
"""

from __future__ import annotations

import json
import os
import socket
import sqlite3
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

from ccdmpc.objectives import metric_names
from ccdmpc.objectives.objective import NAME
from ccdmpc.study.store_queries import StoreQueries
from ccdmpc.study.store_runs import StoreRuns
from ccdmpc.study.store_schema import (
    BUSY_TIMEOUT_MS,
    CROSS_SCHEMA,
    FIGURE_RUNS_SCHEMA,
    PROGRESS_FIELDS,
    PROGRESS_SCHEMA,
    RERUNS_SCHEMA,
    SCHEMA_VERSION,
    StoreError,
    finite_or_none,
    now,
    package_version,
    schema_sql,
)

__all__ = ["SCHEMA_VERSION", "Store", "StoreError", "mismatches", "owner_id", "process_alive"]


def process_alive(pid: int) -> bool:
    """True if process ``pid`` exists on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def owner_id() -> str:
    """``host:pid`` of this process."""
    return f"{socket.gethostname()}:{os.getpid()}"


class Store(StoreQueries, StoreRuns):
    """A connection to one store file (see the module docstring)."""

    def __init__(self, path: Path, connection: sqlite3.Connection, readonly: bool) -> None:
        self.path = path
        self.db = connection
        self.readonly = readonly

    @classmethod
    def open(cls, path: str | Path) -> Store:
        """Open (creating it if needed) a store for writing."""
        path = Path(path)
        if path.exists() and not path.is_file():
            raise StoreError(f"{path}: store path is not a file")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            db = sqlite3.connect(path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None)
        except (OSError, sqlite3.Error) as exc:
            raise StoreError(f"{path}: cannot open store ({exc})") from None
        store = cls(path, db, readonly=False)
        try:
            db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            store._check_schema(create=True)
            db.executescript("BEGIN IMMEDIATE;" + PROGRESS_SCHEMA + RERUNS_SCHEMA + CROSS_SCHEMA
                            + FIGURE_RUNS_SCHEMA + "COMMIT;")
            store.add_objective_columns(metric_names())
            db.execute("PRAGMA journal_mode = WAL")
            db.execute("PRAGMA synchronous = FULL")
            db.execute("PRAGMA foreign_keys = ON")
        except sqlite3.DatabaseError as exc:
            db.close()
            raise StoreError(f"{path}: not a ccdmpc store ({exc})") from None
        except StoreError:
            db.close()
            raise
        return store

    @classmethod
    def open_readonly(cls, path: str | Path) -> Store:
        """Open an existing store for reading (nothing is created or written)."""
        path = Path(path)
        if not path.is_file():
            raise StoreError(f"{path}: store not found")
        try:
            db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True,
                                 timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None)
            db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            store = cls(path, db, readonly=True)
            store._check_schema(create=False)
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{path}: not a ccdmpc store ({exc})") from None
        return store

    def _check_schema(self, create: bool) -> None:
        tables = {r[0] for r in self.db.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not tables:
            if not create:
                raise StoreError(f"{self.path}: empty file, not a ccdmpc store")
            # one script, one transaction; IF NOT EXISTS / OR IGNORE make a race between
            # two processes creating the same store harmless
            meta = "".join(f"INSERT OR IGNORE INTO meta VALUES ('{k}', '{v}');" for k, v in (
                ("schema_version", SCHEMA_VERSION), ("created_at", now()),
                ("ccdmpc_version", package_version())))
            schema = schema_sql().replace("CREATE TABLE ", "CREATE TABLE IF NOT EXISTS ").replace(
                "CREATE INDEX ", "CREATE INDEX IF NOT EXISTS ")
            self.db.executescript("BEGIN IMMEDIATE;" + schema + meta + "COMMIT;")
            tables = {"meta"}
        if "meta" not in tables:
            raise StoreError(f"{self.path}: not a ccdmpc store (no meta table)")
        row = self.db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        found = row[0] if row else "none"
        if found != str(SCHEMA_VERSION):
            raise StoreError(f"{self.path}: store schema version {found}, this ccdmpc uses "
                             f"{SCHEMA_VERSION}; stores are never mixed: use another --store")

    def add_objective_columns(self, names: Sequence[str]) -> None:
        """Give ``evaluations`` a REAL column for each objective metric of ``names`` it
        lacks (a declared objective's, or one added to ccdmpc since the store was made)."""
        bad = [n for n in names if not NAME.fullmatch(n)]
        if bad:
            raise StoreError(f"{self.path}: {bad[0]!r} is no objective name (J_<short name>)")
        have = {r[1].lower() for r in self.db.execute("PRAGMA table_info(evaluations)")}
        missing = [name for name in names if name.lower() not in have]
        if missing:
            with self.transaction():
                have = {r[1].lower() for r in self.db.execute(
                    "PRAGMA table_info(evaluations)")}
                for name in missing:
                    if name.lower() not in have:  # another process may have added it
                        self.db.execute(f"ALTER TABLE evaluations ADD COLUMN {name} REAL")

    def close(self) -> None:
        """Close the connection."""
        self.db.close()

    @contextmanager
    def transaction(self):
        """``BEGIN IMMEDIATE`` ... ``COMMIT`` (rollback on error)."""
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield self.db
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        self.db.execute("COMMIT")

    def begin_study(self, record: Mapping, resume: bool) -> bool:
        """Create the study, or check that it may be resumed; returns True if it existed.

        ``record`` has name, problem, algorithm, objectives, definition, model_version,
        code_version, settings_hash, manifest_path, manifest_text.
        """
        name = record["name"]
        me = owner_id()
        with self.transaction():
            existing = self.study(name)
            if existing is None:
                stamp = now()
                self.db.execute(
                    "INSERT INTO studies (name, problem, algorithm, objectives, definition, "
                    "model_version, code_version, settings_hash, manifest_path, manifest_text, "
                    "status, owner, created_at, updated_at) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'running', ?, ?, ?)",
                    (name, record["problem"], record["algorithm"],
                     json.dumps(record["objectives"]), json.dumps(record["definition"],
                                                                  sort_keys=True),
                     record["model_version"], record["code_version"], record["settings_hash"],
                     str(record["manifest_path"]), record["manifest_text"], me, stamp, stamp))
                return False
            if not resume:
                raise StoreError(f"{self.path}: study {name!r} already exists ("
                                 f"{existing['status']}); pass --resume to continue it, or use "
                                 "another --store or study name")
            problems = mismatches(existing, record)
            if problems:
                raise StoreError(f"{self.path}: cannot resume study {name!r}: "
                                 + "; ".join(problems) + " - results are never mixed: use "
                                 "another --store or study name")
            owner = existing.get("owner") or ""
            host, _, pid = owner.rpartition(":")
            if (existing["status"] == "running" and owner != me and host == socket.gethostname()
                    and pid.isdigit() and process_alive(int(pid))):
                raise StoreError(f"{self.path}: study {name!r} is being run by process {pid}")
            self.db.execute("UPDATE studies SET owner = ?, updated_at = ? WHERE name = ?",
                            (me, now(), name))
        return True

    def finish_study(self, name: str, result: Mapping) -> None:
        """Mark the study finished with its result."""
        with self.transaction():
            stamp = now()
            self.db.execute("UPDATE studies SET status = 'finished', result = ?, "
                            "finished_at = ?, updated_at = ?, owner = NULL WHERE name = ?",
                            (json.dumps(result, sort_keys=True), stamp, stamp, name))

    def release_study(self, name: str) -> None:
        """Clear the owner of an unfinished study (the run stopped)."""
        with self.transaction():
            self.db.execute("UPDATE studies SET owner = NULL, updated_at = ? WHERE name = ? "
                            "AND owner = ?", (now(), name, owner_id()))

    def start_session(self, study: str, backend: str, workers: int, resumed: bool) -> int:
        """Record one invocation; returns its id."""
        with self.transaction():
            cur = self.db.execute(
                "INSERT INTO sessions (study, pid, host, backend, workers, resumed, started_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)",
                (study, os.getpid(), socket.gethostname(), backend, workers, int(resumed),
                 now()))
            return int(cur.lastrowid)

    def count_session(self, session: int, simulated: int = 0, from_store: int = 0) -> None:
        """Add to the session's counters (own transaction)."""
        with self.transaction():
            self.db.execute("UPDATE sessions SET n_simulated = n_simulated + ?, "
                            "n_from_store = n_from_store + ? WHERE id = ?",
                            (simulated, from_store, session))

    def end_session(self, session: int, outcome: str) -> None:
        """Close the session record."""
        with self.transaction():
            self.db.execute("UPDATE sessions SET ended_at = ?, outcome = ? WHERE id = ?",
                            (now(), outcome, session))

    def add_evaluation(self, *, key: str, problem: str, model_version: str, code_version: str,
                       settings_hash: str, design: Mapping, payload: Mapping, study: str,
                       session: int, objectives: Sequence[str] = ()) -> bool:
        """Commit one evaluation and count it for ``session`` (one transaction).

        ``objectives`` are the run's objective names; a declared one (not of
        :func:`ccdmpc.objectives.metric_names`) gets its column too. Returns False if the
        key was already stored (another run stored it meanwhile).
        """
        metrics = payload.get("metrics") or {}
        timings = {k: v for k, v in metrics.items()
                   if k.endswith("_s") and k != "simulated_s" and isinstance(v, (int, float))}
        columns = metric_names()
        declared = tuple(n for n in objectives if n not in columns)
        if declared:
            self.add_objective_columns(declared)
            columns = (*columns, *declared)
        with self.transaction():
            cur = self.db.execute(
                "INSERT INTO evaluations (key, problem, model_version, code_version, "
                f"settings_hash, design, status, reason, {', '.join(columns)}, "
                "metrics, timings, wall_s, worker, study, session, created_at) "
                f"VALUES ({', '.join('?' * (len(columns) + 15))}) "
                "ON CONFLICT(key) DO NOTHING",
                (key, problem, model_version, code_version, settings_hash,
                 json.dumps(design), payload["status"], payload["reason"],
                 *(finite_or_none(metrics.get(c)) for c in columns),
                 json.dumps(metrics, sort_keys=True), json.dumps(timings, sort_keys=True),
                 float(payload.get("wall_s", 0.0)), str(payload.get("worker", "")), study,
                 session, now()))
            # counted in the same transaction: a kill cannot store it uncounted
            self.db.execute("UPDATE sessions SET n_simulated = n_simulated + 1 WHERE id = ?",
                            (session,))
            return cur.rowcount == 1

    def add_members(self, study: str, generation: int, keys: list[str]) -> None:
        """Record a generation's individuals in population order (a replay must agree)."""
        with self.transaction():
            old = dict(self.db.execute(
                "SELECT position, key FROM study_members WHERE study = ? AND generation = ?",
                (study, generation)).fetchall())
            for position, key in enumerate(keys):
                if position in old:
                    if old[position] != key:
                        raise StoreError(
                            f"{self.path}: study {study!r} generation {generation} position "
                            f"{position}: the replayed run evaluates another design than the "
                            "stored one (the optimizer is not deterministic?) - not mixing")
                    continue
                self.db.execute("INSERT INTO study_members VALUES (?, ?, ?, ?)",
                                (study, generation, position, key))

    def record_generation(self, study: str, generation: int, n_evaluations: int,
                          best_key: str | None, best_value: float | None,
                          optimum: list[str], elapsed_s: float, session: int | None = None,
                          progress: Mapping | None = None) -> None:
        """Record a finished generation (a replayed generation keeps its first record) and,
        with ``session`` and ``progress`` (the :data:`PROGRESS_FIELDS`), this session's
        progress at its end (one transaction)."""
        with self.transaction():
            if progress is not None and session is not None:
                values = [progress.get(k) for k in PROGRESS_FIELDS]
                values = [finite_or_none(v) if isinstance(v, float) else v for v in values]
                self.db.execute(
                    f"INSERT OR REPLACE INTO progress (study, session, generation, "
                    f"{', '.join(PROGRESS_FIELDS)}, finished_at) VALUES "
                    f"({', '.join('?' * (len(PROGRESS_FIELDS) + 4))})",
                    (study, session, generation, *values, now()))
            old = self.db.execute("SELECT best_key, optimum FROM generations WHERE study = ? "
                                  "AND generation = ?", (study, generation)).fetchone()
            if old is not None:
                if old[0] != best_key or json.loads(old[1]) != list(optimum):
                    raise StoreError(f"{self.path}: study {study!r} generation {generation}: "
                                     "the replayed optimum differs from the stored one")
                return
            self.db.execute("INSERT INTO generations VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                            (study, generation, n_evaluations, best_key, finite_or_none(best_value),
                             json.dumps(list(optimum)), elapsed_s, now()))


def mismatches(existing: Mapping, record: Mapping) -> list[str]:
    """Why a stored study and a new run of it differ (empty: they agree)."""
    problems = []
    labels = {"model_version": "model version",
              "code_version": "evaluation version (EVALUATION_VERSION + numeric dependencies)",
              "settings_hash": "manifest settings (cycle or cycles and weights, until_s, "
                               "controller, plant, objectives, limits)"}
    for key, label in labels.items():
        if existing[key] != record[key]:
            old, new = ((existing[key][:16], record[key][:16]) if key != "code_version"
                        else (existing[key], record[key]))
            problems.append(f"{label} changed ({old} -> {new})")
    old, new = existing["definition"], record["definition"]
    for key in sorted(set(old) | set(new)):
        if key == "settings_hash":
            continue
        if old.get(key) != new.get(key):
            problems.append(f"{key} changed ({json.dumps(old.get(key))} -> "
                            f"{json.dumps(new.get(key))})")
    return problems
