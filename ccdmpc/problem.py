"""The problem contract: one typed :class:`Problem` per problem package, found by name.

A problem package exports ``PROBLEM = Problem(...)``: how to declare its system, its control
specification, the options of its controller design variables, the states its run figures
show and, optionally, the published figures its tables and validation page compare against
(:class:`Reference`), what its vehicle can reach (:class:`VehicleLimits`: drive cycles
loaded for the problem are checked against it) and a module declaring objectives of its own
(``objectives_module``). :func:`get_problem` finds it by name
(``"toys.battery_bus"``: a module of the bundled problems, :data:`PACKAGE`), by dotted
module name (a package of your own) or by folder path (a folder of ``problems/``, or any
folder with an ``__init__.py``). Every failure is one :class:`ProblemError` line.

This module imports nothing of ccdmpc: every layer that uses a problem stands above it.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

#: The import name of the bundled problems (the repository's ``problems/`` folder).
PACKAGE = "ccdmpc_problems"


class ProblemError(ValueError):
    """A problem cannot be found or does not provide what a study needs."""


@dataclass(frozen=True)
class Reference:
    """Published figures a problem's tables and validation page print beside its own.

    Attributes
    ----------
    source : str
        Who published them (one line).
    designs : mapping
        Per study role (``initial``, ``plant_only``, ``sequential``, ``simultaneous``):
        ``theta`` (plant values in declaration order), ``phi`` (controller values in
        :attr:`Problem.controller_choices` order), ``J_st``, ``J_sc``, ``J_en``, ``J_size``,
        ``J_tot_m1``, ``mph`` (mean tracking error) and ``generation`` (None: unknown).
    reductions : mapping
        Per role the reduction table's printed cells, one per :attr:`reduction_columns`.
    reduction_columns : tuple of str
        The metric of each cell of :attr:`reductions`.
    weights : mapping
        The outer weights w_i behind the published weighted objectives.
    plant_symbols : tuple of str
        Table labels of the plant design variables, in declaration order.
    controller_symbols : mapping
        Table label of each controller design variable.
    validation : mapping
        Printed published values of the validation run: ``mean_abs_speed_error_mph`` and
        ``max_violation`` (by bound name).
    validation_other_bounds : str
        What the validation page prints for a bound without a published value.
    validation_title : str
        Heading of the validation page.
    validation_notes : tuple of str
        Markdown lines closing the validation page.
    """

    source: str = ""
    designs: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    reductions: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    reduction_columns: tuple[str, ...] = ("J_st", "J_sc", "J_en", "J_size", "J_tot_m1")
    weights: Mapping[str, float] = field(default_factory=dict)
    plant_symbols: tuple[str, ...] = ()
    controller_symbols: Mapping[str, str] = field(default_factory=dict)
    validation: Mapping[str, Any] = field(default_factory=dict)
    validation_other_bounds: str = "-"
    validation_title: str = ""
    validation_notes: tuple[str, ...] = ()

    def reduction(self, role: str, metric: str) -> str:
        """The published reduction cell of ``metric`` for ``role`` ("-" if none)."""
        if role not in self.reductions or metric not in self.reduction_columns:
            return "-"
        return self.reductions[role][self.reduction_columns.index(metric)]


@dataclass(frozen=True)
class VehicleLimits:
    """What a problem's vehicle can reach; a drive cycle beyond it is refused when a manifest
    (or ``--cycle``) loads it for that problem, since it is most likely in other units.

    Attributes
    ----------
    top_speed_mps : float, optional
        Highest speed a cycle may ask, m/s (None: not checked).
    max_acceleration_mps2 : float, optional
        Steepest speed rise a cycle may ask between two consecutive samples, m/s^2 (None:
        not checked; decelerations are never checked).
    source : str
        Where the figures come from (one line).
    """

    top_speed_mps: float | None = None
    max_acceleration_mps2: float | None = None
    source: str = ""

    def __post_init__(self) -> None:
        for name in ("top_speed_mps", "max_acceleration_mps2"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool)
                                      or not isinstance(value, (int, float))
                                      or not (math.isfinite(value) and value > 0)):
                raise ProblemError(f"VehicleLimits.{name} must be a finite number > 0 or "
                                   f"None, got {value!r}")


@dataclass(frozen=True)
class Problem:
    """What a problem package provides (its ``PROBLEM``).

    Attributes
    ----------
    name : str
        Short name (``"toys.battery_bus"``).
    description : str
        One paragraph.
    build_system : callable
        ``build_system(**options) -> ccdmpc.graph.SystemBuilder``.
    control_spec : callable
        ``control_spec() -> ccdmpc.mpc.ControlSpec``.
    controller_choices : mapping
        Each controller design variable (an ``MPCSettings`` field) and its options, in the
        order studies list them.
    figure_states : tuple of str, optional
        Bounded states shown beside the tracked state in run figures (None: the first
        bounds of the control spec).
    reference : Reference, optional
        Published figures to compare against.
    vehicle_limits : VehicleLimits, optional
        Top speed and acceleration of the problem's vehicle; drive cycles loaded for the
        problem are checked against them (None: cycles are not checked).
    objectives_module : str, optional
        Dotted name of a module declaring objectives of the problem's own (its
        ``OBJECTIVES``, a sequence of ``ccdmpc.objectives.Objective``): every manifest of the
        problem computes them after the paper's four (None: only those four). A bundled
        problem's module is under ``ccdmpc_problems``.
    origin : str, optional
        The file the problem was loaded from (set by :func:`get_problem`; the model version
        hashes the files beside it).
    """

    name: str
    description: str
    build_system: Callable[..., Any]
    control_spec: Callable[[], Any]
    controller_choices: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    figure_states: tuple[str, ...] | None = None
    reference: Reference | None = None
    vehicle_limits: VehicleLimits | None = None
    objectives_module: str | None = None
    origin: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ProblemError(f"Problem name must be a non-empty string, got {self.name!r}")
        for attr in ("build_system", "control_spec"):
            if not callable(getattr(self, attr)):
                raise ProblemError(f"problem {self.name!r}: {attr} must be callable")
        choices = {}
        for variable, options in dict(self.controller_choices).items():
            values = tuple(float(o) for o in options)
            if not values or not all(math.isfinite(v) for v in values):
                raise ProblemError(f"problem {self.name!r}: controller choices of {variable!r} "
                                   f"must be finite numbers, got {options!r}")
            choices[str(variable)] = values
        object.__setattr__(self, "controller_choices", choices)
        if self.figure_states is not None:
            object.__setattr__(self, "figure_states", tuple(self.figure_states))
        if self.reference is not None and not isinstance(self.reference, Reference):
            raise ProblemError(f"problem {self.name!r}: reference must be a "
                               "ccdmpc.problem.Reference")
        if self.vehicle_limits is not None and not isinstance(self.vehicle_limits,
                                                              VehicleLimits):
            raise ProblemError(f"problem {self.name!r}: vehicle_limits must be a "
                               "ccdmpc.problem.VehicleLimits")
        if self.objectives_module is not None and not (
                isinstance(self.objectives_module, str) and self.objectives_module.strip()):
            raise ProblemError(f"problem {self.name!r}: objectives_module must be a dotted "
                               f"module name or None, got {self.objectives_module!r}")


def problems_package() -> ModuleType:
    """The bundled problems, imported as :data:`PACKAGE`.

    From a source checkout (``pyproject.toml`` beside the ``ccdmpc`` folder) its
    ``problems/`` folder is that package; otherwise the installed one is imported.
    """
    if PACKAGE in sys.modules:
        return sys.modules[PACKAGE]
    checkout = Path(__file__).resolve().parent.parent
    source = checkout / "problems"
    if (checkout / "pyproject.toml").is_file() and (source / "__init__.py").is_file():
        spec = importlib.util.spec_from_file_location(
            PACKAGE, source / "__init__.py", submodule_search_locations=[str(source)])
        module = importlib.util.module_from_spec(spec)
        sys.modules[PACKAGE] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[PACKAGE]
            raise
        return module
    try:
        return importlib.import_module(PACKAGE)
    except ModuleNotFoundError:
        raise ProblemError(f"the bundled problems ({PACKAGE}) are not installed") from None


def _import_folder(folder: Path) -> ModuleType:
    bundled = [Path(p).resolve() for p in problems_package().__path__]
    if folder.parent in bundled:
        return importlib.import_module(f"{PACKAGE}.{folder.name}")
    module_name = f"ccdmpc_problem_{folder.name}"
    spec = importlib.util.spec_from_file_location(
        module_name, folder / "__init__.py", submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    spec.loader.exec_module(module)
    return module


def _import_name(name: str) -> ModuleType:
    problems_package()
    candidates = [f"{PACKAGE}.{name}", name]
    for dotted in candidates:
        try:
            return importlib.import_module(dotted)
        except ModuleNotFoundError as exc:
            if exc.name is None or not dotted.startswith(exc.name):
                raise
    raise ProblemError(f"unknown problem {name!r} (looked for {' and '.join(candidates)})")


def get_problem(name_or_path: str) -> Problem:
    """The :class:`Problem` of a bundled name, a dotted module or a package folder.

    Raises
    ------
    ProblemError
        Nothing of that name or path can be imported, or it exports no ``PROBLEM``.
    """
    candidate = Path(name_or_path)
    if candidate.is_dir() and (candidate / "__init__.py").is_file():
        module = _import_folder(candidate.resolve())
    else:
        module = _import_name(name_or_path)
    problem = getattr(module, "PROBLEM", None)
    if problem is None:
        raise ProblemError(f"problem {name_or_path!r}: {module.__name__} exports no PROBLEM "
                           "(a ccdmpc.problem.Problem)")
    if not isinstance(problem, Problem):
        raise ProblemError(f"problem {name_or_path!r}: {module.__name__}.PROBLEM is a "
                           f"{type(problem).__name__}, not a ccdmpc.problem.Problem")
    return dataclasses.replace(problem, origin=getattr(module, "__file__", None))
