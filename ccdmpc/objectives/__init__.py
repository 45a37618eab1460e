"""The co-design objectives (Eqs. 4-8) and the objectives a problem or a user declares.

Each weighted term of ``J_tot`` is an :class:`~ccdmpc.objectives.objective.Objective`. The
paper's four (:data:`PAPER_OBJECTIVES`) are every run's; an *objective module* - any
importable module with an ``OBJECTIVES`` list, named in a manifest (``[objectives] module =
"my_pkg.my_objectives"``) or by a problem (``Problem(objectives_module=...)``) - adds more,
with no edit here (:mod:`ccdmpc.objectives.registry`, ``docs/adding-an-objective.md``).
``J_tot``, the store's columns, the summaries and what a study may minimize derive from a
run's set.
"""

from ccdmpc.objectives.accumulator import ObjectiveAccumulator
from ccdmpc.objectives.objective import MINIMIZED_TOTAL, TOTALS, Objective, RunData
from ccdmpc.objectives.paper_terms import (
    CONSTRAINTS,
    ENERGY,
    PAPER_OBJECTIVES,
    SIZE,
    TRACKING,
    size_objective,
)
from ccdmpc.objectives.registry import (
    ObjectiveError,
    load_objectives,
    metric_names,
    minimizable_metrics,
    minimized_objective,
    objective,
    objective_metrics,
    objective_names,
    objective_set,
    total_objective,
)
from ccdmpc.objectives.settings import ObjectiveSettings

__all__ = ["CONSTRAINTS", "ENERGY", "MINIMIZED_TOTAL", "PAPER_OBJECTIVES", "SIZE", "TOTALS",
           "TRACKING", "Objective", "ObjectiveAccumulator", "ObjectiveError",
           "ObjectiveSettings", "RunData", "load_objectives", "metric_names",
           "minimizable_metrics", "minimized_objective", "objective", "objective_metrics",
           "objective_names", "objective_set", "size_objective", "total_objective"]
