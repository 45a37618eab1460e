"""The objectives a run computes, by name, and what derives from them.

A run's objectives are the paper's four (:data:`~ccdmpc.objectives.paper_terms.PAPER_OBJECTIVES`)
followed by those of its *objective modules*, in order (:func:`objective_set`). An objective
module is any importable Python module - of the user's, of a problem package, nothing under
``ccdmpc/`` - with a module-level ``OBJECTIVES``, a sequence of
:class:`~ccdmpc.objectives.objective.Objective` (:func:`load_objectives`). A manifest names
one with ``[objectives] module = "my_pkg.my_objectives"``; a problem with
``Problem(objectives_module=...)`` (:class:`ccdmpc.objectives.settings.ObjectiveSettings`
carries the names, so worker processes import the same modules).

Everything else derives from that set, in its order: ``J_tot = sum_i w_i J_i^m``
(:func:`total_objective`), the weights of ``ObjectiveSettings`` (TOML key ``w_<short
name>``), the store's objective columns, the run summary and the metrics a study may
minimize (:func:`minimizable_metrics`). Without a module the set is the paper's four, and
every function here defaults to it.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from functools import lru_cache

from ccdmpc.objectives.objective import MINIMIZED_TOTAL, TOTALS, Objective, RunData
from ccdmpc.objectives.paper_terms import PAPER_OBJECTIVES

#: Run metrics that are no objective but that a study may minimize too.
OTHER_MINIMIZABLE = ("mean_abs_speed_error_mph",)
#: The name an objective module declares its objectives under.
DECLARATION = "OBJECTIVES"

__all__ = ["DECLARATION", "MINIMIZED_TOTAL", "OTHER_MINIMIZABLE", "TOTALS", "Objective",
           "ObjectiveError", "RunData", "load_objectives", "metric_names",
           "minimizable_metrics", "minimized_objective", "objective", "objective_metrics",
           "objective_names", "objective_set", "total_objective"]


class ObjectiveError(ValueError):
    """An objective module cannot be used, or an objective is unknown (one line)."""


def _import(module: str):
    """Import objective module ``module`` (any failure: one :class:`ObjectiveError` line)."""
    if not isinstance(module, str) or not module.strip():
        raise ObjectiveError(f"objectives module {module!r}: expected a dotted module name")
    try:
        return importlib.import_module(module)
    except Exception as exc:  # a missing module, or an error inside it
        detail = str(exc).splitlines()[0] if str(exc) else ""
        raise ObjectiveError(f"objectives module {module!r} cannot be imported "
                             f"({type(exc).__name__}: {detail}); it must be importable, "
                             "e.g. on PYTHONPATH") from None


def load_objectives(module: str) -> tuple[Objective, ...]:
    """The objectives module ``module`` declares (its ``OBJECTIVES``).

    Raises
    ------
    ObjectiveError
        The module cannot be imported, declares no ``OBJECTIVES``, or one of them is no
        :class:`Objective`.
    """
    declared = getattr(_import(module), DECLARATION, None)
    if declared is None:
        raise ObjectiveError(f"objectives module {module!r} declares no {DECLARATION} (a "
                             "sequence of ccdmpc.objectives.Objective)")
    if isinstance(declared, Objective) or not isinstance(declared, Sequence):
        raise ObjectiveError(f"objectives module {module!r}: {DECLARATION} must be a list "
                             f"or tuple of ccdmpc.objectives.Objective, got "
                             f"{type(declared).__name__}")
    if not declared:
        raise ObjectiveError(f"objectives module {module!r}: {DECLARATION} is empty")
    for k, item in enumerate(declared):
        if not isinstance(item, Objective):
            raise ObjectiveError(f"objectives module {module!r}: {DECLARATION}[{k}] is a "
                                 f"{type(item).__name__}, not a ccdmpc.objectives.Objective")
    return tuple(declared)


@lru_cache(maxsize=64)
def objective_set(modules: tuple[str, ...] = ()) -> tuple[Objective, ...]:
    """The paper's objectives, then those of each of ``modules`` (in order).

    Raises
    ------
    ObjectiveError
        A module cannot be used (:func:`load_objectives`), or two objectives share a name
        (letter case aside: the store's columns ignore it).
    """
    found: list[Objective] = list(PAPER_OBJECTIVES)
    origin = {o.name.lower(): "ccdmpc (the paper's objectives)" for o in found}
    for module in modules:
        for o in load_objectives(module):
            if o.name.lower() in origin:
                raise ObjectiveError(f"objective {o.name!r} of module {module!r} is already "
                                     f"declared by {origin[o.name.lower()]}")
            origin[o.name.lower()] = f"module {module!r}"
            found.append(o)
    return tuple(found)


def objective_names(modules: tuple[str, ...] = ()) -> tuple[str, ...]:
    """Names of the objectives (the ``J_i`` of Eq. 4), in order."""
    return tuple(o.name for o in objective_set(modules))


def metric_names(modules: tuple[str, ...] = ()) -> tuple[str, ...]:
    """Every objective metric of a run: the ``J_i``, then the totals of :data:`TOTALS`."""
    return (*objective_names(modules), *TOTALS)


def minimizable_metrics(modules: tuple[str, ...] = ()) -> tuple[str, ...]:
    """What a study may minimize: :func:`metric_names` and :data:`OTHER_MINIMIZABLE`."""
    return (*metric_names(modules), *OTHER_MINIMIZABLE)


def objective(name: str, modules: tuple[str, ...] = ()) -> Objective:
    """The objective ``name`` (:class:`ObjectiveError` naming the known ones if absent)."""
    for o in objective_set(modules):
        if o.name == name:
            return o
    raise ObjectiveError(f"unknown objective {name!r}; known: {list(objective_names(modules))}")


def minimized_objective(study_objectives) -> str:
    """The metric that ranks a study's designs: its objective if it has one, else
    :data:`MINIMIZED_TOTAL` (the compromise of all of them)."""
    study_objectives = list(study_objectives)
    return study_objectives[0] if len(study_objectives) == 1 else MINIMIZED_TOTAL


def total_objective(values: Mapping[str, float], weights: Mapping[str, float],
                    exponent: int) -> float:
    """``J_tot = sum_i w_i J_i^m`` over the objectives of ``weights``, in its order (Eq. 4)."""
    total = 0.0
    for name in weights:
        total += weights[name] * values[name] ** exponent
    return total


def objective_metrics(run: RunData, weights: Mapping[str, float], failed: bool = False,
                      objectives: Sequence[Objective] = PAPER_OBJECTIVES) -> dict[str, float]:
    """Every one of ``objectives`` of a run and their totals (:func:`metric_names` order).

    For a ``failed`` run every objective but the design-only ones is NaN, and so are the
    totals.
    """
    out = {o.name: float(o.compute(run)) for o in objectives}
    for name, m in TOTALS.items():
        out[name] = total_objective(out, weights, m)
    if failed:
        for o in objectives:
            if not o.design_only:
                out[o.name] = float("nan")
        for name in TOTALS:
            out[name] = float("nan")
    return out
