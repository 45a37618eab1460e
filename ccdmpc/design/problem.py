"""The co-design problem as a pymoo ``Problem``, and the algorithms that solve it.

A whole population is handed to one ``batch_evaluate(points) -> outcomes`` call (the
study runner parallelizes it and serves stored designs from its cache); outcomes come
back in population order, so the result does not depend on how the batch was run.

Objectives are metric names of a closed-loop run (``J_tot_m4`` for the paper's GA, a list
such as ``["J_st", "J_sc", "J_en", "J_size"]`` for NSGA-II); the study manifest checks them
against :func:`ccdmpc.objectives.minimizable_metrics`.

Failed evaluations
------------------
One inequality constraint ``G`` marks feasibility: ``G = 0`` for a finished run with
finite objectives, ``G = 1`` (violated) for a failed one (integrator failure, too many MPC
fallbacks, wall-time limit, any exception). A failed design also gets the penalty
objective :data:`FAILED_OBJECTIVE` in every objective, so nothing downstream can mistake
it for a good design; pymoo's GA and NSGA-II rank every infeasible design after every
feasible one (feasibility first), whatever its objective values.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from pymoo.core.problem import Problem

from ccdmpc.design.space import ChoiceRounding, DesignPoint, DesignSpace

#: Objective value given to a failed evaluation (every objective).
FAILED_OBJECTIVE = 1.0e12
#: Constraint value of a failed evaluation (> 0 is infeasible in pymoo).
FAILED_CONSTRAINT = 1.0

ALGORITHMS = ("ga", "nsga2")


@dataclass(frozen=True)
class Outcome:
    """What the optimizer needs from one evaluation."""

    status: str
    metrics: Mapping
    reason: str = ""

    def objectives(self, names: Sequence[str]) -> tuple[np.ndarray, float]:
        """``(F, G)``: objective values and the feasibility constraint."""
        if self.status == "ok":
            values = [self.metrics.get(n) for n in names]
            if all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
                return np.array(values, dtype=float), 0.0
        return np.full(len(names), FAILED_OBJECTIVE), FAILED_CONSTRAINT


class CoDesignProblem(Problem):
    """Plant + controller design as a pymoo problem (one feasibility constraint)."""

    def __init__(self, space: DesignSpace, objectives: Sequence[str],
                 batch_evaluate: Callable[[list[DesignPoint]], list[Outcome]]) -> None:
        if space.n_var == 0:
            raise ValueError("no free design variable")
        if not objectives:
            raise ValueError("no objective (the study manifest names which metrics to "
                             "minimize)")
        super().__init__(n_var=space.n_var, n_obj=len(objectives), n_ieq_constr=1,
                         xl=space.xl, xu=space.xu)
        self.space = space
        self.objective_names = tuple(objectives)
        self.batch_evaluate = batch_evaluate

    def _evaluate(self, X, out, *args, **kwargs):
        points = [self.space.decode(x) for x in np.atleast_2d(X)]
        outcomes = self.batch_evaluate(points)
        if len(outcomes) != len(points):
            raise RuntimeError("batch evaluation returned the wrong number of outcomes")
        pairs = [o.objectives(self.objective_names) for o in outcomes]
        out["F"] = np.array([f for f, _ in pairs], dtype=float).reshape(len(points), -1)
        out["G"] = np.array([[g] for _, g in pairs], dtype=float)


def build_algorithm(name: str, pop_size: int, space: DesignSpace):
    """pymoo GA or NSGA-II with the choice-rounding repair and duplicate elimination."""
    from pymoo.operators.crossover.sbx import SBX
    from pymoo.operators.mutation.pm import PM
    from pymoo.operators.sampling.rnd import FloatRandomSampling

    common = dict(pop_size=pop_size, sampling=FloatRandomSampling(),
                  repair=ChoiceRounding(space), eliminate_duplicates=True)
    if name == "ga":
        from pymoo.algorithms.soo.nonconvex.ga import GA

        return GA(crossover=SBX(), mutation=PM(), **common)
    if name == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return NSGA2(crossover=SBX(eta=15, prob=0.9), mutation=PM(eta=20), **common)
    raise ValueError(f"unknown algorithm {name!r}; expected one of {ALGORITHMS}")
