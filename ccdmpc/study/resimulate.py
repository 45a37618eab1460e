"""Re-simulation of one design of a stored Pareto front (``ccdmpc explore --resimulate``).

The results layer reads the store and never simulates; this is the study-side half of
``ccdmpc explore``. The design is run again with the settings of its study (the manifest
the study was run from, which must still have the same settings hash as the stored
evaluation), and its trajectories are written like ``ccdmpc simulate`` writes them
(``metrics.json``, ``trajectories.csv``, ``inputs.csv`` and the Fig. 4-style
``trajectories.png``) into ``OUT/resimulated_<index>/``. :func:`manifest_as_run`, the
check that a study's manifest still has the settings of its stored evaluations, serves
every re-simulation of a stored design (``tables --trajectories`` and ``reruns`` too).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from ccdmpc.objectives import TOTALS
from ccdmpc.study.evaluate import composed_problem, evaluate_design
from ccdmpc.study.figures import plot_run
from ccdmpc.study.manifest_tables import ManifestError
from ccdmpc.study.simulate import summary_table
from ccdmpc.study.study_manifest import StudyManifest, load_study_manifest


class ResimulationError(ValueError):
    """A stored design cannot be re-simulated as it ran (bad index, manifest gone or
    changed)."""


@dataclass(frozen=True)
class Resimulation:
    """A checked re-simulation request: which row of a study's front, with which settings.

    ``rows`` are the front's stored evaluation rows (``front.csv`` order) and
    ``objectives`` the study's objectives.
    """

    study: str
    rows: list
    objectives: tuple
    index: int
    manifest: StudyManifest

    @property
    def row(self) -> dict:
        """The stored evaluation row of the front member."""
        return self.rows[self.index]


def prepare(study: str, manifest_path, rows: list, objectives, index_text) -> Resimulation:
    """Check the index and the study's manifest before anything is written.

    Raises
    ------
    ResimulationError
        The index is not a row of ``front.csv``, or the study's manifest cannot be read
        or has other settings than the stored evaluation.
    """
    try:
        index = int(str(index_text))
    except ValueError:
        index = None
    if index is None or not 0 <= index < len(rows):
        raise ResimulationError(f"--resimulate: expected an index of front.csv, 0 to "
                                f"{len(rows) - 1}, got {index_text!r}")
    try:
        manifest = read_study_manifest(study, manifest_path)
        if manifest.cycle_set is not None:
            raise ResimulationError(f"study {study!r} runs several cycles ("
                                    f"{', '.join(manifest.cycle_set.names)}); re-simulate the "
                                    "design with `ccdmpc simulate` and a manifest of its "
                                    "[design] and [run] cycles")
        check_settings(manifest, study, rows[index]["settings_hash"])
    except ResimulationError as exc:
        raise ResimulationError(f"--resimulate: {exc}") from None
    return Resimulation(study, rows, tuple(objectives), index, manifest)


def read_study_manifest(study: str, manifest_path) -> StudyManifest:
    """The manifest ``study`` was run from, read again (raises :class:`ResimulationError`
    if it cannot be read now)."""
    try:
        return load_study_manifest(Path(manifest_path))
    except ManifestError as exc:
        raise ResimulationError(f"the manifest of study {study!r} cannot be read now (run "
                                f"from the folder the study was run from): {exc}") from None


def check_settings(manifest: StudyManifest, study: str, settings_hash: str) -> None:
    """Raise :class:`ResimulationError` unless ``manifest`` has the settings (hash) the
    stored evaluations of ``study`` ran with."""
    if manifest.settings_hash() != settings_hash:
        raise ResimulationError(f"{manifest.path} has other settings than when study "
                                f"{study!r} ran; the stored design cannot be re-simulated as "
                                "it was")


def manifest_as_run(study: str, manifest_path, settings_hash: str) -> StudyManifest:
    """The manifest ``study`` was run from, if it still has the settings of its stored
    evaluations: every re-simulation of a stored design (``explore --resimulate``, ``tables
    --trajectories``, ``reruns``) runs with it.

    Raises
    ------
    ResimulationError
        The manifest cannot be read now, or its settings changed.
    """
    manifest = read_study_manifest(study, manifest_path)
    check_settings(manifest, study, settings_hash)
    return manifest


def _differences(stored: dict, again: dict, names) -> list[str]:
    out = []
    for name in names:
        a, b = stored.get(name), again.get(name)
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            if not math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-15):
                out.append(f"{name}: stored {a:.6g}, now {b:.6g}")
        elif a != b:
            out.append(f"{name}: stored {a}, now {b}")
    return out


def run(plan: Resimulation, out, log=print) -> list[Path]:
    """Re-simulate the design; write its record and trajectory figure; return the paths."""
    m, row = plan.manifest, plan.row
    controller = dataclasses.replace(m.controller, **row["design"]["controller"])
    t_end = m.cycle.duration_s if m.limits.until_s is None else min(m.cycle.duration_s,
                                                                    m.limits.until_s)
    log(f"re-simulating front index {plan.index} (evaluation {row['key'][:12]}) of study "
        f"{plan.study!r}: {m.cycle.name}, {t_end:g} s of simulated time")
    result = evaluate_design(m.problem, row["design"]["plant"], m.cycle, controller, m.plant,
                             m.objectives, m.limits)
    log(summary_table(result, m.objectives.metric_names()))
    folder = result.save(Path(out) / f"resimulated_{plan.index}")
    written = [folder / "metrics.json", folder / "trajectories.csv", folder / "inputs.csv"]
    changed = _differences(row["metrics"], result.metrics,
                           (*plan.objectives, *TOTALS))
    if result.status != row["status"] or changed:
        log(f"note: the re-simulation differs from the stored evaluation (evaluation version "
            f"{row['code_version']} -> now): status {row['status']} -> {result.status}; "
            + "; ".join(changed))
    else:
        log("re-simulated objectives equal the stored ones")
    if result.times_s.size > 1:
        composed = composed_problem(m.problem)
        values = ", ".join(f"{o} = {v:.4g}" for o, v in
                            ((o, result.metrics.get(o, math.nan)) for o in plan.objectives))
        written.append(plot_run(result, composed.spec, folder / "trajectories.png",
                                states=composed.problem.figure_states,
                                title=f"{plan.study}, front index {plan.index}: "
                                      f"{values}"))
    return written
