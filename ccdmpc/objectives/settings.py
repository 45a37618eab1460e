"""Objective settings: sampling of the objectives and the outer weights of Eq. (4).

The objectives themselves (Eqs. 5-8 and any registered later) are in
:mod:`ccdmpc.objectives.paper_terms` and :mod:`ccdmpc.objectives.registry`; ``J_tot = sum_i
w_i J_i^m`` is :func:`ccdmpc.objectives.registry.total_objective`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ccdmpc.objectives.registry import objective_names, objectives


@dataclass(frozen=True)
class ObjectiveSettings:
    """Sampling and weights of the objectives.

    Attributes
    ----------
    sample_interval_s : float
        ``dt_e`` for J_st and J_sc, s.
    energy_sample_interval_s : float
        Trapezoid step for J_en, s (a multiple of ``sample_interval_s`` is sensible).
    weights : mapping
        Outer weights ``w_i`` of Eq. (4) by objective name (paper: 0.5 each); an objective
        not named takes its registered ``default_weight``. In a manifest's ``[objectives]``
        table they are the keys ``w_st``, ``w_sc``, ... (:attr:`Objective.weight_key`).
    """

    sample_interval_s: float = 0.01
    energy_sample_interval_s: float = 0.1
    weights: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("sample_interval_s", "energy_sample_interval_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        weights = dict(self.weights)
        unknown = [n for n in weights if n not in objective_names()]
        if unknown:
            raise ValueError(f"weights: unknown objective {unknown[0]!r}; registered: "
                             f"{list(objective_names())}")
        full = {o.name: float(weights.get(o.name, o.default_weight)) for o in objectives()}
        for o in objectives():
            if not full[o.name] >= 0:
                raise ValueError(f"{o.weight_key} must be >= 0")
        object.__setattr__(self, "weights", full)

    @staticmethod
    def table_keys() -> tuple[str, ...]:
        """The keys of an ``[objectives]`` manifest table (every value is a number)."""
        return ("sample_interval_s", "energy_sample_interval_s",
                *(o.weight_key for o in objectives()))

    @classmethod
    def from_table(cls, table: Mapping[str, float]) -> ObjectiveSettings:
        """Settings from ``[objectives]``-table keys (:meth:`table_keys`); ``KeyError`` for
        another key."""
        by_key = {o.weight_key: o.name for o in objectives()}
        known = cls.table_keys()
        unknown = [k for k in table if k not in known]
        if unknown:
            raise KeyError(unknown[0])
        return cls(**{k: v for k, v in table.items() if k not in by_key},
                   weights={by_key[k]: v for k, v in table.items() if k in by_key})

    def table(self) -> dict[str, float]:
        """The settings as an ``[objectives]`` table (the form hashes are taken of)."""
        return {"sample_interval_s": self.sample_interval_s,
                "energy_sample_interval_s": self.energy_sample_interval_s,
                **{o.weight_key: self.weights[o.name] for o in objectives()}}
