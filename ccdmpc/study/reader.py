"""Reading a study store without writing it: what the results layer may know of a store.

:class:`StoreReader` opens a store read-only (like OpenMDAO's ``CaseReader``) and hands
out plain rows; :class:`StoredStudy` is what reports need from one study (its record, its
members, the objectives and weights it was run with, its best design). :func:`best_designs`
picks the four designs of the co-design comparison (Sec. VI):

* **initial** - best design of generation 1 of the plant-only study;
* **plant_only**, **sequential**, **simultaneous** - best design of each study.

"Best" is the lowest value of the metric that ranks the study's designs
(:func:`ccdmpc.objectives.minimized_objective`: its objective, or ``J_tot_m4`` for a study
over several objectives).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from ccdmpc.objectives import objective_set
from ccdmpc.study.best_design import best_design
from ccdmpc.study.store import Store
from ccdmpc.study.store_queries import StoreQueries

#: The studies of a co-design comparison, by role (CLI options name them).
ROLES = ("plant_only", "sequential", "simultaneous", "pareto", "pareto_2obj")
#: The designs compared, by role.
DESIGNS = ("initial", "plant_only", "sequential", "simultaneous")
#: How tables and figures name each design.
TITLES = {"initial": "Initial design", "plant_only": "Optimized plant",
          "sequential": "Sequential CCD-MPC", "simultaneous": "Simultaneous CCD-MPC"}


class StoreReader(StoreQueries):
    """A read-only connection to a store file (raises :class:`StoreError` if it is none).

    Use as a context manager, or call :meth:`close`. The queries are those of
    :class:`~ccdmpc.study.store_queries.StoreQueries`.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._store = Store.open_readonly(path)
        self.db = self._store.db

    def __enter__(self) -> StoreReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection."""
        self._store.close()

    def stored_study(self, name: str) -> StoredStudy:
        """What reports need of study ``name`` (which may be absent)."""
        return StoredStudy(self, name)


class StoredStudy:
    """What reports need from one stored study (``exists`` is False for an absent one)."""

    def __init__(self, reader: StoreReader, name: str) -> None:
        self.name = name
        self.record = reader.study(name)
        self.members = reader.members(name) if self.record else []
        self.generations = reader.generations(name) if self.record else []
        self.objectives = self.record["objectives"] if self.record else []
        table = {}
        if self.record:
            try:
                table = tomllib.loads(self.record["manifest_text"]).get("objectives", {})
            except tomllib.TOMLDecodeError:
                table = {}
        # the paper's objectives: reports import no objective module
        self.weights = {o.name: float(table.get(o.weight_key, o.default_weight))
                        for o in objective_set()}

    @property
    def exists(self) -> bool:
        return self.record is not None

    def best(self, generation: int | None = None) -> dict | None:
        """Lowest minimized objective among ok members (of one generation if given)."""
        if not self.exists:
            return None
        best = best_design((r for r in self.members
                            if generation is None or r["generation"] == generation),
                           self.objectives)
        if best is not None:
            first = min(r["generation"] for r in self.members if r["key"] == best["key"])
            best = {**best, "first_generation": first}
        return best

    def unique_ok(self) -> list[dict]:
        """Successful evaluations of the study, each once."""
        seen, out = set(), []
        for row in self.members:
            if row["status"] == "ok" and row["key"] not in seen:
                seen.add(row["key"])
                out.append(row)
        return out


def read_studies(store_path, names: dict | None = None) -> dict[str, StoredStudy]:
    """The studies of every role (``names`` maps a role to another study name)."""
    names = {role: role for role in ROLES} | {k: v for k, v in (names or {}).items() if v}
    with StoreReader(store_path) as reader:
        return {role: reader.stored_study(names[role]) for role in ROLES}


def best_designs(studies: dict[str, StoredStudy]) -> dict[str, dict | None]:
    """The best stored row of each design role (None where its study is absent)."""
    plant = studies["plant_only"]
    return {"initial": plant.best(generation=1), "plant_only": plant.best(),
            "sequential": studies["sequential"].best(),
            "simultaneous": studies["simultaneous"].best()}
