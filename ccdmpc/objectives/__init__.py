"""The co-design objectives J_st, J_sc, J_en, J_size and J_tot (Eqs. 4-8)."""

from ccdmpc.objectives.objectives import (
    ObjectiveAccumulator,
    ObjectiveSettings,
    size_objective,
    total_objective,
)

__all__ = ["ObjectiveAccumulator", "ObjectiveSettings", "size_objective", "total_objective"]
