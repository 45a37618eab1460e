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

Schema (version :data:`SCHEMA_VERSION`; a store with another version is refused)
-------------------------------------------------------------------------------
``meta(key, value)``
    ``schema_version``, ``created_at``, ``ccdmpc_version``.
``studies``
    One row per study name: problem, algorithm, objectives, the study *definition* (JSON of
    everything that fixes its result: settings hash, algorithm, seed, variables and fixed
    values), model version, evaluation version (column ``code_version``), settings hash,
    the manifest path and text, status (``running``/``finished``), owner (``host:pid``),
    times, and the result JSON.
``evaluations``
    The evaluation cache, one row per evaluation key: problem, model version, evaluation
    version,
    settings hash, design JSON (plant values in the model's declaration order, then the
    controller values), status, failure reason,
    a REAL column per objective metric (:func:`ccdmpc.objectives.metric_names`: J_st, J_sc,
    J_en, J_size, J_tot_m1, J_tot_m4; a store opened for writing gets a column for an
    objective registered since), every metric as JSON, timings JSON,
    wall time, worker, and which study/session simulated it first.
``study_members``
    ``(study, generation, position) -> evaluation key``: every individual pymoo evaluated,
    in population order (a design served from the cache is a member like any other).
``generations``
    Per study and generation: cumulative evaluations, best key and value, the keys of
    pymoo's optimum (the non-dominated front for NSGA-II), elapsed time.
``sessions``
    Each ``ccdmpc optimize`` invocation: pid, host, backend, workers, resumed or not,
    simulated and from-store counts, outcome.
``progress``
    Per study, session and generation, written as each generation finishes: evaluations
    done so far and planned, simulated and served from the store by the session, failed so
    far, the best objective value so far, the session's elapsed time, rate (simulated
    evaluations per hour) and the estimated time left (what ``ccdmpc status`` prints). Added
    to older stores of the same schema version when they are opened for writing.
"""

from __future__ import annotations

import json
import math
import os
import socket
import sqlite3
from collections.abc import Iterable, Mapping
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from ccdmpc.objectives import metric_names

SCHEMA_VERSION = 1
BUSY_TIMEOUT_MS = 60_000

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE studies (
    name TEXT PRIMARY KEY,
    problem TEXT NOT NULL,
    algorithm TEXT NOT NULL,
    objectives TEXT NOT NULL,
    definition TEXT NOT NULL,
    model_version TEXT NOT NULL,
    code_version TEXT NOT NULL,
    settings_hash TEXT NOT NULL,
    manifest_path TEXT NOT NULL,
    manifest_text TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('running', 'finished')),
    owner TEXT,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    finished_at TEXT,
    result TEXT
);
CREATE TABLE evaluations (
    key TEXT PRIMARY KEY,
    problem TEXT NOT NULL,
    model_version TEXT NOT NULL,
    code_version TEXT NOT NULL,
    settings_hash TEXT NOT NULL,
    design TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    reason TEXT NOT NULL,
    {objective_columns},
    metrics TEXT NOT NULL,
    timings TEXT NOT NULL,
    wall_s REAL NOT NULL,
    worker TEXT NOT NULL,
    study TEXT NOT NULL,
    session INTEGER NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE study_members (
    study TEXT NOT NULL REFERENCES studies(name),
    generation INTEGER NOT NULL,
    position INTEGER NOT NULL,
    key TEXT NOT NULL REFERENCES evaluations(key),
    PRIMARY KEY (study, generation, position)
);
CREATE TABLE generations (
    study TEXT NOT NULL REFERENCES studies(name),
    generation INTEGER NOT NULL,
    n_evaluations INTEGER NOT NULL,
    best_key TEXT,
    best_value REAL,
    optimum TEXT NOT NULL,
    elapsed_s REAL NOT NULL,
    finished_at TEXT NOT NULL,
    PRIMARY KEY (study, generation)
);
CREATE TABLE sessions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    study TEXT NOT NULL,
    pid INTEGER NOT NULL,
    host TEXT NOT NULL,
    backend TEXT NOT NULL,
    workers INTEGER NOT NULL,
    resumed INTEGER NOT NULL,
    started_at TEXT NOT NULL,
    ended_at TEXT,
    n_simulated INTEGER NOT NULL DEFAULT 0,
    n_from_store INTEGER NOT NULL DEFAULT 0,
    outcome TEXT
);
CREATE INDEX evaluations_by_study ON evaluations(study);
"""
_PROGRESS_SCHEMA = """
CREATE TABLE IF NOT EXISTS progress (
    study TEXT NOT NULL REFERENCES studies(name),
    session INTEGER NOT NULL,
    generation INTEGER NOT NULL,
    n_generations INTEGER NOT NULL,
    n_evaluations INTEGER NOT NULL,
    n_planned INTEGER NOT NULL,
    n_simulated INTEGER NOT NULL,
    n_from_store INTEGER NOT NULL,
    n_failed INTEGER NOT NULL,
    best_objective TEXT,
    best_key TEXT,
    best_value REAL,
    elapsed_s REAL NOT NULL,
    rate_per_hour REAL,
    remaining_s REAL,
    finished_at TEXT NOT NULL,
    PRIMARY KEY (study, session, generation)
);
"""
#: Columns of a progress record (``Store.record_generation(progress=...)``).
PROGRESS_FIELDS = ("n_generations", "n_evaluations", "n_planned", "n_simulated",
                   "n_from_store", "n_failed", "best_objective", "best_key", "best_value",
                   "elapsed_s", "rate_per_hour", "remaining_s")


def _schema() -> str:
    """:data:`_SCHEMA` with a REAL column per objective metric."""
    return _SCHEMA.replace("{objective_columns}",
                           ", ".join(f"{name} REAL" for name in metric_names()))


class StoreError(ValueError):
    """The store cannot be used as asked (wrong schema, version mismatch, study clash)."""


def now() -> str:
    """UTC time stamp."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def _num(value):
    return value if isinstance(value, (int, float)) and math.isfinite(value) else None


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


class Store:
    """A connection to one store file (see the module docstring)."""

    def __init__(self, path: Path, connection: sqlite3.Connection, readonly: bool) -> None:
        self.path = path
        self.db = connection
        self.readonly = readonly

    # -- opening ----------------------------------------------------------------------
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
            db.executescript("BEGIN IMMEDIATE;" + _PROGRESS_SCHEMA + "COMMIT;")
            store._add_objective_columns()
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
                ("ccdmpc_version", _package_version())))
            schema = _schema().replace("CREATE TABLE ", "CREATE TABLE IF NOT EXISTS ").replace(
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

    def _add_objective_columns(self) -> None:
        """Give ``evaluations`` a column for every objective metric it lacks."""
        have = {r[1] for r in self.db.execute("PRAGMA table_info(evaluations)")}
        missing = [name for name in metric_names() if name not in have]
        if missing:
            with self.transaction():
                have = {r[1] for r in self.db.execute("PRAGMA table_info(evaluations)")}
                for name in missing:
                    if name not in have:  # another process may have added it meanwhile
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

    # -- studies ----------------------------------------------------------------------
    def study(self, name: str) -> dict | None:
        """The study row as a dict (JSON columns decoded), or None."""
        cur = self.db.execute("SELECT * FROM studies WHERE name = ?", (name,))
        row = cur.fetchone()
        if row is None:
            return None
        out = dict(zip([c[0] for c in cur.description], row, strict=True))
        for key in ("objectives", "definition", "result"):
            if out.get(key) is not None:
                out[key] = json.loads(out[key])
        return out

    def study_names(self) -> list[str]:
        """Names of all studies."""
        return [r[0] for r in self.db.execute("SELECT name FROM studies ORDER BY created_at")]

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

    # -- sessions ---------------------------------------------------------------------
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

    def sessions(self, study: str) -> list[dict]:
        """Sessions of a study, oldest first."""
        return self._dicts("SELECT * FROM sessions WHERE study = ? ORDER BY id", (study,))

    # -- evaluations ------------------------------------------------------------------
    def evaluations(self, keys: Iterable[str]) -> dict[str, dict]:
        """Stored evaluations by key (missing keys are absent)."""
        keys = list(dict.fromkeys(keys))
        out: dict[str, dict] = {}
        for start in range(0, len(keys), 500):
            chunk = keys[start:start + 500]
            marks = ",".join("?" * len(chunk))
            for row in self._dicts(f"SELECT * FROM evaluations WHERE key IN ({marks})", chunk):
                out[row["key"]] = row
        return out

    def add_evaluation(self, *, key: str, problem: str, model_version: str, code_version: str,
                       settings_hash: str, design: Mapping, payload: Mapping, study: str,
                       session: int) -> bool:
        """Commit one evaluation and count it for ``session`` (one transaction).

        Returns False if the key was already stored (another run stored it meanwhile).
        """
        metrics = payload.get("metrics") or {}
        timings = {k: v for k, v in metrics.items()
                   if k.endswith("_s") and k != "simulated_s" and isinstance(v, (int, float))}
        columns = metric_names()
        with self.transaction():
            cur = self.db.execute(
                "INSERT INTO evaluations (key, problem, model_version, code_version, "
                f"settings_hash, design, status, reason, {', '.join(columns)}, "
                "metrics, timings, wall_s, worker, study, session, created_at) "
                f"VALUES ({', '.join('?' * (len(columns) + 15))}) "
                "ON CONFLICT(key) DO NOTHING",
                (key, problem, model_version, code_version, settings_hash,
                 json.dumps(design), payload["status"], payload["reason"],
                 *(_num(metrics.get(c)) for c in columns),
                 json.dumps(metrics, sort_keys=True), json.dumps(timings, sort_keys=True),
                 float(payload.get("wall_s", 0.0)), str(payload.get("worker", "")), study,
                 session, now()))
            # counted in the same transaction: a kill cannot store it uncounted
            self.db.execute("UPDATE sessions SET n_simulated = n_simulated + 1 WHERE id = ?",
                            (session,))
            return cur.rowcount == 1

    # -- members and generations ------------------------------------------------------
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
                values = [_num(v) if isinstance(v, float) else v for v in values]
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
                            (study, generation, n_evaluations, best_key, _num(best_value),
                             json.dumps(list(optimum)), elapsed_s, now()))

    def progress(self, study: str) -> list[dict]:
        """Progress records of a study, oldest session and generation first (empty for a
        store made before the table existed)."""
        tables = {r[0] for r in self.db.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "progress" not in tables:
            return []
        return self._dicts("SELECT * FROM progress WHERE study = ? ORDER BY session, "
                           "generation", (study,))

    def first_evaluations(self, study: str) -> list[dict]:
        """The evaluations ``study`` simulated first (not those it took from the store),
        oldest first."""
        return self._dicts("SELECT * FROM evaluations WHERE study = ? ORDER BY created_at",
                           (study,))

    def members(self, study: str) -> list[dict]:
        """Every individual of a study with its evaluation, in (generation, position) order."""
        rows = self._dicts(
            "SELECT m.generation, m.position, e.* FROM study_members m JOIN evaluations e "
            "ON e.key = m.key WHERE m.study = ? ORDER BY m.generation, m.position", (study,))
        return rows

    def generations(self, study: str) -> list[dict]:
        """Generation records of a study."""
        rows = self._dicts("SELECT * FROM generations WHERE study = ? ORDER BY generation",
                           (study,))
        for row in rows:
            row["optimum"] = json.loads(row["optimum"])
        return rows

    def _dicts(self, sql: str, params=()) -> list[dict]:
        cur = self.db.execute(sql, tuple(params))
        names = [c[0] for c in cur.description]
        out = []
        for values in cur.fetchall():
            row = dict(zip(names, values, strict=True))
            for key in ("design", "metrics", "timings"):
                if isinstance(row.get(key), str):
                    row[key] = json.loads(row[key])
            out.append(row)
        return out


def mismatches(existing: Mapping, record: Mapping) -> list[str]:
    """Why a stored study and a new run of it differ (empty: they agree)."""
    problems = []
    labels = {"model_version": "model version",
              "code_version": "evaluation version (EVALUATION_VERSION + numeric dependencies)",
              "settings_hash": "manifest settings (cycle, until_s, controller, plant, "
                               "objectives, limits)"}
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


def _package_version() -> str:
    import ccdmpc

    return ccdmpc.__version__

