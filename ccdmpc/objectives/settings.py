"""Objective settings: which objectives, how they are sampled, and the outer weights of Eq. (4).

The objectives themselves are the paper's four (Eqs. 5-8, :mod:`ccdmpc.objectives.paper_terms`)
and those of the objective modules named here (:mod:`ccdmpc.objectives.registry`); ``J_tot
= sum_i w_i J_i^m`` is :func:`ccdmpc.objectives.registry.total_objective`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ccdmpc.objectives.objective import Objective
from ccdmpc.objectives.registry import (
    metric_names,
    minimizable_metrics,
    objective_names,
    objective_set,
)

#: The manifest key naming an objective module in ``[objectives]``.
MODULE_KEY = "module"


@dataclass(frozen=True)
class ObjectiveSettings:
    """Sampling and weights of the objectives, and the modules that declare more of them.

    Attributes
    ----------
    sample_interval_s : float
        ``dt_e`` for J_st and J_sc, s.
    energy_sample_interval_s : float
        Trapezoid step for J_en, s (a multiple of ``sample_interval_s`` is sensible).
    weights : mapping
        Outer weights ``w_i`` of Eq. (4) by objective name (paper: 0.5 each); an objective
        not named takes its ``default_weight``. In a manifest's ``[objectives]`` table they
        are the keys ``w_st``, ``w_sc``, ... (:attr:`Objective.weight_key`).
    modules : tuple of str
        Objective modules (dotted names) whose ``OBJECTIVES`` follow the paper's four
        (:func:`ccdmpc.objectives.registry.objective_set`); none by default.
    """

    sample_interval_s: float = 0.01
    energy_sample_interval_s: float = 0.1
    weights: Mapping[str, float] = field(default_factory=dict)
    modules: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("sample_interval_s", "energy_sample_interval_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        modules = tuple(dict.fromkeys(self.modules))
        object.__setattr__(self, "modules", modules)
        known = objective_set(modules)  # ObjectiveError for a module that cannot be used
        weights = dict(self.weights)
        unknown = [n for n in weights if n not in objective_names(modules)]
        if unknown:
            raise ValueError(f"weights: unknown objective {unknown[0]!r}; known: "
                             f"{list(objective_names(modules))}")
        full = {o.name: float(weights.get(o.name, o.default_weight)) for o in known}
        for o in known:
            if not full[o.name] >= 0:
                raise ValueError(f"{o.weight_key} must be >= 0")
        object.__setattr__(self, "weights", full)

    def objectives(self) -> tuple[Objective, ...]:
        """The objectives a run computes: the paper's four, then the modules'."""
        return objective_set(self.modules)

    def objective_names(self) -> tuple[str, ...]:
        """Names of :meth:`objectives`, in order."""
        return objective_names(self.modules)

    def metric_names(self) -> tuple[str, ...]:
        """:meth:`objective_names`, then the totals."""
        return metric_names(self.modules)

    def minimizable_metrics(self) -> tuple[str, ...]:
        """What a study with these settings may minimize."""
        return minimizable_metrics(self.modules)

    @staticmethod
    def table_keys(modules: tuple[str, ...] = ()) -> tuple[str, ...]:
        """The keys of an ``[objectives]`` manifest table: the sample intervals, ``module``
        (a string) and a weight (a number) per objective of ``modules``."""
        return ("sample_interval_s", "energy_sample_interval_s", MODULE_KEY,
                *(o.weight_key for o in objective_set(modules)))

    @classmethod
    def from_table(cls, table: Mapping[str, object],
                   modules: tuple[str, ...] = ()) -> ObjectiveSettings:
        """Settings from ``[objectives]``-table keys (:meth:`table_keys`); its ``module``
        follows ``modules`` (a problem's); ``KeyError`` for another key."""
        if MODULE_KEY in table:
            modules = (*modules, table[MODULE_KEY])
        by_key = {o.weight_key: o.name for o in objective_set(modules)}
        known = cls.table_keys(modules)
        unknown = [k for k in table if k not in known]
        if unknown:
            raise KeyError(unknown[0])
        return cls(**{k: v for k, v in table.items() if k not in by_key and k != MODULE_KEY},
                   weights={by_key[k]: v for k, v in table.items() if k in by_key},
                   modules=modules)

    def table(self) -> dict:
        """The settings as one table: the form hashes are taken of.

        Without modules, exactly the ``[objectives]`` table of the paper's objectives (so
        manifests without one hash as they always have); with modules, also their names and
        each declared objective's name, version and whether it is design-only.
        """
        out = {"sample_interval_s": self.sample_interval_s,
               "energy_sample_interval_s": self.energy_sample_interval_s,
               **{o.weight_key: self.weights[o.name] for o in self.objectives()}}
        if self.modules:
            declared = self.objectives()[len(objective_set()):]
            out["modules"] = list(self.modules)
            out["declared"] = [{"name": o.name, "version": o.version,
                                "design_only": o.design_only} for o in declared]
        return out
