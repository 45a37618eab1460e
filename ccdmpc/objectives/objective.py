"""What an objective is: one weighted term ``J_i`` of Eq. (4), and what it is computed from.

An :class:`Objective` says what a term is called, what it measures, how it is computed from
a finished run (:class:`RunData`) and its default outer weight ``w_i``. The paper's four are
:data:`ccdmpc.objectives.paper_terms.PAPER_OBJECTIVES`; a problem or a user's module
declares more (:mod:`ccdmpc.objectives.registry`, ``docs/adding-an-objective.md``).
"""

from __future__ import annotations

import re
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
#: An objective's name: ``J_`` and a short name of letters, digits and ``_`` (it is also the
#: name of the store's column of it).
NAME = re.compile(r"J_[A-Za-z0-9][A-Za-z0-9_]*")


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
    version : str
        Of a declared objective: change it whenever what ``compute`` returns changes. It is
        part of the settings hash of the manifests that use the objective, so their stored
        evaluations are not reused (the paper's four are covered by the evaluation
        version instead).
    """

    name: str
    title: str
    unit: str
    compute: Callable[[RunData], float]
    default_weight: float = 0.5
    design_only: bool = False
    version: str = "1"

    def __post_init__(self) -> None:
        if (not isinstance(self.name, str) or not NAME.fullmatch(self.name)
                or self.name in TOTALS):
            raise ValueError(f"objective name {self.name!r}: expected J_<short name> (letters, "
                             f"digits, '_'), not one of {list(TOTALS)}")
        if not callable(self.compute):
            raise ValueError(f"{self.name}: compute must be callable (compute(run) -> float)")
        if not self.default_weight >= 0:
            raise ValueError(f"{self.name}: default_weight must be >= 0")
        if not isinstance(self.version, str):
            raise ValueError(f"{self.name}: version must be a string")

    @property
    def weight_key(self) -> str:
        """The TOML key of its outer weight in ``[objectives]`` (``J_st`` -> ``w_st``)."""
        return "w_" + self.name[2:]
