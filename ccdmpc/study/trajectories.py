"""Re-simulation of the best stored designs (``ccdmpc tables --trajectories``).

The results layer reads stores and never simulates; this is the study-side half of
``ccdmpc tables``: the four designs of :func:`ccdmpc.study.reader.best_designs` are run again
with the settings of their study, and every state's trajectory written as CSV. Figs. 5-6
are drawn by ``ccdmpc tables`` from the re-simulations ``ccdmpc reruns`` stores
(:mod:`ccdmpc.study.figure_runs`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ccdmpc.objectives import MINIMIZED_TOTAL
from ccdmpc.study.evaluate import evaluate_design
from ccdmpc.study.reader import best_designs, read_studies
from ccdmpc.study.resimulate import ResimulationError, manifest_as_run


def write_trajectories(store_path, out, names: dict | None = None, log=print) -> list[Path]:
    """Re-simulate the four designs with their study's settings; their CSVs.

    Writes ``out/trajectories/<design>/{metrics.json,trajectories.csv,inputs.csv}``. A design
    whose study manifest is gone, has other settings now or runs several cycles is skipped
    with a message.
    """
    out = Path(out)
    studies = read_studies(store_path, names)
    designs = best_designs(studies)
    written = []
    for role, row in designs.items():
        if row is None:
            continue
        record = studies["plant_only" if role == "initial" else role].record
        try:
            manifest = manifest_as_run(record["name"], record["manifest_path"],
                                       row["settings_hash"])
        except ResimulationError as exc:
            log(f"skipped {role}: {exc}")
            continue
        if manifest.cycle_set is not None:
            log(f"skipped {role}: its study runs several cycles (re-simulate it with "
                "`ccdmpc simulate`)")
            continue
        controller = dataclasses.replace(manifest.controller, **row["design"]["controller"])
        result = evaluate_design(manifest.problem, row["design"]["plant"], manifest.cycle,
                                 controller, manifest.plant, manifest.objectives,
                                 manifest.limits)
        stored = row["metrics"].get(MINIMIZED_TOTAL)
        again = result.metrics.get(MINIMIZED_TOTAL)
        if stored != again:
            log(f"note: {role} re-simulated {MINIMIZED_TOTAL} = {again} differs from the stored "
                f"{stored} (evaluation version {record['code_version']} -> now)")
        written.append(result.save(out / "trajectories" / role) / "trajectories.csv")
    return written
