"""Simulation manifests (TOML) for ``ccdmpc simulate``: typed, validated, unknown keys
rejected (the parts every manifest shares: :mod:`ccdmpc.study.manifest_tables`).

A simulation manifest::

    [run]
    problem = "toys.battery_bus"  # a problem in problems/ (or a path to one)
    cycle = "udds"           # built-in cycle name, or a CSV path relative to the manifest
    # or, instead of cycle, several cycles with weights (one closed loop each, one score):
    # cycles = { udds = 1.0, hwfet = 1.0, "my_cycle.csv" = 2.0 }
    until_s = 60.0           # optional: stop early (every cycle of a cycle set)

    [design]                 # plant design variables by name (others: nominal)
    [controller]             # MPCSettings fields: dt_s, epsilon, tracking_weight, ...
    [plant]                  # PlantSettings fields: rtol, atol, max_step_s
    [objectives]             # sample_interval_s, energy_sample_interval_s, w_<objective>,
                             # module = "my_pkg.my_objectives" (objectives of one's own)
    [limits]                 # ClosedLoopSettings fields except until_s
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from ccdmpc.closedloop.cycle import DriveCycle
from ccdmpc.closedloop.loop import ClosedLoopSettings
from ccdmpc.integrate.plant import PlantSettings
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.objectives.settings import ObjectiveSettings
from ccdmpc.problem import get_problem
from ccdmpc.study.cycle_set import CycleSet
from ccdmpc.study.manifest_tables import (
    ManifestError,
    check_sections,
    check_vehicle_limits,
    objective_settings_from_table,
    parse_design_table,
    parse_run_table,
    read_toml,
    resolve_cycle,
    run_cycles,
    settings_from_table,
)


@dataclass(frozen=True)
class SimulationManifest:
    """A validated simulation manifest: one ``cycle``, or a ``cycle_set`` (then ``cycle`` is
    None)."""

    path: Path
    problem: str
    cycle: DriveCycle | None
    design: dict[str, float] = field(default_factory=dict)
    controller: MPCSettings = field(default_factory=MPCSettings)
    plant: PlantSettings = field(default_factory=PlantSettings)
    objectives: ObjectiveSettings = field(default_factory=ObjectiveSettings)
    limits: ClosedLoopSettings = field(default_factory=ClosedLoopSettings)
    cycle_set: CycleSet | None = None


def load_simulation_manifest(path: str | Path, cycle_override: str | None = None,
                             until_override: float | None = None) -> SimulationManifest:
    """Read and validate a simulation manifest."""
    path = Path(path)
    data = read_toml(path)
    check_sections(data, ("run", "design", "controller", "plant", "objectives", "limits"),
                    path)
    run = parse_run_table(data, path)
    where = f"{path}: [run]"
    if cycle_override is not None:  # one cycle instead of the manifest's cycle or cycles
        run = {**run, "cycle": resolve_cycle(cycle_override, Path.cwd(), "--cycle"),
               "cycle_set": None}
        where = f"--cycle {cycle_override}"
    if until_override is not None and run["cycle_set"] is not None:
        raise ManifestError(f"--until: {path} runs several cycles "
                            f"({', '.join(run['cycle_set'].names)}); --until cuts one cycle "
                            "only: set [run] until_s to cut each of them, or pick one with "
                            "--cycle")
    until = until_override if until_override is not None else run.get("until_s")
    limits_table = dict(data.get("limits", {}))
    limits = settings_from_table(ClosedLoopSettings, limits_table, f"{path}: [limits]",
                                 exclude=("until_s",))
    limits = dataclasses.replace(limits, until_s=until)
    manifest = SimulationManifest(
        path=path, problem=run["problem"], cycle=run["cycle"],
        design=parse_design_table(data.get("design", {}), f"{path}: [design]"),
        controller=settings_from_table(MPCSettings, data.get("controller", {}),
                                       f"{path}: [controller]"),
        plant=settings_from_table(PlantSettings, data.get("plant", {}), f"{path}: [plant]"),
        objectives=objective_settings_from_table(
            data.get("objectives", {}), f"{path}: [objectives]",
            get_problem(run["problem"]).objectives_module),
        limits=limits, cycle_set=run["cycle_set"],
    )
    check_vehicle_limits(get_problem(run["problem"]).vehicle_limits, run["problem"],
                         run_cycles(run), where)
    return manifest
