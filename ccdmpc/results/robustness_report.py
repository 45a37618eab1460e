"""``results/robustness.md``: the roughness report, read from the runs folder of
:mod:`ccdmpc.study.robustness` (it never simulates).

Each rerun of a design is compared with that design's default run; the relative changes
are pooled over every (design, tolerance) pair, a failed run (either side) counting as a
change of 100 %. The phi_3 sweeps are checked for monotone tracking and for a weight that
still acts. Targets are the report's done-when; each line says whether it is met.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: (figure, median target, 90th-percentile target), relative changes.
TARGETS = (("J_st", 0.01, 0.03), ("mean_abs_speed_error_mph", 0.01, 0.03),
           ("J_en", 0.005, 0.015), ("J_tot_m4", None, 0.02))
LABELS = {"J_st": "J_st", "mean_abs_speed_error_mph": "mean error", "J_en": "J_en",
          "J_tot_m4": "J_tot (m = 4)"}
#: Sweep checks: J_st at each larger phi_3 at most this times the next smaller one ...
MONOTONE_FACTOR = 1.03
#: ... and J_st at phi_3 = 1e3 at least this fraction below J_st at phi_3 = 10.
WEIGHT_ACTS = 0.10


def read_runs(folder: Path) -> dict[str, dict]:
    """``{key: record}`` of every finished run in ``folder`` (``*.json``)."""
    return {p.stem: json.loads(p.read_text()) for p in sorted(Path(folder).glob("*.json"))}


def relative_change(rerun: dict, run: dict, key: str) -> float:
    """|rerun - run| / |run| of figure ``key``; 1.0 (100 %) when either run failed."""
    if rerun["figures"]["status"] != "ok" or run["figures"]["status"] != "ok":
        return 1.0
    a, b = rerun["figures"].get(key), run["figures"].get(key)
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return 1.0
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(b), 1e-300)


@dataclass(frozen=True)
class Pair:
    """One rerun beside its design's default run."""

    design: str
    tolerance: float
    changes: dict[str, float]


def pairs(runs: dict[str, dict]) -> list[Pair]:
    """Every (design, tolerance) rerun whose default run is there too."""
    out = []
    for record in runs.values():
        if record["group"] != "rerun" or record["tolerance"] is None:
            continue
        base = runs.get(f"{record['design']}__default")
        if base is None:
            continue
        out.append(Pair(record["design"], record["tolerance"],
                        {k: relative_change(record, base, k) for k, *_ in TARGETS}))
    return sorted(out, key=lambda p: (p.design, p.tolerance))


def pooled(values: list[float]) -> tuple[float, float, float]:
    """(median, 90th percentile, maximum) of relative changes (numpy's linear rule)."""
    if not values:
        return (math.nan,) * 3
    a = np.asarray(values, float)
    return float(np.median(a)), float(np.percentile(a, 90)), float(a.max())


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:.2f} %"


def pooled_lines(found: list[Pair]) -> tuple[list[str], bool]:
    """The pooled table and whether every target is met."""
    lines = ["| figure | median | 90th percentile | maximum | target | met |",
             "|---|---|---|---|---|---|"]
    ok_all = True
    for key, med_target, p90_target in TARGETS:
        med, p90, top = pooled([p.changes[key] for p in found])
        ok = (med_target is None or med <= med_target) and p90 <= p90_target
        ok_all &= ok
        target = ("" if med_target is None else f"median ≤ {100 * med_target:g} %, ") + \
            f"p90 ≤ {100 * p90_target:g} %"
        lines.append(f"| {LABELS[key]} | {_pct(med)} | {_pct(p90)} | {_pct(top)} | {target} "
                     f"| {'yes' if ok else '**no**'} |")
    return lines, ok_all


def floor_lines(runs: dict[str, dict], found: list[Pair]) -> list[str]:
    """For each pooled target not met, the pairs beyond its 90th-percentile target (the
    measured floor: which designs, at which tolerance, by how much), and for those
    designs the spread of the figure over all their runs (default and reruns alike,
    (max - min) / median), which no choice of reference run removes."""
    lines: list[str] = []
    for key, med_target, p90_target in TARGETS:
        values = [p.changes[key] for p in found]
        med, p90, _ = pooled(values)
        if (med_target is None or med <= med_target) and p90 <= p90_target:
            continue
        beyond = sorted((p for p in found if p.changes[key] > p90_target),
                        key=lambda p: -p.changes[key])
        designs = sorted({p.design for p in beyond})
        lines += [f"### {LABELS[key]}: median {_pct(med)}, p90 {_pct(p90)}", "",
                  f"{len(beyond)} of {len(found)} pairs change it by more than "
                  f"{100 * p90_target:g} %, from {len(designs)} of "
                  f"{len({p.design for p in found})} designs:", "",
                  "| design | phi (s, -, -) | rerun tolerance | change | spread over the "
                  "design's runs |", "|---|---|---|---|---|"]
        for p in beyond:
            c = runs[f"{p.design}__default"]["controller"]
            lines.append(f"| {p.design} | {c['dt_s']:g}, {c['epsilon']:g}, "
                         f"{c['tracking_weight']:g} | {p.tolerance:g} | "
                         f"{_pct(p.changes[key])} | {_pct(design_spread(runs, p.design, key))} |")
        lines.append("")
    return lines


def design_spread(runs: dict[str, dict], design: str, key: str) -> float:
    """(max - min) / median of figure ``key`` over every finished rerun-group run of
    ``design`` (its default run and each tolerance); 1.0 when one of them failed."""
    values = [r["figures"].get(key) for r in runs.values()
              if r["group"] == "rerun" and r["design"] == design]
    if any(v is None or not math.isfinite(v) for v in values) or not values:
        return 1.0
    mid = float(np.median(values))
    return (max(values) - min(values)) / max(abs(mid), 1e-300)


def design_lines(runs: dict[str, dict], found: list[Pair]) -> list[str]:
    """Per design: its controller, default figures and each rerun's changes."""
    lines = ["| design | phi (s, -, -) | status | J_st | mean error (mph) | J_en | J_tot (m=4) "
             "| BDF steps | reruns: J_st / error / J_en / J_tot changes |",
             "|---|---|---|---|---|---|---|---|---|"]
    by_design: dict[str, list[Pair]] = {}
    for p in found:
        by_design.setdefault(p.design, []).append(p)
    for name, group in by_design.items():
        run = runs[f"{name}__default"]
        f, c = run["figures"], run["controller"]
        cells = "; ".join(
            f"{p.tolerance:g}: " + "/".join(f"{100 * p.changes[k]:.1f}" for k, *_ in TARGETS)
            for p in group)
        lines.append(
            f"| {name} | {c['dt_s']:g}, {c['epsilon']:g}, {c['tracking_weight']:g} "
            f"| {f['status']} | {_num(f['J_st'])} | {_num(f['mean_abs_speed_error_mph'])} "
            f"| {_num(f['J_en'])} | {_num(f['J_tot_m4'])} | {f['plant_steps']} | {cells} % |")
    return lines


def _num(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def sweep_lines(runs: dict[str, dict]) -> tuple[list[str], bool]:
    """One row per (plant, phi_1): J_st over phi_3, and both sweep checks."""
    table: dict[tuple[str, float], dict[float, dict]] = {}
    for record in runs.values():
        if record["group"] == "sweep":
            c = record["controller"]
            table.setdefault((record["design"], c["dt_s"]), {})[c["tracking_weight"]] = record
    weights = sorted({w for row in table.values() for w in row})
    lines = ["| plant | phi_1 (s) | " + " | ".join(f"J_st at phi_3 = {w:g}" for w in weights)
             + f" | monotone (≤ {MONOTONE_FACTOR:g}x) | J_st(1e3) ≤ {1 - WEIGHT_ACTS:g} "
             "J_st(10) |", "|---|---|" + "---|" * (len(weights) + 2)]
    ok_all = True
    for (plant, dt), row in sorted(table.items()):
        values = [row[w]["figures"]["J_st"] if w in row and row[w]["figures"]["status"] == "ok"
                  else math.nan for w in weights]
        steps = [b <= MONOTONE_FACTOR * a for a, b in zip(values, values[1:], strict=False)]
        monotone = all(steps) and not any(math.isnan(v) for v in values)
        worst = max((b / a for a, b in zip(values, values[1:], strict=False)
                     if a > 0), default=math.nan)
        acts = (10.0 in row and 1000.0 in row
                and values[weights.index(1000.0)] <= (1 - WEIGHT_ACTS)
                * values[weights.index(10.0)])
        ok_all &= monotone and acts
        lines.append(f"| {plant} | {dt:g} | " + " | ".join(_num(v) for v in values)
                     + f" | {'yes' if monotone else '**no**'} (largest ratio {worst:.3f}) "
                     f"| {'yes' if acts else '**no**'} |")
    return lines, ok_all


def report_header(manifest, manifest_path, out: Path, records: dict, wall_s: float
                  ) -> list[str]:
    """Title and provenance of the report of ``ccdmpc robustness`` over ``records`` (its
    runs by name) of ``manifest`` (:class:`ccdmpc.study.robustness.RobustnessManifest`),
    whose invocation ran for ``wall_s`` seconds."""
    from ccdmpc.study.versions import EVALUATION_VERSION

    evaluation_s = sum(r["figures"]["process_wall_s"] for r in records.values())
    return [
        "# Roughness of the closed-loop evaluation", "",
        f"Written by `ccdmpc robustness {manifest_path}` (`make robustness`) from the runs "
        f"in `{out}/runs/`, evaluation version {EVALUATION_VERSION}, {manifest.cycle} in "
        f"full. {len(records)} closed loops: the {len(manifest.designs)} designs of "
        f"`{manifest.path.parent.name}/{manifest.path.with_name('designs.csv').name}` at the "
        f"plant's default rtol = atol = 1e-5 and rerun at "
        f"{', '.join(f'{t:g}' for t in manifest.tolerances)}, then the phi_3 sweeps.",
        f"Their evaluations took {evaluation_s / 3600:.2f} h of worker time in all "
        f"(about {evaluation_s / 3600 / manifest.workers:.2f} h on {manifest.workers} "
        f"workers); this invocation ran for {wall_s / 60:.1f} min."]


def write_report(runs_folder: Path, out: Path, header: list[str],
                 extra: list[str] = ()) -> bool:
    """Write the report; True when every target of the pooled and sweep checks is met."""
    runs = read_runs(runs_folder)
    found = pairs(runs)
    pooled_table, pooled_ok = pooled_lines(found)
    sweep_table, sweep_ok = sweep_lines(runs)
    designs = len({p.design for p in found})
    lines = [*header, "",
             f"## Tolerance reruns: {designs} designs, {len(found)} (design, tolerance) pairs",
             "", "Relative change of each figure against the design's default run "
             "(rtol = atol = 1e-5), pooled over every pair; a failed run counts as 100 %.", "",
             *pooled_table, "", "Per design (changes in %, at each rerun tolerance):", "",
             *design_lines(runs, found), "",
             "## phi_3 sweeps (phi_2 = 0.25, default tolerance)", "", *sweep_table, ""]
    floors = floor_lines(runs, found)
    if floors:
        lines += ["## Targets not met: the measured floor", "",
                  "Each pooled figure whose target is not met, with the pairs beyond its "
                  "90th-percentile target.", "", *floors]
    lines += [*extra]
    Path(out).write_text("\n".join(lines) + "\n")
    return pooled_ok and sweep_ok


#: Signals whose difference is followed over the cycle in the divergence section.
FOLLOWED = ("engine.angular_velocity", "generator.current", "wheels.wheel_angular_velocity",
            "battery.state_of_charge")
CHECKPOINTS_S = (50.0, 100.0, 200.0, 400.0, 800.0, 1400.0)


def _load(path: Path) -> dict:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def divergence_lines(runs_folder: Path, designs: tuple[str, ...], tolerance: float,
                     threshold: float = 1e-3) -> list[str]:
    """For each design: the first signals whose rerun departs by more than ``threshold``
    of its range, and the growth of :data:`FOLLOWED` differences."""
    from ccdmpc.study.divergence import departures, growth, signal_scales

    lines = [f"## Where a run and its rerun part (rtol = atol {tolerance:g} against 1e-5)", "",
             f"A signal departs when |rerun - run| first exceeds {threshold:g} of its range "
             "(a state's range over the default run; an input's bounds). Both runs are "
             "recorded at the same hold boundaries.", ""]
    for name in designs:
        a_path = Path(runs_folder) / f"{name}__default.npz"
        b_path = Path(runs_folder) / f"{name}__tol{tolerance:g}.npz"
        if not (a_path.exists() and b_path.exists()):
            lines += [f"- {name}: trajectories not found", ""]
            continue
        a, b = _load(a_path), _load(b_path)
        names = (tuple(a["state_names"]), tuple(a["input_names"]))
        scales = signal_scales(a["states"], a["input_lower"], a["input_upper"])
        found = departures(a["times_s"], (a["states"], a["inputs"]),
                           (b["states"], b["inputs"]), names, scales, threshold)
        record = json.loads(a_path.with_suffix(".json").read_text())
        c = record["controller"]
        lines.append(f"### {name} (phi = {c['dt_s']:g} s, {c['epsilon']:g}, "
                     f"{c['tracking_weight']:g}): {len(found)} of "
                     f"{len(names[0]) + len(names[1])} signals depart")
        lines.append("")
        lines.append("First departures: " + ("none" if not found else "; ".join(
            f"{d.name} ({d.kind}) at {d.time_s:g} s" for d in found[:6])) + ".")
        lines += ["", "| signal | " + " | ".join(f"≤ {t:g} s" for t in CHECKPOINTS_S) + " |",
                  "|---|" + "---|" * len(CHECKPOINTS_S)]
        for signal in FOLLOWED:
            if signal not in names[0]:
                continue
            j = names[0].index(signal)
            diffs = growth(a["times_s"], a["states"][:, j], b["states"][:, j], CHECKPOINTS_S)
            lines.append(f"| max abs difference of {signal} | "
                         + " | ".join(f"{d:.3g}" for d in diffs) + " |")
        lines.append("")
    return lines
