"""Evaluations over several drive cycles: one closed loop per cycle, one weighted aggregate.

A manifest's ``[run] cycles = {udds = 1.0, hwfet = 1.0, us06 = 1.0}`` makes a
:class:`CycleSet`. :func:`run_cycle_set` runs the same design, controller and plant once per
cycle, in the manifest's order (the limits - ``until_s``, ``max_mpc_failures``,
``wall_time_limit_s`` - apply to each cycle's closed loop), and :func:`aggregate_metrics`
scores the design from the per-cycle figures with the weights ``w_c``:

* every objective that depends on the run (J_st, J_sc, J_en, ...) and the mean absolute
  speed error (mph) are the weighted means ``sum_c w_c J_c / sum_c w_c``;
* a design-only objective (J_size) is the design's own value;
* the totals J_tot_m1, J_tot_m4 (Eq. 4) are computed from those aggregates;
* counters (MPC calls, failures, compiles, plant steps) and timings (every ``*_s``
  figure, ``simulated_s`` included) are summed over the cycles; ``max_violation`` is the
  largest violation of each bound over the cycles;
* ``per_cycle`` maps each cycle's name to its complete figures (status, reason and every
  metric of a single-cycle run: objectives, mean error, violations, energy audit,
  prediction check, counters, timings), ``cycle_weights`` each name to its weight.

A design that fails on any cycle fails as a whole: the reason is ``"<cycle>: <reason>"``
of the first cycle that failed, the cycles after it are not run, and the design is not
scored (every objective but the design-only ones, the totals and the mean error are NaN).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ccdmpc.closedloop.cycle import DriveCycle
from ccdmpc.closedloop.record import ClosedLoopResult, jsonable
from ccdmpc.objectives import TOTALS, ObjectiveSettings, total_objective

#: Per-cycle figures the aggregate carries as weighted means (besides the objectives).
WEIGHTED_MEANS = ("mean_abs_speed_error_mph",)
#: Per-cycle counters the aggregate sums (timings, every ``*_s`` figure, are summed too).
COUNTERS = ("mpc_calls", "mpc_failures", "mpc_compiles", "plant_rhs", "plant_jac",
            "plant_steps")


@dataclass(frozen=True)
class WeightedCycle:
    """One cycle of a :class:`CycleSet` and its weight ``w_c`` (> 0)."""

    cycle: DriveCycle
    weight: float

    @property
    def name(self) -> str:
        """The cycle's name (its key in ``per_cycle``)."""
        return self.cycle.name


@dataclass(frozen=True)
class CycleSet:
    """Two or more drive cycles with weights, in the manifest's order (names unique)."""

    members: tuple[WeightedCycle, ...]

    def __post_init__(self) -> None:
        names = [m.name for m in self.members]
        if len(names) < 2:
            raise ValueError("a cycle set needs two or more cycles")
        if len(set(names)) != len(names):
            raise ValueError(f"two cycles are named {_first_repeat(names)!r}")
        for m in self.members:
            if not (math.isfinite(m.weight) and m.weight > 0):
                raise ValueError(f"{m.name}: weight must be a finite number > 0, "
                                 f"got {m.weight!r}")

    @property
    def names(self) -> tuple[str, ...]:
        """Cycle names, in order."""
        return tuple(m.name for m in self.members)

    @property
    def weights(self) -> dict[str, float]:
        """``{name: w_c}``, in order."""
        return {m.name: m.weight for m in self.members}


def _first_repeat(names) -> str:
    seen = set()
    for name in names:
        if name in seen:
            return name
        seen.add(name)
    return ""


def _weighted_mean(values: Mapping[str, float], weights: Mapping[str, float]) -> float:
    """``sum_c w_c v_c / sum_c w_c`` over the cycles of ``values``."""
    return (sum(weights[c] * float(values[c]) for c in values)
            / sum(weights[c] for c in values))


def aggregate_metrics(per_cycle: Mapping[str, Mapping], weights: Mapping[str, float],
                      objective_settings: ObjectiveSettings, failed: bool = False) -> dict:
    """The design's figures from its per-cycle metrics (see the module docstring).

    Parameters
    ----------
    per_cycle : mapping
        ``{cycle name: metrics of that cycle's closed loop}``, in run order.
    weights : mapping
        ``{cycle name: w_c}``.
    objective_settings : ObjectiveSettings
        The objectives and the outer weights ``w_i`` of the totals.
    failed : bool
        The design failed on a cycle: the run-dependent objectives, the totals and the
        weighted means are NaN.
    """
    out: dict = {}
    for o in objective_settings.objectives():
        values = {c: m[o.name] for c, m in per_cycle.items() if o.name in m}
        if o.design_only:
            out[o.name] = float(next(iter(values.values()))) if values else math.nan
        else:
            out[o.name] = math.nan if failed or not values else _weighted_mean(values, weights)
    for name, exponent in TOTALS.items():
        out[name] = math.nan if failed else total_objective(out, objective_settings.weights,
                                                            exponent)
    for key in WEIGHTED_MEANS:
        values = {c: m[key] for c, m in per_cycle.items() if key in m}
        out[key] = math.nan if failed or not values else _weighted_mean(values, weights)
    violations: dict[str, float] = {}
    for metrics in per_cycle.values():
        for bound, value in metrics.get("max_violation", {}).items():
            violations[bound] = max(violations.get(bound, 0.0), float(value))
    out["max_violation"] = violations
    for key in COUNTERS:
        out[key] = sum(int(m.get(key, 0)) for m in per_cycle.values())
    timings = sorted({k for m in per_cycle.values() for k, v in m.items()
                      if k.endswith("_s") and isinstance(v, (int, float))})
    for key in timings:
        out[key] = sum(float(m.get(key, 0.0)) for m in per_cycle.values())
    out["cycle_weights"] = {c: float(weights[c]) for c in weights}
    out["per_cycle"] = {c: dict(m) for c, m in per_cycle.items()}
    return out


@dataclass(frozen=True)
class CycleSetResult:
    """One design evaluated over a :class:`CycleSet`.

    Attributes
    ----------
    status : {"ok", "failed"}
    reason : str
        ``"<cycle>: <reason>"`` of the first cycle that failed ("" when ok).
    metrics : dict
        :func:`aggregate_metrics` (``per_cycle`` holds each cycle's status, reason and
        metrics).
    runs : dict
        ``{cycle name: ClosedLoopResult}`` of the cycles that ran, in order.
    design : dict
        Plant design values by name.
    """

    status: str
    reason: str
    metrics: dict
    runs: dict[str, ClosedLoopResult] = field(default_factory=dict)
    design: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when every cycle finished."""
        return self.status == "ok"

    def metrics_json(self) -> dict:
        """The JSON document written as the aggregate ``metrics.json``."""
        return jsonable({"status": self.status, "reason": self.reason, "design": self.design,
                         **self.metrics})

    def save(self, folder: str | Path) -> Path:
        """Write each cycle's record into ``folder/<cycle>/`` (:meth:`ClosedLoopResult.save`)
        and the aggregate ``metrics.json`` into ``folder``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, run in self.runs.items():
            run.save(folder / name)
        (folder / "metrics.json").write_text(json.dumps(self.metrics_json(), indent=2) + "\n")
        return folder


def run_cycle_set(cycle_set: CycleSet, run_one: Callable[[DriveCycle], ClosedLoopResult],
                  objective_settings: ObjectiveSettings) -> CycleSetResult:
    """Run ``run_one`` on each cycle in order, stopping at the first failure (an exception
    of ``run_one`` is a failure of that cycle, its type and message the reason), and
    aggregate."""
    runs: dict[str, ClosedLoopResult] = {}
    per_cycle: dict[str, dict] = {}
    reason = ""
    for member in cycle_set.members:
        try:
            result = run_one(member.cycle)
        except Exception as exc:  # a design may break anything; name the cycle it broke on
            result = ClosedLoopResult.failure(f"{type(exc).__name__}: {exc}", 0.0)
        runs[member.name] = result
        per_cycle[member.name] = {"status": result.status, "reason": result.reason,
                                  **result.metrics}
        if not result.ok:
            reason = f"{member.name}: {result.reason}"
            break
    metrics = aggregate_metrics(per_cycle, cycle_set.weights, objective_settings,
                                failed=bool(reason))
    design = next((dict(r.design) for r in runs.values() if r.design), {})
    return CycleSetResult("failed" if reason else "ok", reason, metrics, runs, design)
