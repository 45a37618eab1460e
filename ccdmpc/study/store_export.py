"""A store as text: an appended JSON-lines export, and the store rebuilt from it.

A binary SQLite file under version control keeps every committed version of itself in the
history, so a long study is committed as a binary store once, when it is finished; in
between, :func:`export_store` appends the rows that changed to a text file, whose
versions the history keeps as small deltas, and :func:`import_store` rebuilds the store
from that file (a fresh clone recovers an unfinished study from it, then resumes it).

Format
------
One JSON object a line, keys sorted. The first line is the header
``{"format": "ccdmpc-store-export", "op": "header", "schema_version": 1, "version": 1}``;
every other line is one row of one table:

* ``{"op": "put", "row": {column: value, ...}, "table": NAME}``: the row as stored, every
  column as its SQL value (the JSON columns ``design``, ``metrics``, ... as their stored
  text, so the rebuilt store holds the same values byte for byte);
* ``{"id": {column: value, ...}, "op": "delete", "table": NAME}``: the row of that
  identity is gone from the store (pruned, see :mod:`ccdmpc.study.store_prune`).

A row's identity is its table's primary key (:data:`IDENTITY`). Replaying the lines in
order, the last line of each identity winning, gives the store's rows as they were at the
last export. An export appends only what changed since the last one: rows the file does
not hold yet, rows whose content changed since their last line (a study that finished, a
session that ended), and a delete line for each row gone; an unchanged store appends
nothing and leaves the file as it is. The new file (a copy of the old one plus the new
lines, synced to disk) replaces the old one in one rename, so a killed export leaves the
previous file whole, and the next export appends what that one would have.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
from collections.abc import Iterator
from pathlib import Path

from ccdmpc.study.reader import StoreReader
from ccdmpc.study.store import Store, StoreError
from ccdmpc.study.store_schema import SCHEMA_VERSION

FORMAT = "ccdmpc-store-export"
FORMAT_VERSION = 1
#: Primary key of each exported table, in the order a store is rebuilt (the rows a row
#: refers to come first).
IDENTITY = {
    "meta": ("key",),
    "studies": ("name",),
    "sessions": ("id",),
    "evaluations": ("key",),
    "study_members": ("study", "generation", "position"),
    "generations": ("study", "generation"),
    "progress": ("study", "session", "generation"),
    "reruns": ("key",),
    "cross_evaluations": ("of_key", "key"),
    "figure_runs": ("of_key",),
}


def header() -> dict:
    """The first line of an export."""
    return {"format": FORMAT, "op": "header", "schema_version": SCHEMA_VERSION,
            "version": FORMAT_VERSION}


def line(record: dict) -> str:
    """One export line (sorted keys, no trailing newline)."""
    return json.dumps(record, sort_keys=True)


def _digest(table: str, row: dict) -> bytes:
    return hashlib.blake2b(line({"table": table, "row": row}).encode(), digest_size=16).digest()


def identity(table: str, row: dict) -> tuple:
    """The identity of ``row`` of ``table`` (its primary key values)."""
    return tuple(row[c] for c in IDENTITY[table])


def read_lines(path: Path) -> Iterator[tuple[int, dict]]:
    """``(line number, record)`` of every line after a checked header.

    Raises
    ------
    StoreError
        The file is no export of this schema, or a line is not a whole record.
    """
    with Path(path).open(encoding="utf-8") as handle:
        for number, text in enumerate(handle, start=1):
            where = f"{path}:{number}"
            if not text.endswith("\n"):
                raise StoreError(f"{where}: the last line is cut short (an export is never "
                                 "left so by ccdmpc: restore the file from version control)")
            try:
                record = json.loads(text)
            except json.JSONDecodeError as exc:
                raise StoreError(f"{where}: not a JSON line ({exc.msg})") from None
            if number == 1:
                if not (isinstance(record, dict) and record.get("format") == FORMAT):
                    raise StoreError(f"{where}: not a ccdmpc store export")
                if record.get("schema_version") != SCHEMA_VERSION or record.get(
                        "version") != FORMAT_VERSION:
                    raise StoreError(f"{where}: export of store schema "
                                     f"{record.get('schema_version')}, format "
                                     f"{record.get('version')}; this ccdmpc reads schema "
                                     f"{SCHEMA_VERSION}, format {FORMAT_VERSION}")
                continue
            if not (isinstance(record, dict) and record.get("table") in IDENTITY
                    and record.get("op") in ("put", "delete")):
                raise StoreError(f"{where}: expected a put or delete line of one of the "
                                 f"tables {list(IDENTITY)}")
            yield number, record


def replay(path: Path) -> dict[str, dict[tuple, dict]]:
    """``{table: {identity: row}}``: the rows the export ends with."""
    state: dict[str, dict[tuple, dict]] = {table: {} for table in IDENTITY}
    for number, record in read_lines(path):
        table = record["table"]
        try:
            if record["op"] == "put":
                state[table][identity(table, record["row"])] = record["row"]
            else:
                state[table].pop(identity(table, record["id"]), None)
        except (KeyError, TypeError):
            raise StoreError(f"{path}:{number}: a {record['op']} line of {table} without "
                             f"its identity {list(IDENTITY[table])}") from None
    return state


def store_rows(db: sqlite3.Connection) -> dict[str, list[dict]]:
    """Every row of every exported table the store has, as stored, in identity order."""
    present = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    out = {}
    for table, columns in IDENTITY.items():
        if table not in present:
            continue
        cur = db.execute(f"SELECT * FROM {table} ORDER BY {', '.join(columns)}")
        names = [c[0] for c in cur.description]
        out[table] = [dict(zip(names, values, strict=True)) for values in cur.fetchall()]
    return out


def _snapshot(store_path: Path) -> dict[str, list[dict]]:
    """The store's rows in one read transaction (a consistent picture of a running study)."""
    store = StoreReader(store_path)
    try:
        store.db.execute("BEGIN")
        try:
            return store_rows(store.db)
        finally:
            store.db.execute("COMMIT")
    finally:
        store.close()


def changes(rows: dict[str, list[dict]], exported: dict[str, dict[tuple, dict]]
            ) -> list[dict]:
    """The records that bring an export ending with ``exported`` to the store's ``rows``:
    per table (in :data:`IDENTITY` order) the deletes, then the new or changed rows."""
    out = []
    for table in IDENTITY:
        old = {key: _digest(table, row) for key, row in exported.get(table, {}).items()}
        current = rows.get(table, [])
        here = {identity(table, row) for row in current}
        out += [{"id": dict(zip(IDENTITY[table], key, strict=True)), "op": "delete",
                 "table": table} for key in sorted(old) if key not in here]
        out += [{"op": "put", "row": row, "table": table} for row in current
                if old.get(identity(table, row)) != _digest(table, row)]
    return out


def _write_atomically(path: Path, keep_old: bool, lines: list[str]) -> None:
    """``path`` becomes its old content (if ``keep_old``) + ``lines``, in one rename."""
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        with tmp.open("wb") as out:
            if keep_old:
                with path.open("rb") as old:
                    while chunk := old.read(1 << 20):
                        out.write(chunk)
            out.write("".join(text + "\n" for text in lines).encode("utf-8"))
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def _check_same_store(rows: dict, exported: dict, store_path: Path, out_path: Path) -> None:
    """Refuse to append one store's rows to the export of another (their creation times
    differ; a store rebuilt by :func:`import_store` keeps the exported one)."""
    def created(meta_rows):
        return next((r["value"] for r in meta_rows if r["key"] == "created_at"), None)

    ours, theirs = created(rows.get("meta", [])), created(exported.get("meta", {}).values())
    if theirs is not None and ours != theirs:
        raise StoreError(f"{out_path}: the export of another store (created {theirs}; "
                         f"{store_path} was created {ours}); export to a new file")


def export_store(store_path, out_path) -> dict[str, dict[str, int]]:
    """Append to ``out_path`` the rows of ``store_path`` that changed since its last export.

    Returns ``{table: {"put": n, "delete": n}}`` of the lines appended (empty: the export
    was up to date and is left untouched).

    Raises
    ------
    StoreError
        The store cannot be read, or ``out_path`` exists and is no export of this schema
        or the export of another store.
    """
    store_path, out_path = Path(store_path), Path(out_path)
    exists = out_path.is_file()
    exported = replay(out_path) if exists else {}
    rows = _snapshot(store_path)
    _check_same_store(rows, exported, store_path, out_path)
    records = changes(rows, exported)
    if not records:
        return {}
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        _write_atomically(out_path, exists,
                          ([] if exists else [line(header())]) + [line(r) for r in records])
    except OSError as exc:
        raise StoreError(f"{out_path}: cannot write the export ({exc.strerror})") from None
    summary: dict[str, dict[str, int]] = {}
    for r in records:
        counts = summary.setdefault(r["table"], {"put": 0, "delete": 0})
        counts[r["op"]] += 1
    return summary


def summary_line(summary: dict[str, dict[str, int]], store_path, out_path) -> str:
    """What :func:`export_store` of ``store_path`` appended to ``out_path`` (its
    ``summary``), in one line."""
    if not summary:
        return f"{out_path} is up to date with {store_path}"
    parts = [f"{table} " + ", ".join(([str(n["put"])] if n["put"] else [])
                                     + ([f"{n['delete']} deleted"] if n["delete"] else []))
             for table, n in summary.items()]
    total = sum(n["put"] + n["delete"] for n in summary.values())
    return f"appended {total} lines to {out_path}: " + ", ".join(parts)


def _insert(db: sqlite3.Connection, table: str, rows: list[dict], where: Path) -> None:
    have = [r[1] for r in db.execute(f"PRAGMA table_info({table})")]
    for row in rows:
        unknown = sorted(set(row) - set(have))
        if unknown:
            raise StoreError(f"{where}: table {table} of this ccdmpc has no column "
                             f"{', '.join(unknown)}")
        names = list(row)
        db.execute(f"INSERT OR REPLACE INTO {table} ({', '.join(names)}) VALUES "
                   f"({', '.join('?' * len(names))})", [row[n] for n in names])


def import_store(export_path, store_path, replace: bool = False) -> dict[str, int]:
    """Build the store ``store_path`` from the export ``export_path``; returns the rows per
    table.

    The store is built beside its path and renamed into place when complete. An existing
    store is refused unless ``replace`` (its rows are then those of the export alone).

    Raises
    ------
    StoreError
        Bad export, an existing store without ``replace``, a store in use (its WAL file
        is there), or rows that do not fit this schema.
    """
    export_path, store_path = Path(export_path), Path(store_path)
    if not export_path.is_file():
        raise StoreError(f"{export_path}: export not found")
    if store_path.exists() and not replace:
        raise StoreError(f"{store_path}: the store exists; pass --replace to build it anew "
                         "from the export, or import into another path")
    wal = store_path.with_name(store_path.name + "-wal")
    if wal.exists() and wal.stat().st_size > 0:
        raise StoreError(f"{store_path}: the store is in use or was not closed ({wal} "
                         "exists); stop what uses it first")
    state = replay(export_path)
    tmp = store_path.with_name(f"{store_path.name}.import-{os.getpid()}")
    for leftover in (tmp, tmp.with_name(tmp.name + "-wal"), tmp.with_name(tmp.name + "-shm")):
        leftover.unlink(missing_ok=True)
    try:
        Store.open(tmp).close()  # the schema, as a new store has it
        db = sqlite3.connect(tmp, isolation_level=None)
        try:
            db.execute("PRAGMA foreign_keys = ON")
            db.execute("BEGIN IMMEDIATE")
            try:
                for table in IDENTITY:
                    rows = [state[table][k] for k in sorted(state[table])]
                    _insert(db, table, rows, export_path)
                db.execute("COMMIT")
            except BaseException:
                db.execute("ROLLBACK")
                raise
            db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        except sqlite3.Error as exc:
            raise StoreError(f"{export_path}: its rows do not make a store ({exc})") from None
        finally:
            db.close()
        os.replace(tmp, store_path)
        for suffix in ("-wal", "-shm"):
            store_path.with_name(store_path.name + suffix).unlink(missing_ok=True)
    finally:
        for leftover in (tmp, tmp.with_name(tmp.name + "-wal"),
                         tmp.with_name(tmp.name + "-shm")):
            leftover.unlink(missing_ok=True)
    return {table: len(rows) for table, rows in state.items()}
