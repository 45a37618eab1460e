"""Taking stale evaluation versions out of a store (``ccdmpc prune-store``).

Rows of another evaluation version than the one kept are never used again: a study of
another version cannot be resumed and its evaluations are never served from the cache. They
only make the store, and every committed version of it, larger. :func:`prune_store` deletes

* every study of another evaluation version, with its members, generations, progress
  records and sessions;
* every rerun and every cross-evaluation run of another evaluation version, and every
  one of an evaluation it deletes;
* every evaluation of another version that no remaining study member refers to,

then VACUUMs the file, so it shrinks on disk. An evaluation version is matched in full
(``10+python3.11+numpy...``) or by its declared part alone (``10`` matches every
``10+...``). Export the store afterwards: the export gets a delete line for each row gone
(:mod:`ccdmpc.study.store_export`).
"""

from __future__ import annotations

from pathlib import Path

from ccdmpc.study.reader import StoreReader
from ccdmpc.study.store import Store, StoreError

#: Tables of runs made again of a stored evaluation (``of_key``), by their identity.
RUN_TABLES = (("reruns", ("key",)), ("cross_evaluations", ("of_key", "key")),
              ("figure_runs", ("of_key",)))
#: Tables of a study's own rows, by the column that names the study.
STUDY_TABLES = (("progress", "study"), ("generations", "study"), ("study_members", "study"),
                ("sessions", "study"), ("studies", "name"))


def version_matches(code_version: str, keep: str) -> bool:
    """Whether ``code_version`` is the kept version ``keep`` (in full, or its declared
    part before the first ``+``)."""
    return code_version == keep or code_version.startswith(keep + "+")


def _in(db, table: str, column: str, values: list, dry_run: bool) -> int:
    """Count (and unless ``dry_run`` delete) the rows of ``table`` whose ``column`` is in
    ``values``."""
    n = 0
    for start in range(0, len(values), 500):
        chunk = values[start:start + 500]
        where = f"{column} IN ({', '.join('?' * len(chunk))})"
        n += db.execute(f"SELECT COUNT(*) FROM {table} WHERE {where}", chunk).fetchone()[0]
        if not dry_run:
            db.execute(f"DELETE FROM {table} WHERE {where}", chunk)
    return n


def _rows(db, table: str, identity: tuple[str, ...], rows: list[tuple],
          dry_run: bool) -> int:
    """Count (and unless ``dry_run`` delete) the rows of ``table`` of the identities
    ``rows`` (values of the ``identity`` columns)."""
    if len(identity) == 1:
        return _in(db, table, identity[0], [r[0] for r in rows], dry_run)
    where = " AND ".join(f"{c} = ?" for c in identity)
    if not dry_run:
        db.executemany(f"DELETE FROM {table} WHERE {where}", rows)
    return len(rows)


def prune_store(path, keep: str, dry_run: bool = False) -> dict[str, int]:
    """Delete the rows of ``path`` of other evaluation versions than ``keep``; VACUUM.

    Returns the rows deleted per table (with ``dry_run``: the rows that would be; nothing
    is written).

    Raises
    ------
    StoreError
        The store does not exist or is no ccdmpc store, or ``keep`` is empty.
    """
    path = Path(path)
    if not keep.strip():
        raise StoreError("--keep-version: expected an evaluation version")
    if not path.is_file():
        raise StoreError(f"{path}: store not found")
    store = StoreReader(path) if dry_run else Store.open(path)
    try:
        tables = store.tables()
        if not dry_run:
            store.db.execute("BEGIN IMMEDIATE")
        try:
            counts = _delete(store, tables, keep, dry_run)
            if not dry_run:
                store.db.execute("COMMIT")
        except BaseException:
            if not dry_run:
                store.db.execute("ROLLBACK")
            raise
        if not dry_run and any(counts.values()):
            store.db.execute("VACUUM")
            store.db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    finally:
        store.close()
    return counts


def _delete(store: Store, tables: set[str], keep: str, dry_run: bool) -> dict[str, int]:
    """The deletions of :func:`prune_store` inside its transaction (only counted, with
    ``dry_run``)."""
    db = store.db
    stale_studies = sorted(name for name, version in db.execute(
        "SELECT name, code_version FROM studies") if not version_matches(version, keep))
    dropped = set(stale_studies)
    kept_members = {key for study, key in db.execute("SELECT study, key FROM study_members")
                    if study not in dropped}
    stale = sorted(key for key, version in db.execute(
        "SELECT key, code_version FROM evaluations")
        if not version_matches(version, keep) and key not in kept_members)
    gone = set(stale)
    stale_runs = {table: sorted(tuple(row[:-2]) for row in db.execute(
        f"SELECT {', '.join(identity)}, of_key, code_version FROM {table}")
        if not version_matches(row[-1], keep) or row[-2] in gone)
        for table, identity in RUN_TABLES if table in tables}
    counts = {}
    for table, column in STUDY_TABLES:
        if table in tables:
            counts[table] = _in(db, table, column, stale_studies, dry_run)
    for table, identity in RUN_TABLES:
        if table in stale_runs:
            counts[table] = _rows(db, table, identity, stale_runs[table], dry_run)
    counts["evaluations"] = _in(db, "evaluations", "key", stale, dry_run)
    return counts


def prune_lines(path, keep: str, dry_run: bool = False) -> list[str]:
    """:func:`prune_store` of ``path``, and what it did in lines of text (the counts; the
    file's size before and after, when it shrank); ``keep`` may be ``current``, this
    code's evaluation version."""
    from ccdmpc.study.versions import evaluation_version

    keep = evaluation_version() if keep == "current" else keep
    path = Path(path)
    before = path.stat().st_size if path.is_file() else 0
    counts = prune_store(path, keep, dry_run=dry_run)
    verb = "would delete" if dry_run else "deleted"
    lines = [f"{path}: kept evaluation version {keep}; {verb} "
             + ", ".join(f"{table} {n}" for table, n in counts.items())]
    if not dry_run and any(counts.values()):
        lines.append(f"{path}: {before / 1024:.0f} KiB -> {path.stat().st_size / 1024:.0f} "
                     "KiB (vacuumed)")
    return lines
