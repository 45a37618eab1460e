"""The one best-design rule of a study: the lowest value of the metric that ranks it.

That metric is :func:`ccdmpc.objectives.minimized_objective`: the study's objective if it
has one, else ``J_tot_m4`` (the compromise of several objectives). The optimizer's progress
lines, the study result, ``from_study`` variables and the tables all choose with
:func:`best_design`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from ccdmpc.objectives import minimized_objective


def best_of(rows: Iterable[dict], metric: str) -> dict | None:
    """The ok row with the lowest ``metric`` (first one on ties), or None."""
    best, best_value = None, math.inf
    for row in rows:
        value = (row.get("metrics") or {}).get(metric)
        if row["status"] == "ok" and isinstance(value, (int, float)) and value < best_value:
            best, best_value = row, value
    return best


def best_design(rows: Iterable[dict], study_objectives: Sequence[str]) -> dict | None:
    """The best ok row of a study whose GA minimized ``study_objectives``."""
    return best_of(rows, minimized_objective(study_objectives))
