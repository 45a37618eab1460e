"""The study store's SQLite schema, its version, and the names every store module shares.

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
    objective added since, and the first evaluation of an objective module's objective
    adds its column), every metric as JSON (an evaluation over several cycles adds
    ``cycle_weights`` and ``per_cycle``, each cycle's complete figures:
    :mod:`ccdmpc.study.cycle_set`), timings JSON,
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
``reruns``
    Reruns of the designs the tables report (``ccdmpc reruns``) with the plant integrator
    at another tolerance, one row per rerun evaluation key (model version, evaluation
    version, the study's settings with ``rtol``/``atol`` replaced, the design): the stored
    evaluation it reruns (``of_key``), the study whose settings it ran with, ``rtol``,
    ``atol``, versions, settings hash, design JSON, status, reason, every metric as JSON,
    wall time, worker and time. Kept apart from the evaluation cache: a rerun is no
    member of a study. Added to older stores of the same schema version when they are
    opened for writing.
``cross_evaluations``
    The best design of a study run on one drive cycle by itself (``ccdmpc
    cross-evaluate``), at the study's plant tolerance or another: one row per (evaluated
    design ``of_key``, evaluation key of the run), the key made like any evaluation's
    (model version, evaluation version, the study's settings with the one cycle and the
    plant tolerance, the design). Columns: the study, the cycle's name, ``rtol``,
    ``atol``, ``study_tolerance`` (1: the study's own plant settings), ``source`` (where
    the figures come from: ``simulated``, or the table whose row of the same key they
    were copied from), versions, settings hash, design JSON, status, reason, every metric
    as JSON, wall time, worker and time. Added to older stores of the same schema version
    when they are opened for writing.
``figure_runs``
    The re-simulations Figs. 5-6 draw (``ccdmpc reruns``): one row per reported design
    (``of_key``, its stored evaluation), run again with its study's own settings. Columns:
    the study, problem, evaluation version, status, every metric as JSON, the plotted
    series as JSON (times, reference and speed in mph, each chosen state with its name and
    bounds: :class:`ccdmpc.study.figures.RunSeries`), wall time and time. ``make tables``
    draws the figures from them. Added to older stores of the same schema version when they
    are opened for writing.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime

from ccdmpc.objectives import metric_names

SCHEMA_VERSION = 1
BUSY_TIMEOUT_MS = 60_000

SCHEMA = """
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
PROGRESS_SCHEMA = """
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
RERUNS_SCHEMA = """
CREATE TABLE IF NOT EXISTS reruns (
    key TEXT PRIMARY KEY,
    of_key TEXT NOT NULL REFERENCES evaluations(key),
    study TEXT NOT NULL,
    rtol REAL NOT NULL,
    atol REAL NOT NULL,
    problem TEXT NOT NULL,
    model_version TEXT NOT NULL,
    code_version TEXT NOT NULL,
    settings_hash TEXT NOT NULL,
    design TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    reason TEXT NOT NULL,
    metrics TEXT NOT NULL,
    wall_s REAL NOT NULL,
    worker TEXT NOT NULL,
    created_at TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS reruns_by_evaluation ON reruns(of_key);
"""
CROSS_SCHEMA = """
CREATE TABLE IF NOT EXISTS cross_evaluations (
    key TEXT NOT NULL,
    of_key TEXT NOT NULL REFERENCES evaluations(key),
    study TEXT NOT NULL,
    cycle TEXT NOT NULL,
    rtol REAL NOT NULL,
    atol REAL NOT NULL,
    study_tolerance INTEGER NOT NULL,
    source TEXT NOT NULL,
    problem TEXT NOT NULL,
    model_version TEXT NOT NULL,
    code_version TEXT NOT NULL,
    settings_hash TEXT NOT NULL,
    design TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    reason TEXT NOT NULL,
    metrics TEXT NOT NULL,
    wall_s REAL NOT NULL,
    worker TEXT NOT NULL,
    created_at TEXT NOT NULL,
    PRIMARY KEY (of_key, key)
);
CREATE INDEX IF NOT EXISTS cross_evaluations_by_key ON cross_evaluations(key);
"""
FIGURE_RUNS_SCHEMA = """
CREATE TABLE IF NOT EXISTS figure_runs (
    of_key TEXT PRIMARY KEY REFERENCES evaluations(key),
    study TEXT NOT NULL,
    problem TEXT NOT NULL,
    code_version TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    metrics TEXT NOT NULL,
    series TEXT NOT NULL,
    wall_s REAL NOT NULL,
    created_at TEXT NOT NULL
);
"""
#: Columns of a progress record (``Store.record_generation(progress=...)``).
PROGRESS_FIELDS = ("n_generations", "n_evaluations", "n_planned", "n_simulated",
                   "n_from_store", "n_failed", "best_objective", "best_key", "best_value",
                   "elapsed_s", "rate_per_hour", "remaining_s")


def schema_sql() -> str:
    """:data:`SCHEMA` with a REAL column per objective metric."""
    return SCHEMA.replace("{objective_columns}",
                           ", ".join(f"{name} REAL" for name in metric_names()))


class StoreError(ValueError):
    """The store cannot be used as asked (wrong schema, version mismatch, study clash)."""


def now() -> str:
    """UTC time stamp."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def finite_or_none(value):
    """``value`` if it is a finite number, else None (SQL NULL)."""
    return value if isinstance(value, (int, float)) and math.isfinite(value) else None


def package_version() -> str:
    """The installed ccdmpc version (written into a new store's ``meta``)."""
    import ccdmpc

    return ccdmpc.__version__
