"""The objective registry: every weighted term ``J_i`` of Eq. (4), declared once.

An :class:`Objective` says what a term is called, what it measures, how it is computed from
a finished run (:class:`RunData`) and its default outer weight ``w_i``. Everything else
derives from the registry, in registration order: ``J_tot = sum_i w_i J_i^m``
(:func:`total_objective`), the weights of :class:`~ccdmpc.objectives.settings.ObjectiveSettings`
(TOML key ``w_<short name>``), the store's objective columns, the summaries, the tables and
the objectives a study may minimize (:func:`metric_names`).

The paper's four terms are registered by :mod:`ccdmpc.objectives` (its ``__init__``); an
objective of one's own is a module with an :class:`Objective` and one :func:`register` line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ccdmpc.objectives.accumulator import ObjectiveAccumulator

#: The totals of Eq. (4) by name, with their exponent ``m``: ``m = 1`` is what the paper's
#: tables report, ``m = 4`` what its GA minimizes (compromise programming).
TOTALS: Mapping[str, int] = {"J_tot_m1": 1, "J_tot_m4": 4}
#: The total a study over several objectives minimizes (and ranks its designs by).
MINIMIZED_TOTAL = "J_tot_m4"
#: Run metrics that are no objective but that a study may minimize too.
OTHER_MINIMIZABLE = ("mean_abs_speed_error_mph",)


@dataclass(frozen=True)
class RunData:
    """What an objective may be computed from, once a closed loop has run.

    Attributes
    ----------
    accumulator : ObjectiveAccumulator
        Streaming sums over the objective samples (``dt_e``) of the run.
    design : mapping
        Plant design values by name.
    size_weights : mapping
        The problem's ``w_c`` of Eq. (8) by design-variable name.
    times_s : ndarray, shape (n,)
        Hold boundaries, s.
    states : ndarray, shape (n, n_states)
        States at the hold boundaries.
    inputs : ndarray, shape (n - 1, n_inputs)
        Input applied over each hold.
    state_names, input_names : tuple of str
    """

    accumulator: ObjectiveAccumulator
    design: Mapping[str, float]
    size_weights: Mapping[str, float]
    times_s: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]


@dataclass(frozen=True)
class Objective:
    """One weighted term of Eq. (4).

    Attributes
    ----------
    name : str
        Metric name, ``J_<short>`` (e.g. ``J_st``); its weight's TOML key is ``w_<short>``.
    title : str
        What it measures, as a table heading (Table 5 of the paper).
    unit : str
        Unit of the value (``"1"``: dimensionless, scaled as in Eqs. 5-8).
    compute : callable
        ``compute(run: RunData) -> float``.
    default_weight : float
        ``w_i`` when a manifest does not set it (the paper: 0.5 each).
    design_only : bool
        True if the value depends on the design alone (it is kept when the run fails;
        every other objective of a failed run is NaN).
    """

    name: str
    title: str
    unit: str
    compute: Callable[[RunData], float]
    default_weight: float = 0.5
    design_only: bool = False

    def __post_init__(self) -> None:
        if not self.name.startswith("J_") or len(self.name) < 3 or self.name in TOTALS:
            raise ValueError(f"objective name {self.name!r}: expected J_<short name>, not "
                             f"one of {list(TOTALS)}")
        if not self.default_weight >= 0:
            raise ValueError(f"{self.name}: default_weight must be >= 0")

    @property
    def weight_key(self) -> str:
        """The TOML key of its outer weight in ``[objectives]`` (``J_st`` -> ``w_st``)."""
        return "w_" + self.name[2:]


_REGISTRY: dict[str, Objective] = {}


def register(objective: Objective) -> Objective:
    """Add ``objective`` to the registry (after those registered before); returns it."""
    if objective.name in _REGISTRY:
        raise ValueError(f"objective {objective.name!r} is already registered")
    _REGISTRY[objective.name] = objective
    return objective


def unregister(name: str) -> None:
    """Remove objective ``name`` (for tests that register a toy objective)."""
    if _REGISTRY.pop(name, None) is None:
        raise ValueError(f"objective {name!r} is not registered")


def objectives() -> tuple[Objective, ...]:
    """The registered objectives, in registration order."""
    return tuple(_REGISTRY.values())


def objective_names() -> tuple[str, ...]:
    """Names of the registered objectives (the ``J_i`` of Eq. 4), in order."""
    return tuple(_REGISTRY)


def metric_names() -> tuple[str, ...]:
    """Every objective metric of a run: the ``J_i``, then the totals of :data:`TOTALS`."""
    return (*_REGISTRY, *TOTALS)


def minimizable_metrics() -> tuple[str, ...]:
    """What a study may minimize: :func:`metric_names` and :data:`OTHER_MINIMIZABLE`."""
    return (*metric_names(), *OTHER_MINIMIZABLE)


def objective(name: str) -> Objective:
    """The registered objective ``name`` (``KeyError`` with the known names if absent)."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown objective {name!r}; registered: {list(_REGISTRY)}") from None


def minimized_objective(study_objectives) -> str:
    """The metric that ranks a study's designs: its objective if it has one, else
    :data:`MINIMIZED_TOTAL` (the compromise of all of them)."""
    study_objectives = list(study_objectives)
    return study_objectives[0] if len(study_objectives) == 1 else MINIMIZED_TOTAL


def total_objective(values: Mapping[str, float], weights: Mapping[str, float],
                    exponent: int) -> float:
    """``J_tot = sum_i w_i J_i^m`` over the registered objectives (Eq. 4)."""
    total = 0.0
    for name in _REGISTRY:
        total += weights[name] * values[name] ** exponent
    return total


def objective_metrics(run: RunData, weights: Mapping[str, float],
                      failed: bool = False) -> dict[str, float]:
    """Every objective of a run and its totals (:func:`metric_names` order).

    For a ``failed`` run every objective but the design-only ones is NaN, and so are the
    totals.
    """
    out = {o.name: float(o.compute(run)) for o in _REGISTRY.values()}
    for name, m in TOTALS.items():
        out[name] = total_objective(out, weights, m)
    if failed:
        for o in _REGISTRY.values():
            if not o.design_only:
                out[o.name] = float("nan")
        for name in TOTALS:
            out[name] = float("nan")
    return out
