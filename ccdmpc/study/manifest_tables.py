"""What every manifest (simulation, study, validation) shares: the one-line
:class:`ManifestError`, typed values, settings dataclasses read from TOML tables with
unknown keys rejected, and the ``[run]`` table with its cycle or cycles.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

from ccdmpc.closedloop.cycle import CycleError, DriveCycle
from ccdmpc.objectives.settings import MODULE_KEY, ObjectiveSettings
from ccdmpc.problem import VehicleLimits
from ccdmpc.study.cycle_set import CycleSet, WeightedCycle


class ManifestError(ValueError):
    """A manifest is malformed; the message names the file, the field and what was expected."""


def typed(where: str, key: str, value: Any, expected: type | tuple) -> Any:
    """``value`` if it is of the ``expected`` type (an int passes as a float), else a
    :class:`ManifestError` naming ``where`` and ``key``."""
    if isinstance(value, bool) and expected is not bool and bool not in (
            expected if isinstance(expected, tuple) else (expected,)):
        raise ManifestError(f"{where}: {key} must be {_type_name(expected)}, got {value!r}")
    if expected is float and isinstance(value, int):
        return float(value)
    if not isinstance(value, expected):
        raise ManifestError(f"{where}: {key} must be {_type_name(expected)}, got {value!r}")
    return value


def _type_name(expected) -> str:
    if isinstance(expected, tuple):
        return " or ".join(_type_name(e) for e in expected)
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false",
            dict: "a table"}.get(expected, expected.__name__)


def settings_from_table(cls, table: dict, where: str, exclude: tuple[str, ...] = ()):
    """Build a settings dataclass from a TOML table; unknown keys and bad types are errors."""
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name not in exclude}
    values = {}
    for key, value in table.items():
        if key not in fields:
            raise ManifestError(f"{where}: unknown key {key!r}; expected one of "
                                f"{sorted(fields)}")
        default = fields[key].default
        if isinstance(default, bool):
            expected = bool
        elif isinstance(default, float) or default is None:
            expected = float
        elif isinstance(default, int):
            expected = int
        else:
            expected = type(default)
        values[key] = typed(where, key, value, expected)
    try:
        return cls(**values)
    except (ValueError, TypeError) as exc:
        raise ManifestError(f"{where}: {exc}") from None


def objective_settings_from_table(table: dict, where: str,
                                  problem_module: str | None = None) -> ObjectiveSettings:
    """:class:`ObjectiveSettings` from an ``[objectives]`` table: the two sample intervals,
    ``module`` (the dotted name of an objective module, a string) and a ``w_<short name>``
    weight (a number) per objective - the paper's, then those of ``problem_module`` (the
    problem's ``objectives_module``) and of ``module``."""
    modules = (problem_module,) if problem_module else ()
    if MODULE_KEY in table:
        modules = (*modules, typed(where, MODULE_KEY, table[MODULE_KEY], str))
    try:
        keys = ObjectiveSettings.table_keys(modules)
    except ValueError as exc:  # a module that cannot be used
        raise ManifestError(f"{where}: {exc}") from None
    for key in table:
        if key not in keys:
            hint = (f" (the weight of an objective module's objective? name the module: "
                    f"{MODULE_KEY} = \"my_pkg.my_objectives\")"
                    if key.startswith("w_") and MODULE_KEY not in table else "")
            raise ManifestError(f"{where}: unknown key {key!r}; expected one of "
                                f"{sorted(keys)}{hint}")
    values = {k: typed(where, k, v, float) for k, v in table.items() if k != MODULE_KEY}
    try:
        return ObjectiveSettings.from_table(values, modules)
    except (ValueError, TypeError) as exc:
        raise ManifestError(f"{where}: {exc}") from None


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file or raise a one-line :class:`ManifestError`."""
    path = Path(path)
    if not path.is_file():
        raise ManifestError(f"{path}: manifest not found")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ManifestError(f"{path}: malformed TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ManifestError(f"{path}: not a UTF-8 text file") from None


def resolve_cycle(value: str, base: Path, where: str) -> DriveCycle:
    """A built-in cycle name or a CSV path (relative to ``base``)."""
    try:
        if value.endswith(".csv") or "/" in value:
            path = Path(value)
            if not path.is_absolute():
                path = base / path
            return DriveCycle.from_csv(path)
        return DriveCycle.builtin(value)
    except CycleError as exc:
        raise ManifestError(f"{where}: cycle: {exc}") from None


def parse_cycle_set(value, base: Path, where: str) -> CycleSet:
    """``[run] cycles``: a table of two or more ``cycle = weight`` (a built-in name or a
    quoted CSV path relative to ``base``; weights finite and > 0)."""
    example = "e.g. cycles = { udds = 1.0, hwfet = 1.0 }"
    if not isinstance(value, dict):
        raise ManifestError(f"{where}: cycles must be a table of cycle = weight, {example}")
    if len(value) < 2:
        raise ManifestError(f"{where}: cycles needs two or more cycles, got {len(value)} "
                            "(for one, use cycle = \"name\")")
    members = []
    for key, weight in value.items():
        if isinstance(weight, dict):
            raise ManifestError(f"{where}: cycles.{key}: expected a weight, got a table "
                                "(quote a CSV path: \"my_cycle.csv\" = 1.0)")
        weight = typed(where, f"cycles.{key} weight", weight, float)
        if not (math.isfinite(weight) and weight > 0):
            raise ManifestError(f"{where}: cycles.{key}: weight must be a number > 0, "
                                f"got {weight!r}")
        members.append(WeightedCycle(resolve_cycle(key, base, f"{where} cycles.{key}"),
                                     weight))
    try:
        return CycleSet(tuple(members))
    except ValueError as exc:
        raise ManifestError(f"{where}: cycles: {exc}") from None


def check_vehicle_limits(limits: VehicleLimits | None, problem: str, cycles, where: str) -> None:
    """Refuse a cycle beyond what ``problem``'s vehicle reaches (``limits`` None: none)."""
    if limits is None:
        return
    for cycle in cycles:
        try:
            cycle.check_limits(limits.top_speed_mps, limits.max_acceleration_mps2,
                               f"the vehicle of problem {problem!r}")
        except CycleError as exc:
            raise ManifestError(f"{where}: cycle {exc}") from None


def run_cycles(run: dict) -> tuple[DriveCycle, ...]:
    """The cycles of a parsed ``[run]`` table (:func:`parse_run_table`), in order."""
    if run["cycle_set"] is not None:
        return tuple(m.cycle for m in run["cycle_set"].members)
    return (run["cycle"],)


def check_sections(data: dict, allowed: tuple[str, ...], where: Path) -> None:
    """Every top-level key of ``data`` is an allowed section and a table."""
    for key, value in data.items():
        if key not in allowed:
            raise ManifestError(f"{where}: unknown section [{key}]; expected one of "
                                f"{list(allowed)}")
        if not isinstance(value, dict):
            raise ManifestError(f"{where}: {key} must be a table ([{key}])")


def parse_run_table(data: dict, path: Path, extra: tuple[str, ...] = ()) -> dict:
    """Validate ``[run]``: problem (required), cycle or cycles, until_s.

    Returns ``problem``, ``cycle`` (a DriveCycle, None with ``cycles``), ``cycle_set`` (a
    :class:`CycleSet`, None without ``cycles``) and ``until_s`` if given.
    """
    run = data.get("run")
    if run is None:
        raise ManifestError(f"{path}: missing section [run]")
    allowed = ("problem", "cycle", "cycles", "until_s", *extra)
    for key in run:
        if key not in allowed:
            raise ManifestError(f"{path}: [run] unknown key {key!r}; expected one of "
                                f"{list(allowed)}")
    if "problem" not in run:
        raise ManifestError(f"{path}: [run] missing key 'problem'")
    typed(f"{path}: [run]", "problem", run["problem"], str)
    if "cycles" in run:
        if "cycle" in run:
            raise ManifestError(f"{path}: [run] cycle and cycles are both given; give cycle "
                                "(one cycle) or cycles (several, with weights)")
        out = {"problem": run["problem"], "cycle": None,
               "cycle_set": parse_cycle_set(run["cycles"], path.parent, f"{path}: [run]")}
    else:
        cycle_name = typed(f"{path}: [run]", "cycle", run.get("cycle", "udds"), str)
        out = {"problem": run["problem"], "cycle_set": None,
               "cycle": resolve_cycle(cycle_name, path.parent, f"{path}: [run]")}
    if "until_s" in run:
        until = typed(f"{path}: [run]", "until_s", run["until_s"], float)
        if not until > 0:
            raise ManifestError(f"{path}: [run] until_s must be > 0, got {until}")
        out["until_s"] = until
    return out


def parse_design_table(table: dict, where: str) -> dict[str, float]:
    """Design values by name: numbers only (bounds are checked against the problem)."""
    return {k: typed(where, k, v, float) for k, v in table.items()}
