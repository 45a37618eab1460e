"""Study manifests (TOML) for ``ccdmpc optimize``: strict, typed, checked against the problem.

::

    [study]                  # optional
    name = "plant_only"      # default: the file name without .toml
    description = "..."

    [run]                    # as in a simulation manifest: problem, cycle or cycles,
                             # until_s
    [controller]             # MPCSettings fields except the design variables
    [plant]                  # PlantSettings fields
    [objectives]             # sample_interval_s, energy_sample_interval_s, w_<objective>,
                             # module = "my_pkg.my_objectives" (objectives of one's own)

    [algorithm]
    name = "ga"              # "ga" | "nsga2"
    pop_size = 60
    n_gen = 30
    seed = 1
    objectives = ["J_tot_m4"]   # ga: exactly one (default J_tot_m4); nsga2: two or more

    [variables]
    free = ["battery_heat_exchanger_size", "dt_s"]   # what the optimizer changes
    fixed = { epsilon = 0.25, tracking_weight = 100 }  # a value for each other variable
    from_study = { study = "plant_only", variables = ["..."] }  # or: take the best design
                                                     # of another study in the same store

    [execution]
    workers = 2              # evaluations at a time
    backend = "processes"    # "processes" | "dask"
    scheduler = "tcp://..."  # dask only; default: a LocalCluster of `workers` processes
    store = "../results/studies.sqlite"   # relative to this file
    wall_time_limit_s = 3600.0            # per evaluation (optional)
    max_mpc_failures = 100                # per evaluation (optional)

The design variables are the problem's plant variables (``graph.design_variables``) and its
controller variables (``Problem.controller_choices``: ``MPCSettings`` fields such as ``dt_s``,
``epsilon``, ``tracking_weight``, each with its options); each must be exactly one of free,
fixed or from_study. Errors are :class:`ManifestError`
naming the file, the field and what was expected.
"""

from __future__ import annotations

import dataclasses
import os
import re
from dataclasses import dataclass
from pathlib import Path

from ccdmpc.closedloop.cycle import DriveCycle
from ccdmpc.closedloop.loop import ClosedLoopSettings
from ccdmpc.design.problem import ALGORITHMS
from ccdmpc.design.space import ChoiceVariable, RealVariable
from ccdmpc.integrate.plant import PlantSettings
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.objectives import ObjectiveSettings, minimizable_metrics
from ccdmpc.study.cycle_set import CycleSet
from ccdmpc.study.executors import BACKENDS
from ccdmpc.study.manifest_tables import (
    ManifestError,
    check_sections,
    check_vehicle_limits,
    objective_settings_from_table,
    parse_run_table,
    read_toml,
    run_cycles,
    settings_from_table,
    typed,
)
from ccdmpc.study.versions import canonical, cycle_digest, digest

SECTIONS = ("study", "run", "controller", "plant", "objectives", "algorithm", "variables",
            "execution")
DEFAULT_STORE = Path("results") / "studies.sqlite"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class AlgorithmSettings:
    """``[algorithm]``."""

    name: str
    pop_size: int
    n_gen: int
    seed: int
    objectives: tuple[str, ...]


@dataclass(frozen=True)
class FromStudy:
    """Variables whose values are the best design of another study in the same store."""

    study: str
    variables: tuple[str, ...]


@dataclass(frozen=True)
class VariableSettings:
    """``[variables]``."""

    free: tuple[str, ...]
    fixed: dict[str, float]
    from_study: FromStudy | None = None


@dataclass(frozen=True)
class ExecutionSettings:
    """``[execution]`` (workers and backend do not change results)."""

    workers: int = 2
    backend: str = "processes"
    scheduler: str | None = None
    store: Path = DEFAULT_STORE


@dataclass(frozen=True)
class StudyManifest:
    """A validated study manifest: one ``cycle``, or a ``cycle_set`` (then ``cycle`` is
    None)."""

    path: Path
    text: str
    name: str
    description: str
    problem: str
    cycle: DriveCycle | None
    controller: MPCSettings
    plant: PlantSettings
    objectives: ObjectiveSettings
    limits: ClosedLoopSettings
    algorithm: AlgorithmSettings
    variables: VariableSettings
    execution: ExecutionSettings
    design_variables: tuple  # the problem's plant DesignVariable declarations
    controller_choices: dict  # the problem's controller design variables and their options
    cycle_set: CycleSet | None = None

    def settings(self) -> dict:
        """Everything an evaluation depends on besides the design and the versions.

        One cycle: its name and a hash of its samples under ``cycle``. A cycle set: under
        ``cycles`` (instead of ``cycle``) each cycle's name, samples hash and weight, in the
        manifest's order.
        """
        controller = {f.name: getattr(self.controller, f.name)
                      for f in dataclasses.fields(MPCSettings)
                      if f.name not in self.controller_choices}
        if self.cycle_set is None:
            cycles = {"cycle": cycle_digest(self.cycle)}
        else:
            cycles = {"cycles": [{**cycle_digest(m.cycle), "weight": float(m.weight)}
                                 for m in self.cycle_set.members]}
        return {"problem": self.problem, **cycles,
                "until_s": self.limits.until_s, "controller": canonical(controller),
                "plant": canonical(self.plant), "objectives": canonical(self.objectives),
                "limits": {"max_mpc_failures": self.limits.max_mpc_failures,
                           "wall_time_limit_s": self.limits.wall_time_limit_s}}

    def settings_hash(self) -> str:
        """Hash of :meth:`settings` (part of every evaluation key)."""
        return digest(self.settings())


def _keys(table: dict, where: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()):
    for key in table:
        if key not in allowed:
            raise ManifestError(f"{where} unknown key {key!r}; expected one of {list(allowed)}")
    for key in required:
        if key not in table:
            raise ManifestError(f"{where} missing key {key!r}")


def _int(where: str, key: str, value, minimum: int) -> int:
    value = typed(where, key, value, int)
    if value < minimum:
        raise ManifestError(f"{where} {key} must be an integer >= {minimum}, got {value}")
    return value


def _strings(where: str, key: str, value) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ManifestError(f"{where} {key} must be a list of strings, got {value!r}")
    seen = set()
    for v in value:
        if v in seen:
            raise ManifestError(f"{where} {key} lists {v!r} twice")
        seen.add(v)
    return tuple(value)


def parse_algorithm(table: dict, path: Path,
                    minimizable: tuple[str, ...] | None = None) -> AlgorithmSettings:
    """Validate ``[algorithm]``; its objectives must be among ``minimizable`` (default: the
    paper's objectives, the totals and the mean error, :func:`minimizable_metrics`)."""
    minimizable = minimizable if minimizable is not None else minimizable_metrics()
    where = f"{path}: [algorithm]"
    _keys(table, where, ("name", "pop_size", "n_gen", "seed", "objectives"),
          ("name", "pop_size", "n_gen", "seed"))
    name = typed(where, "name", table["name"], str)
    if name not in ALGORITHMS:
        raise ManifestError(f"{where} name: unknown algorithm {name!r}; expected one of "
                            f"{list(ALGORITHMS)}")
    pop_size = _int(where, "pop_size", table["pop_size"], 2)
    n_gen = _int(where, "n_gen", table["n_gen"], 1)
    seed = _int(where, "seed", table["seed"], 0)
    if "objectives" in table:
        objectives = _strings(where, "objectives", table["objectives"])
    elif name == "ga":
        objectives = ("J_tot_m4",)
    else:
        raise ManifestError(f"{where} missing key 'objectives' (nsga2 needs a list of two or "
                            f"more of {list(minimizable)})")
    for objective in objectives:
        if objective not in minimizable:
            hint = (" (an objective module's? name the module in [objectives]: module = "
                    "\"my_pkg.my_objectives\")" if objective.startswith("J_") else "")
            raise ManifestError(f"{where} objectives: unknown objective {objective!r}; "
                                f"expected names among {list(minimizable)}{hint}")
    if name == "ga" and len(objectives) != 1:
        raise ManifestError(f"{where} objectives: ga minimizes exactly one objective, got "
                            f"{list(objectives)} (use nsga2 for several)")
    if name == "nsga2" and len(objectives) < 2:
        raise ManifestError(f"{where} objectives: nsga2 needs two or more objectives, got "
                            f"{list(objectives)}")
    return AlgorithmSettings(name, pop_size, n_gen, seed, objectives)


def parse_execution(table: dict, path: Path) -> tuple[ExecutionSettings, dict]:
    """Validate ``[execution]``; also returns the per-evaluation limits."""
    where = f"{path}: [execution]"
    _keys(table, where, ("workers", "backend", "scheduler", "store", "wall_time_limit_s",
                         "max_mpc_failures"))
    workers = _int(where, "workers", table.get("workers", 2), 1)
    backend = typed(where, "backend", table.get("backend", "processes"), str)
    if backend not in BACKENDS:
        raise ManifestError(f"{where} backend: unknown backend {backend!r}; expected one of "
                            f"{list(BACKENDS)}")
    scheduler = None
    if "scheduler" in table:
        scheduler = typed(where, "scheduler", table["scheduler"], str)
        if backend != "dask":
            raise ManifestError(f"{where} scheduler is only used with backend = \"dask\"")
    store = DEFAULT_STORE
    if "store" in table:
        text = typed(where, "store", table["store"], str)
        if not text.strip():
            raise ManifestError(f"{where} store must be a file path, got {text!r}")
        store = Path(os.path.normpath(Path(text) if Path(text).is_absolute()
                                      else path.parent / text))
    limits = {}
    if "wall_time_limit_s" in table:
        limit = typed(where, "wall_time_limit_s", table["wall_time_limit_s"], float)
        if not limit > 0:
            raise ManifestError(f"{where} wall_time_limit_s must be > 0, got {limit}")
        limits["wall_time_limit_s"] = limit
    if "max_mpc_failures" in table:
        limits["max_mpc_failures"] = _int(where, "max_mpc_failures",
                                          table["max_mpc_failures"], 0)
    return ExecutionSettings(workers, backend, scheduler, store), limits


def design_space_variables(design_variables, controller_choices) -> list:
    """Plant reals (model order) then the controller choices."""
    return ([RealVariable(d.name, float(d.lower), float(d.upper)) for d in design_variables]
            + [ChoiceVariable(n, opts) for n, opts in controller_choices.items()])


def parse_variables(table: dict, path: Path, design_variables,
                    controller_choices) -> VariableSettings:
    """Validate ``[variables]`` against the problem's plant and controller variables."""
    where = f"{path}: [variables]"
    _keys(table, where, ("free", "fixed", "from_study"), ("free",))
    known = {v.name: v for v in design_space_variables(design_variables, controller_choices)}
    free = _strings(where, "free", table["free"])
    if not free:
        raise ManifestError(f"{where} free: at least one variable must be free")
    fixed_table = table.get("fixed", {})
    if not isinstance(fixed_table, dict):
        raise ManifestError(f"{where} fixed must be a table of name = value")
    fixed = {}
    for name, value in fixed_table.items():
        if name not in known:
            raise ManifestError(f"{where} fixed.{name}: unknown design variable; expected one "
                                f"of {list(known)}")
        value = typed(where, f"fixed.{name}", value, float)
        expected = known[name].check(value)
        if expected:
            raise ManifestError(f"{where} fixed.{name} = {value:g}: expected {expected}")
        fixed[name] = value
    from_study = None
    if "from_study" in table:
        fs = table["from_study"]
        fwhere = f"{where} from_study"
        if not isinstance(fs, dict):
            raise ManifestError(f"{fwhere} must be a table {{ study = \"name\", variables = "
                                "[...] }")
        _keys(fs, f"{fwhere}:", ("study", "variables"), ("study",))
        study = typed(fwhere, "study", fs["study"], str)
        plant = tuple(d.name for d in design_variables)
        names = _strings(fwhere, "variables", fs.get("variables", list(plant)))
        from_study = FromStudy(study, names)
    from_names = from_study.variables if from_study else ()
    for name in (*free, *from_names):
        if name not in known:
            raise ManifestError(f"{where} unknown design variable {name!r}; expected one of "
                                f"{list(known)}")
    groups = {"free": set(free), "fixed": set(fixed), "from_study": set(from_names)}
    for name in known:
        inside = [g for g, names in groups.items() if name in names]
        if len(inside) > 1:
            raise ManifestError(f"{where} {name} is in both {inside[0]} and {inside[1]}; "
                                "each variable must be exactly one of free, fixed, from_study")
        if not inside:
            raise ManifestError(f"{where} {name} is neither free, fixed nor from_study")
    return VariableSettings(free, fixed, from_study)


def load_study_manifest(path: str | Path) -> StudyManifest:
    """Read and validate a study manifest (loads the problem to check the variables)."""
    from ccdmpc.study.evaluate import composed_problem

    path = Path(path)
    data = read_toml(path)
    check_sections(data, SECTIONS, path)
    for section in ("algorithm", "variables"):
        if section not in data:
            raise ManifestError(f"{path}: missing section [{section}]")
    study = data.get("study", {})
    _keys(study, f"{path}: [study]", ("name", "description"))
    name = typed(f"{path}: [study]", "name", study.get("name", path.stem), str)
    if not _NAME.match(name):
        raise ManifestError(f"{path}: [study] name {name!r}: expected letters, digits, '_', "
                            "'.', '-'")
    description = typed(f"{path}: [study]", "description", study.get("description", ""), str)
    run = parse_run_table(data, path)
    composed = composed_problem(run["problem"])
    check_vehicle_limits(composed.problem.vehicle_limits, run["problem"], run_cycles(run),
                         f"{path}: [run]")
    choices = composed.problem.controller_choices
    controller_table = data.get("controller", {})
    for key in controller_table:
        if key in choices:
            raise ManifestError(f"{path}: [controller] {key} is a controller design variable: "
                                "set it under [variables] (free or fixed)")
    controller = settings_from_table(MPCSettings, controller_table, f"{path}: [controller]")
    plant = settings_from_table(PlantSettings, data.get("plant", {}), f"{path}: [plant]")
    objectives = objective_settings_from_table(data.get("objectives", {}),
                                               f"{path}: [objectives]",
                                               composed.problem.objectives_module)
    algorithm = parse_algorithm(data["algorithm"], path, objectives.minimizable_metrics())
    execution, limit_values = parse_execution(data.get("execution", {}), path)
    limits = ClosedLoopSettings(until_s=run.get("until_s"), **limit_values)
    design_variables = tuple(composed.graph.design_variables)
    variables = parse_variables(data["variables"], path, design_variables, choices)
    return StudyManifest(path=path, text=path.read_text(), name=name, description=description,
                         problem=run["problem"], cycle=run["cycle"],
                         cycle_set=run["cycle_set"], controller=controller,
                         plant=plant, objectives=objectives, limits=limits, algorithm=algorithm,
                         variables=variables, execution=execution,
                         design_variables=design_variables,
                         controller_choices=dict(choices))
