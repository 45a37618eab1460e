"""The roughness report's runs: tolerance reruns of sampled designs and phi_3 sweeps.

A robustness manifest (``experiments/robustness/robustness.toml``) names a design table
(a CSV of every plant and controller value, one design a row), the plant tolerances of the
reruns and the phi_3 sweeps. :func:`plan_runs` turns it into runs; :func:`run_all` runs
the missing ones on a pool of worker processes, each written to ``<out>/runs/<key>.json``
as it finishes (its figures and the evaluation version), so a killed report resumes and
a finished run is never repeated. :mod:`ccdmpc.results.robustness_report` reads those
files; it never simulates.
"""

from __future__ import annotations

import csv
import json
import multiprocessing
import os
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ccdmpc.study.manifest_tables import ManifestError

#: The figures each run keeps (metrics keys; the energy audit's and the prediction
#: check's as ``audit.<key>`` / ``check.<key>``).
KEPT = ("status", "reason", "J_st", "J_sc", "J_en", "J_size", "J_tot_m1", "J_tot_m4",
        "mean_abs_speed_error_mph", "mpc_calls", "mpc_failures", "mpc_retries", "plant_steps",
        "plant_rhs", "wall_s", "plant_s", "mpc_wall_s")
KEPT_AUDIT = ("balance_residual_rel", "brake_during_traction_MJ", "brake_MJ",
              "generator_motoring_MJ")
KEPT_CHECK = ("soc_delta_corr", "soc_delta_bias_rel", "battery_current_corr")

_MANIFEST_KEYS = {"problem", "cycle", "designs", "tolerances", "workers", "sweep",
                  "divergence"}
_DIVERGENCE_KEYS = {"designs", "tolerance"}
_SWEEP_KEYS = {"plants", "epsilon", "dt_s", "tracking_weight", "extra_plants"}


@dataclass(frozen=True)
class Run:
    """One closed-loop evaluation of the report: a design at one plant tolerance."""

    key: str
    design: str
    plant: dict[str, float]
    controller: dict[str, float]
    tolerance: float | None  # None: the plant's default rtol = atol
    group: str  # "rerun" or "sweep"
    keep_trajectories: bool = False  # for the divergence analysis


@dataclass(frozen=True)
class RobustnessManifest:
    """The report's sample, reruns and sweeps (see the module docstring)."""

    path: Path
    problem: str
    cycle: str
    designs: dict[str, dict[str, float]]
    tolerances: tuple[float, ...]
    workers: int
    sweep_plants: dict[str, dict[str, float]] = field(default_factory=dict)
    sweep_epsilon: float = 0.25
    sweep_dt_s: tuple[float, ...] = ()
    sweep_weights: tuple[float, ...] = ()
    divergence_designs: tuple[str, ...] = ()
    divergence_tolerance: float = 3e-6


def read_designs(path: Path, controller_names: tuple[str, ...]) -> dict[str, dict]:
    """``{name: {variable: value}}`` from a design table (a ``name`` column, then one
    column per plant and controller variable)."""
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows or "name" not in rows[0]:
        raise ManifestError(f"{path}: a design table needs a 'name' column and a row")
    designs = {}
    for line, row in enumerate(rows, start=2):
        name = row.pop("name")
        try:
            designs[name] = {k: float(v) for k, v in row.items()}
        except ValueError as exc:
            raise ManifestError(f"{path}:{line}: {exc}") from None
        missing = [c for c in controller_names if c not in designs[name]]
        if missing:
            raise ManifestError(f"{path}:{line}: no value for {missing}")
    return designs


def load_manifest(path: str | Path) -> RobustnessManifest:
    """Read and check a robustness manifest; a bad one is one :class:`ManifestError`."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ManifestError(f"{path}: {exc}") from None
    unknown = set(data) - _MANIFEST_KEYS
    if unknown:
        raise ManifestError(f"{path}: unknown keys {sorted(unknown)}; expected "
                            f"{sorted(_MANIFEST_KEYS)}")
    for key in ("problem", "cycle", "designs", "tolerances"):
        if key not in data:
            raise ManifestError(f"{path}: missing {key!r}")
    tolerances = tuple(float(t) for t in data["tolerances"])
    if not tolerances or min(tolerances) <= 0:
        raise ManifestError(f"{path}: tolerances must be a list of numbers > 0")
    controller = ("dt_s", "epsilon", "tracking_weight")
    designs = read_designs(path.parent / data["designs"], controller)
    sweep = data.get("sweep", {})
    unknown = set(sweep) - _SWEEP_KEYS
    if unknown:
        raise ManifestError(f"{path}: [sweep] unknown keys {sorted(unknown)}")
    plants = {}
    extra = sweep.get("extra_plants", {})
    for name in sweep.get("plants", []):
        if name in extra:
            plants[name] = {k: float(v) for k, v in extra[name].items()}
        elif name in designs:
            plants[name] = {k: v for k, v in designs[name].items() if k not in controller}
        else:
            raise ManifestError(f"{path}: [sweep] plant {name!r} is neither a design of "
                                f"{data['designs']} nor in [sweep.extra_plants]")
    divergence = data.get("divergence", {})
    unknown = set(divergence) - _DIVERGENCE_KEYS
    if unknown:
        raise ManifestError(f"{path}: [divergence] unknown keys {sorted(unknown)}")
    for name in divergence.get("designs", []):
        if name not in designs:
            raise ManifestError(f"{path}: [divergence] design {name!r} is not in "
                                f"{data['designs']}")
    tol = float(divergence.get("tolerance", tolerances[0]))
    if tol not in tolerances:
        raise ManifestError(f"{path}: [divergence] tolerance {tol:g} is not a rerun "
                            f"tolerance {list(tolerances)}")
    return RobustnessManifest(
        path=path, problem=str(data["problem"]), cycle=str(data["cycle"]), designs=designs,
        tolerances=tolerances, workers=int(data.get("workers", 2)), sweep_plants=plants,
        sweep_epsilon=float(sweep.get("epsilon", 0.25)),
        sweep_dt_s=tuple(float(v) for v in sweep.get("dt_s", ())),
        sweep_weights=tuple(float(v) for v in sweep.get("tracking_weight", ())),
        divergence_designs=tuple(divergence.get("designs", ())), divergence_tolerance=tol)


def _split(design: dict[str, float]) -> tuple[dict, dict]:
    controller = {k: design[k] for k in ("dt_s", "epsilon", "tracking_weight")}
    return {k: v for k, v in design.items() if k not in controller}, controller


def plan_runs(manifest: RobustnessManifest) -> list[Run]:
    """Every run of the report: each design at the default tolerance and at each rerun
    tolerance, then each sweep point at the default tolerance."""
    runs = []
    for name, design in manifest.designs.items():
        plant, controller = _split(design)
        for tol in (None, *manifest.tolerances):
            key = f"{name}__{'default' if tol is None else f'tol{tol:g}'}"
            keep = name in manifest.divergence_designs and tol in (
                None, manifest.divergence_tolerance)
            runs.append(Run(key, name, plant, controller, tol, "rerun", keep))
    for plant_name, plant in manifest.sweep_plants.items():
        for dt in manifest.sweep_dt_s:
            for weight in manifest.sweep_weights:
                controller = {"dt_s": dt, "epsilon": manifest.sweep_epsilon,
                              "tracking_weight": weight}
                key = f"sweep__{plant_name}__dt{dt:g}__w{weight:g}"
                runs.append(Run(key, plant_name, dict(plant), controller, None, "sweep"))
    return runs


def evaluate_run(problem: str, cycle: str, run: Run, trajectories: Path | None = None
                 ) -> dict:
    """One run's kept figures (:data:`KEPT`), its settings and the evaluation version;
    with ``trajectories``, its states and inputs at the hold boundaries go there (npz)."""
    from ccdmpc.closedloop.cycle import DriveCycle
    from ccdmpc.integrate.plant import PlantSettings
    from ccdmpc.mpc.settings import MPCSettings
    from ccdmpc.study.evaluate import evaluate_design
    from ccdmpc.study.versions import EVALUATION_VERSION

    plant = PlantSettings() if run.tolerance is None else PlantSettings(
        rtol=run.tolerance, atol=run.tolerance)
    t0 = time.perf_counter()
    result = evaluate_design(problem, run.plant, DriveCycle.builtin(cycle),
                             MPCSettings(**run.controller), plant)
    metrics = result.metrics
    kept = {k: metrics.get(k) for k in KEPT}
    kept["status"], kept["reason"] = result.status, result.reason
    for k in KEPT_AUDIT:
        kept[f"audit.{k}"] = metrics.get("energy_audit", {}).get(k)
    for k in KEPT_CHECK:
        kept[f"check.{k}"] = metrics.get("prediction_check", {}).get(k)
    kept["process_wall_s"] = time.perf_counter() - t0
    if trajectories is not None:
        from ccdmpc.study.evaluate import problem_model

        model, _ = problem_model(problem, run.plant)
        np.savez_compressed(trajectories, times_s=result.times_s, states=result.states,
                            inputs=result.inputs, state_names=np.array(result.state_names),
                            input_names=np.array(result.input_names),
                            input_lower=model.input_lower, input_upper=model.input_upper)
    return {"key": run.key, "design": run.design, "group": run.group,
            "plant": run.plant, "controller": run.controller,
            "tolerance": run.tolerance, "evaluation_version": EVALUATION_VERSION,
            "figures": kept}


def _worker(problem: str, cycle: str, run: Run, out: str) -> str:
    target = Path(out) / f"{run.key}.json"
    npz = None
    if run.keep_trajectories:
        npz = target.with_suffix(".part.npz")
    record = evaluate_run(problem, cycle, run, npz)
    if npz is not None:
        os.replace(npz, target.with_suffix(".npz"))
    partial = target.with_suffix(".json.part")
    partial.write_text(json.dumps(record, indent=1, sort_keys=True))
    os.replace(partial, target)  # atomic: a killed run leaves no half-written record
    return run.key


def stored(folder: Path, run: Run, version: str) -> dict | None:
    """The finished record of ``run`` in ``folder`` if it is of this evaluation version
    and of these settings, else None."""
    target = Path(folder) / f"{run.key}.json"
    if not target.exists():
        return None
    record = json.loads(target.read_text())
    if run.keep_trajectories and not target.with_suffix(".npz").exists():
        return None
    same = (record.get("evaluation_version") == version and record.get("plant") == run.plant
            and record.get("controller") == run.controller
            and record.get("tolerance") == run.tolerance)
    return record if same else None


def run_all(manifest: RobustnessManifest, out: Path, workers: int | None = None,
            only: str | None = None, echo=print) -> dict[str, dict]:
    """Run every planned run that ``out/runs`` does not hold yet; returns ``{key: record}``.

    ``only`` keeps the runs of one group (``"rerun"`` or ``"sweep"``)."""
    from ccdmpc.study.versions import EVALUATION_VERSION

    folder = Path(out) / "runs"
    folder.mkdir(parents=True, exist_ok=True)
    runs = [r for r in plan_runs(manifest) if only is None or r.group == only]
    todo = [r for r in runs if stored(folder, r, EVALUATION_VERSION) is None]
    echo(f"{len(runs)} runs, {len(runs) - len(todo)} already done, {len(todo)} to run")
    # the slowest first (phi_1 = 0.5 s, tight tolerances), so the pool ends together
    todo.sort(key=lambda r: (r.controller["dt_s"], -(r.tolerance or 1.0)))
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers or manifest.workers,
                             mp_context=context) as pool:
        futures = [pool.submit(_worker, manifest.problem, manifest.cycle, r, str(folder))
                   for r in todo]
        for k, future in enumerate(as_completed(futures), start=1):
            echo(f"[{k}/{len(todo)}] {future.result()}")
    return {r.key: stored(folder, r, EVALUATION_VERSION) for r in runs}


def draw_designs(space_bounds: dict[str, tuple[float, float]],
                 choices: dict[str, tuple[float, ...]], n: int, seed: int) -> list[dict]:
    """``n`` designs: every plant variable uniform within its bounds, every controller
    variable uniform over its options (numpy's default generator, ``seed``)."""
    rng = np.random.default_rng(seed)
    designs = []
    for _ in range(n):
        design = {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in space_bounds.items()}
        for name, options in choices.items():
            design[name] = float(options[int(rng.integers(len(options)))])
        designs.append(design)
    return designs
