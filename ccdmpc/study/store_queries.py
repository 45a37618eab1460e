"""Read queries of a study store: the rows every reader and writer of a store asks for.

:class:`StoreQueries` needs only an open ``sqlite3`` connection (``self.db``); the
read-write :class:`ccdmpc.study.store.Store` and the read-only
:class:`ccdmpc.study.reader.StoreReader` both use it. JSON columns come back decoded.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable


class StoreQueries:
    """The read queries of a store over the connection ``db``."""

    db: sqlite3.Connection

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

    def sessions(self, study: str) -> list[dict]:
        """Sessions of a study, oldest first."""
        return self._dicts("SELECT * FROM sessions WHERE study = ? ORDER BY id", (study,))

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

    def tables(self) -> set[str]:
        """Names of the store's tables (older stores lack the tables added since)."""
        return {r[0] for r in self.db.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}

    def reruns(self, of_keys: Iterable[str]) -> list[dict]:
        """Stored reruns of the evaluations ``of_keys``, by evaluation key, then tolerance
        (empty for a store made before the table existed)."""
        if "reruns" not in self.tables():
            return []
        keys = list(dict.fromkeys(of_keys))
        out: list[dict] = []
        for start in range(0, len(keys), 500):
            chunk = keys[start:start + 500]
            out += self._dicts(f"SELECT * FROM reruns WHERE of_key IN "
                               f"({','.join('?' * len(chunk))}) ORDER BY of_key, rtol, atol, "
                               "key", chunk)
        return out

    def figure_runs(self, of_keys: Iterable[str]) -> dict[str, dict]:
        """Stored figure re-simulations of the evaluations ``of_keys``, by evaluation key
        (empty for a store made before the table existed)."""
        if "figure_runs" not in self.tables():
            return {}
        keys = list(dict.fromkeys(of_keys))
        out: dict[str, dict] = {}
        for start in range(0, len(keys), 500):
            chunk = keys[start:start + 500]
            for row in self._dicts(f"SELECT * FROM figure_runs WHERE of_key IN "
                                   f"({','.join('?' * len(chunk))})", chunk):
                out[row["of_key"]] = row
        return out

    def cross_evaluations(self, of_keys: Iterable[str] | None = None) -> list[dict]:
        """Stored cross-evaluation runs of the evaluations ``of_keys`` (None: every one),
        by evaluation key, cycle, tolerance and run key (empty for a store made before
        the table existed)."""
        if "cross_evaluations" not in self.tables():
            return []
        order = " ORDER BY of_key, cycle, rtol, atol, key"
        if of_keys is None:
            return self._dicts("SELECT * FROM cross_evaluations" + order)
        keys = list(dict.fromkeys(of_keys))
        out: list[dict] = []
        for start in range(0, len(keys), 500):
            chunk = keys[start:start + 500]
            out += self._dicts(f"SELECT * FROM cross_evaluations WHERE of_key IN "
                               f"({','.join('?' * len(chunk))})" + order, chunk)
        return out

    def progress(self, study: str) -> list[dict]:
        """Progress records of a study, oldest session and generation first (empty for a
        store made before the table existed)."""
        if "progress" not in self.tables():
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
