"""One design evaluation: build the problem's model with a design and run the closed loop."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache

from ccdmpc.closedloop.cycle import DriveCycle
from ccdmpc.closedloop.loop import ClosedLoopSettings, run_closed_loop
from ccdmpc.closedloop.record import ClosedLoopResult
from ccdmpc.graph.composed import ComposedGraph
from ccdmpc.integrate.plant import PlantSettings
from ccdmpc.model.graph_model import GraphModel
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.mpc.spec import ControlSpec
from ccdmpc.objectives.settings import ObjectiveSettings
from ccdmpc.problem import Problem, get_problem
from ccdmpc.study.manifest_tables import ManifestError


@dataclass(frozen=True)
class ComposedProblem:
    """A problem with its system composed and its control spec made (once per process)."""

    problem: Problem
    graph: ComposedGraph
    spec: ControlSpec


@lru_cache(maxsize=8)
def composed_problem(name_or_path: str) -> ComposedProblem:
    """The problem ``name_or_path`` (see :func:`ccdmpc.problem.get_problem`), composed."""
    problem = get_problem(name_or_path)
    return ComposedProblem(problem, problem.build_system().compose(), problem.control_spec())


def check_design(model: GraphModel, design: Mapping[str, float], where: str) -> None:
    """Raise :class:`ManifestError` for unknown names or values outside the bounds."""
    bounds = {d.name: d for d in model.graph.design_variables}
    for name, value in design.items():
        if name not in bounds:
            raise ManifestError(f"{where}: unknown design variable {name!r}; expected one of "
                                f"{sorted(bounds)}")
        spec = bounds[name]
        if not spec.lower <= value <= spec.upper:
            raise ManifestError(f"{where}: {name} = {value} is outside its bounds "
                                f"[{spec.lower}, {spec.upper}]")


def problem_model(problem: str, design: Mapping[str, float], where: str = "design"):
    """The problem's numeric model with ``design`` applied, and its control spec."""
    composed = composed_problem(problem)
    check_design(GraphModel(composed.graph), design, where)
    return GraphModel(composed.graph, design), composed.spec


def evaluate_design(problem: str, design: Mapping[str, float], cycle: DriveCycle,
                    controller: MPCSettings, plant: PlantSettings | None = None,
                    objectives: ObjectiveSettings | None = None,
                    limits: ClosedLoopSettings | None = None,
                    progress: Callable[[float, float], None] | None = None) -> ClosedLoopResult:
    """Run one closed-loop evaluation of ``design`` under ``controller``."""
    model, spec = problem_model(problem, design)
    return run_closed_loop(model, spec, cycle, controller, plant, objectives, limits,
                           progress=progress)
