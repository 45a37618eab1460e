"""The co-design objectives (Eqs. 4-8) and their registry.

Each weighted term of ``J_tot`` is an :class:`~ccdmpc.objectives.registry.Objective`,
registered here once; ``J_tot``, the store's columns, summaries and tables derive from the
registry. To add one, write its module (like :mod:`ccdmpc.objectives.paper_terms`) and add
one ``register(...)`` line below.
"""

from ccdmpc.objectives.accumulator import ObjectiveAccumulator
from ccdmpc.objectives.paper_terms import CONSTRAINTS, ENERGY, SIZE, TRACKING, size_objective
from ccdmpc.objectives.registry import (
    MINIMIZED_TOTAL,
    TOTALS,
    Objective,
    RunData,
    metric_names,
    minimizable_metrics,
    minimized_objective,
    objective,
    objective_metrics,
    objective_names,
    objectives,
    register,
    total_objective,
    unregister,
)
from ccdmpc.objectives.settings import ObjectiveSettings

register(TRACKING)
register(CONSTRAINTS)
register(ENERGY)
register(SIZE)

__all__ = ["MINIMIZED_TOTAL", "TOTALS", "Objective", "ObjectiveAccumulator",
           "ObjectiveSettings", "RunData", "metric_names", "minimizable_metrics",
           "minimized_objective", "objective", "objective_metrics", "objective_names",
           "objectives", "register", "size_objective", "total_objective", "unregister"]
