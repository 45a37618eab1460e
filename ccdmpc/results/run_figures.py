"""Figs. 5-6 from the store: the best designs' trajectories, overlaid two by two.

Fig. 5 is the best initial design against the optimized plant, Fig. 6 the optimized plant
against simultaneous co-design. Each is drawn from the re-simulations ``ccdmpc reruns``
stored in the ``figure_runs`` table (:mod:`ccdmpc.study.figure_runs`); this module only
reads them. Beside each PNG, a CSV holds the data it plots: one row per design and time,
with the reference and the speed in mph and each state shown.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from ccdmpc.study.figures import RunSeries, plot_series
from ccdmpc.study.reader import TITLES, StoreReader, best_designs

#: (the two design roles, the file stem, the title) of each figure.
FIGURES = ((("initial", "plant_only"), "fig5_initial_vs_plant",
            "Best initial design and optimized plant (Fig. 5)"),
           (("plant_only", "simultaneous"), "fig6_plant_vs_simultaneous",
            "Optimized plant and simultaneous CCD (Fig. 6)"))


def stored_series(store_path, studies: dict) -> dict[str, RunSeries]:
    """The stored figure series of each of the four designs that has one (role -> series)."""
    keys = {role: row["key"] for role, row in best_designs(studies).items() if row}
    with StoreReader(store_path) as reader:
        stored = reader.figure_runs(keys.values())
    out = {}
    for role, key in keys.items():
        row = stored.get(key)
        if row is not None and row["status"] == "ok":
            out[role] = RunSeries.from_json(json.loads(row["series"]))
    return out


def write_run_figures(store_path, studies: dict, folder: Path) -> list[Path]:
    """Figs. 5-6 (PNG and CSV) in ``folder``, each one whose two designs have stored series;
    returns the paths written."""
    series = stored_series(store_path, studies)
    written = []
    for roles, stem, title in FIGURES:
        if not all(role in series for role in roles):
            continue
        runs = {TITLES[role]: series[role] for role in roles}
        written.append(plot_series(runs, folder / f"{stem}.png", title))
        written.append(write_series_csv(runs, folder / f"{stem}.csv"))
    return written


def write_series_csv(runs: dict[str, RunSeries], path: Path) -> Path:
    """The plotted data of ``runs`` (name -> series with the same panels) as CSV."""
    labels = [panel.label for panel in next(iter(runs.values())).panels]
    with path.open("w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(["design", "time_s", "reference_mph", "speed_mph", *labels])
        for name, s in runs.items():
            for k in range(s.times_s.size):
                writer.writerow([name, *(_number(v) for v in (
                    s.times_s[k], s.reference_mph[k], s.speed_mph[k],
                    *(panel.values[k] for panel in s.panels)))])
    return path


def _number(value: float) -> str:
    return f"{float(value):.10g}"
