"""The manifest of a cross-cycle validation (TOML)::

    problem = "my_problem"            # the problem whose base design is validated
    base = "validate_base.toml"       # its simulation manifest (relative to this file)
    cycles = ["udds", "hwfet", "us06"]  # built-in names or CSV paths
    tolerances = [2e-6, 3e-6, 5e-6, 7e-6]  # plant rtol = atol of the reruns
    workers = 2                       # closed loops at a time (optional, default 2)

    [comparison]                      # optional: another problem's base design, same
    problem = "other_problem"         # cycles, the plant at its manifest's tolerance
    base = "../other_base.toml"

    [peaks]                           # optional: comparison rows, the largest upper end
    "battery temperature (degC)" = ["battery surface temperature"]  # of these bounds'
                                      # ranges (bound names, as in max_violation)
    [targets]                         # optional: what the base design's runs must meet
    mean_error_mph = { udds = 1.0 }   # mean speed error at most this, on these cycles
    mpc_failures = 0                  # on every cycle: MPC failures at most this,
    violation = 0.0                   # every bound's worst violation at most this,
    balance_residual_rel = 1e-4       # |energy audit balance_residual_rel| at most this,
    soc_delta_corr = 0.95             # prediction check soc_delta_corr at least this

Unknown keys, wrong types, a base manifest of another problem, an unknown cycle and a
peak bound neither problem declares are one-line :class:`ManifestError` s.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from ccdmpc.problem import get_problem
from ccdmpc.study.manifest_tables import (
    ManifestError,
    check_vehicle_limits,
    read_toml,
    resolve_cycle,
    typed,
)
from ccdmpc.study.simulation_manifest import load_simulation_manifest

_KEYS = {"problem", "base", "cycles", "tolerances", "workers", "comparison", "peaks",
         "targets"}
_COMPARISON_KEYS = {"problem", "base"}
_TARGET_KEYS = {"mean_error_mph", "mpc_failures", "violation", "balance_residual_rel",
                "soc_delta_corr"}


@dataclass(frozen=True)
class Targets:
    """What each run of the base design must meet (None: no target).

    Attributes
    ----------
    mean_error_mph : dict
        ``{cycle: largest mean absolute speed error, mph}``.
    mpc_failures : int or None
        Largest number of MPC failures, on every cycle.
    violation : float or None
        Largest worst violation of each bound, on every cycle.
    balance_residual_rel : float or None
        Largest absolute relative balance residual of the energy audit, on every cycle.
    soc_delta_corr : float or None
        Smallest correlation of the prediction check's planned and realised SOC changes.
    """

    mean_error_mph: dict[str, float] = field(default_factory=dict)
    mpc_failures: int | None = None
    violation: float | None = None
    balance_residual_rel: float | None = None
    soc_delta_corr: float | None = None


@dataclass(frozen=True)
class CycleValidationManifest:
    """A validated cross-cycle validation manifest (see the module docstring)."""

    path: Path
    problem: str
    base: Path
    cycles: tuple[str, ...]
    tolerances: tuple[float, ...]
    workers: int = 2
    comparison_problem: str | None = None
    comparison_base: Path | None = None
    peaks: dict[str, tuple[str, ...]] = field(default_factory=dict)
    targets: Targets = field(default_factory=Targets)


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    unknown = set(table) - allowed
    if unknown:
        raise ManifestError(f"{where}: unknown keys {sorted(unknown)}; expected "
                            f"{sorted(allowed)}")


def _base(table: dict, path: Path, where: str) -> tuple[str, Path]:
    """``(problem, base manifest path)`` of a table with ``problem`` and ``base``, the base
    manifest read and of that problem."""
    for key in ("problem", "base"):
        if key not in table:
            raise ManifestError(f"{where}: missing {key!r}")
        typed(where, key, table[key], str)
    base = Path(os.path.normpath(path.parent / table["base"]))
    manifest = load_simulation_manifest(base)
    if manifest.problem != table["problem"]:
        raise ManifestError(f"{where}: base {table['base']} is a manifest of problem "
                            f"{manifest.problem!r}, not {table['problem']!r}")
    return table["problem"], base


def _cycles(value, path: Path) -> tuple[str, ...]:
    where = f"{path}: cycles"
    if not isinstance(value, list) or not value:
        raise ManifestError(f"{where}: expected a list of cycle names, e.g. [\"udds\"]")
    names = tuple(typed(where, "cycle", v, str) for v in value)
    if len(set(names)) != len(names):
        raise ManifestError(f"{where}: a cycle is named twice in {list(names)}")
    for name in names:
        resolve_cycle(name, path.parent, where)
    return names


def _tolerances(value, path: Path) -> tuple[float, ...]:
    if not isinstance(value, list):
        raise ManifestError(f"{path}: tolerances must be a list of numbers > 0")
    tolerances = tuple(typed(f"{path}", "tolerances", v, float) for v in value)
    if not tolerances or not all(math.isfinite(t) and t > 0 for t in tolerances):
        raise ManifestError(f"{path}: tolerances must be a list of numbers > 0")
    return tolerances


def _targets(table, path: Path, cycles: tuple[str, ...]) -> Targets:
    where = f"{path}: [targets]"
    typed(str(path), "targets", table, dict)
    _check_keys(table, _TARGET_KEYS, where)
    errors = typed(where, "mean_error_mph", table.get("mean_error_mph", {}), dict)
    for cycle in errors:
        if cycle not in cycles:
            raise ManifestError(f"{where}: mean_error_mph names cycle {cycle!r}, which is "
                                f"not one of cycles {list(cycles)}")
    numbers = {k: typed(where, k, table[k], float) for k in
               ("violation", "balance_residual_rel", "soc_delta_corr") if k in table}
    failures = table.get("mpc_failures")
    return Targets(
        mean_error_mph={c: typed(where, f"mean_error_mph.{c}", v, float)
                        for c, v in errors.items()},
        mpc_failures=None if failures is None else typed(where, "mpc_failures", failures, int),
        **numbers)


def _peaks(table, path: Path, problems: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    where = f"{path}: [peaks]"
    typed(str(path), "peaks", table, dict)
    known = set()
    for problem in problems:
        known |= {b.name or b.state for b in get_problem(problem).control_spec().bounds}
    peaks = {}
    for label, names in table.items():
        if not isinstance(names, list) or not names:
            raise ManifestError(f"{where}: {label!r} must be a list of bound names")
        names = tuple(typed(where, label, n, str) for n in names)
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ManifestError(f"{where}: {label!r}: no problem of this manifest has a "
                                f"bound named {unknown[0]!r}")
        peaks[label] = names
    return peaks


def load_cycle_validation(path: str | Path) -> CycleValidationManifest:
    """Read and check a cross-cycle validation manifest; a bad one is one
    :class:`ManifestError` naming the file and the key."""
    path = Path(path)
    data = read_toml(path)
    _check_keys(data, _KEYS, str(path))
    for key in ("cycles", "tolerances"):
        if key not in data:
            raise ManifestError(f"{path}: missing {key!r}")
    problem, base = _base(data, path, str(path))
    cycles = _cycles(data["cycles"], path)
    tolerances = _tolerances(data["tolerances"], path)
    workers = typed(str(path), "workers", data.get("workers", 2), int)
    if workers < 1:
        raise ManifestError(f"{path}: workers must be >= 1, got {workers}")
    comparison = data.get("comparison")
    other = other_base = None
    if comparison is not None:
        typed(str(path), "comparison", comparison, dict)
        _check_keys(comparison, _COMPARISON_KEYS, f"{path}: [comparison]")
        other, other_base = _base(comparison, path, f"{path}: [comparison]")
    problems = (problem,) if other is None else (problem, other)
    drives = [resolve_cycle(c, path.parent, f"{path}: cycles") for c in cycles]
    for name in problems:
        check_vehicle_limits(get_problem(name).vehicle_limits, name, drives, str(path))
    return CycleValidationManifest(
        path=path, problem=problem, base=base, cycles=cycles, tolerances=tolerances,
        workers=workers, comparison_problem=other, comparison_base=other_base,
        peaks=_peaks(data.get("peaks", {}), path, problems),
        targets=_targets(data.get("targets", {}), path, cycles))
