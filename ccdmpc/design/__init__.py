"""The design problem (plant + controller variables) as a pymoo problem.

:mod:`ccdmpc.design.space` holds the variables and their encoding for pymoo;
:mod:`ccdmpc.design.problem` the pymoo ``Problem``, the failure penalty and the algorithms.
"""

from ccdmpc.design.problem import (
    ALGORITHMS,
    FAILED_CONSTRAINT,
    FAILED_OBJECTIVE,
    CoDesignProblem,
    Outcome,
    build_algorithm,
)
from ccdmpc.design.space import (
    ChoiceRounding,
    ChoiceVariable,
    DesignPoint,
    DesignSpace,
    RealVariable,
)

__all__ = [
    "ALGORITHMS",
    "FAILED_CONSTRAINT",
    "FAILED_OBJECTIVE",
    "ChoiceRounding",
    "ChoiceVariable",
    "CoDesignProblem",
    "DesignPoint",
    "DesignSpace",
    "Outcome",
    "RealVariable",
    "build_algorithm",
]
