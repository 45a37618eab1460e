"""The cross-evaluation report: the best designs on each drive cycle alone, from the store.

``results/robust.md`` (and :func:`ccdmpc.results.cross_figure.figure_cross`) read the
store's ``cross_evaluations`` table, which ``ccdmpc cross-evaluate``
(:mod:`ccdmpc.study.cross_evaluation`) writes; nothing here simulates. Rows are the best
designs of the studies of :data:`ROLES` (the plant-only, sequential and simultaneous
studies on one cycle, and the robust study over several); per cycle, each design's J_st,
J_sc, J_en, J_tot (m = 4), mean speed error and worst bound violation, each as the run
at the study's plant tolerance followed by its [min, max] over that run and the
successful reruns at other tolerances, as the tables of :mod:`ccdmpc.results.spread`
write them. Units: the objectives are dimensionless (scaled as in Eqs. 5-8), the mean
speed error is in mph, a violation in the unit of its bounded state (a temperature's, a
state of charge's), with the bound's name. A run counts only if it is of its design's
evaluation and model version.

Two statements close it, each with its numbers and whether the ranges separate
(:func:`ccdmpc.results.spread.separation`): what the simultaneous study's design (found
on its one cycle, the *home* cycle) loses on every other cycle against the robust
design, and what the robust design gives up on the home cycle. Then every design scored
over the robust study's cycles as that study scores its designs
(:mod:`ccdmpc.results.cross_score`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ccdmpc.objectives import MINIMIZED_TOTAL
from ccdmpc.results.cells import number_cell
from ccdmpc.results.cross_compare import comparison
from ccdmpc.results.cross_score import score_section
from ccdmpc.results.spread import NOT_RUN, DesignRuns, spread_cell
from ccdmpc.study.cross_evaluation import CYCLES, TOLERANCES, manifest_cycles
from ccdmpc.study.reader import TITLES as STUDY_TITLES
from ccdmpc.study.reader import StoreReader

#: The designs reported, by study role (CLI options name the studies).
ROLES = ("plant_only", "sequential", "simultaneous", "robust")
#: How the report names each design.
TITLES = {**{r: STUDY_TITLES[r] for r in ROLES[:3]}, "robust": "Robust CCD-MPC"}
#: The per-cycle figures of each design: (metric key, column title); the objectives are
#: dimensionless, the mean error is in mph.
METRICS = (("J_st", "J_st"), ("J_sc", "J_sc"), ("J_en", "J_en"),
           (MINIMIZED_TOTAL, "J_tot (m = 4)"),
           ("mean_abs_speed_error_mph", "mean abs speed error (mph)"))
VIOLATION = "max_violation."


@dataclass(frozen=True)
class CrossDesign:
    """One reported design: its ``study`` (name; ``exists``: in the store), its stored
    best ``row`` (None: no successful evaluation), whether the study is ``finished``, per
    cycle its runs (None: none stored at the study's tolerance), the text of the study's
    manifest, the outer weights ``w_i`` of Eq. (4) it ran with (by objective name), and
    the lowest value of its minimized objective stored by the end of each generation."""

    role: str
    study: str
    exists: bool
    row: dict | None
    finished: bool
    runs: dict[str, DesignRuns | None]
    manifest_text: str = ""
    weights: dict[str, float] = field(default_factory=dict)
    best_by_generation: dict[int, float] = field(default_factory=dict)

    @property
    def title(self) -> str:
        """The design's name in the report."""
        return TITLES.get(self.role, self.role)


def _flattened(row: dict) -> dict:
    """``row`` with each bound's violation as a metric ``max_violation.<bound>``."""
    metrics = dict(row.get("metrics") or {})
    for bound, value in (metrics.get("max_violation") or {}).items():
        metrics[VIOLATION + bound] = value
    return {**row, "metrics": metrics}


def _by_cycle(best: dict, rows: list[dict]) -> dict[str, DesignRuns | None]:
    """The runs of one design per cycle: its study-tolerance run and its reruns (rows of
    another evaluation or model version than ``best`` are left out; of two rows of one
    cycle and tolerance, the later one counts)."""
    found: dict[str, dict] = {}
    for row in sorted(rows, key=lambda r: (r["created_at"], r["key"])):
        if (row["of_key"] != best["key"] or row["code_version"] != best["code_version"]
                or row["model_version"] != best["model_version"]):
            continue
        cycle = found.setdefault(row["cycle"], {"study": None, "reruns": {}})
        if row["study_tolerance"]:
            cycle["study"] = _flattened(row)
        else:
            cycle["reruns"][float(row["rtol"])] = _flattened(row)
    return {c: None if v["study"] is None else DesignRuns(v["study"], v["reruns"])
            for c, v in found.items()}


def read_cross(store_path, names: dict | None = None) -> dict[str, CrossDesign]:
    """Every reported design with its cross-evaluation runs, by role (``names`` maps a
    role to another study name)."""
    names = {role: role for role in ROLES} | {k: v for k, v in (names or {}).items()
                                              if k in ROLES and v}
    out = {}
    with StoreReader(store_path) as reader:
        for role in ROLES:
            study = reader.stored_study(names[role])
            best = study.best() if study.exists else None
            rows = reader.cross_evaluations([best["key"]]) if best else []
            out[role] = CrossDesign(
                role, study.name, study.exists, best,
                study.exists and study.record["status"] == "finished",
                _by_cycle(best, rows) if best else {},
                study.record["manifest_text"] if study.exists else "", dict(study.weights),
                {int(g["generation"]): float(g["best_value"]) for g in study.generations
                 if g["best_value"] is not None})
    return out


def report_cycles(designs: dict[str, CrossDesign]) -> list[str]:
    """The cycles reported: :data:`CYCLES` (stored runs or not), then the other cycles of
    the stored runs by name."""
    found = {c for d in designs.values() for c in d.runs}
    return [*CYCLES, *sorted(found - set(CYCLES))]


def home_cycle(designs: dict[str, CrossDesign]) -> str | None:
    """The one cycle the simultaneous study ran on (None: absent, or several)."""
    cycles = manifest_cycles(designs["simultaneous"].manifest_text)
    return cycles[0] if len(cycles) == 1 else None


def worst_bound(runs: DesignRuns) -> str | None:
    """The bound with the largest violation over the design's runs on one cycle (first in
    the run's order on a tie; None: the run has no bound, or no run violates one)."""
    rows = [runs.row, *(r for r in runs.reruns.values() if r["status"] == "ok")]
    bounds = list(runs.row["metrics"].get("max_violation") or {})

    def largest(bound):
        values = [r["metrics"].get(VIOLATION + bound) for r in rows]
        return max((v for v in values if isinstance(v, (int, float))), default=-math.inf)

    worst = max(bounds, key=lambda b: (largest(b), -bounds.index(b)), default=None)
    return worst if worst is not None and largest(worst) > 0 else None


def cell(design: CrossDesign, cycle: str, metric: str) -> str:
    """One figure of a design on a cycle: ``value [min, max]``, or why there is none
    (``metric`` ``"worst"``: the worst bound violation, in its state's unit, and the
    bound's name)."""
    if design.row is None:
        return "-"
    runs = design.runs.get(cycle)
    if runs is None:
        return "not run"
    if runs.row["status"] != "ok":
        return "failed"
    if metric == "worst":
        if not runs.row["metrics"].get("max_violation"):
            return "-"
        bound = worst_bound(runs)
        return ("0 (none violated)" if bound is None
                else f"{spread_cell(runs, VIOLATION + bound)} ({bound})")
    return spread_cell(runs, metric)


def cycle_table(designs: dict[str, CrossDesign], cycle: str) -> list[str]:
    """The designs' figures on ``cycle``, one row each, and a note per design."""
    heads = ["design", "study", *(title for _, title in METRICS),
             "worst violation (its state's unit)"]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    notes = []
    for d in designs.values():
        cells = [cell(d, cycle, m) for m, _ in METRICS] + [cell(d, cycle, "worst")]
        lines.append(f"| {d.title} | `{d.study}` | " + " | ".join(cells) + " |")
        runs = d.runs.get(cycle)
        if runs is not None:
            missing = [t for t in TOLERANCES if t not in runs.reruns]
            extra = [f"{len(runs.failed)} failed: " + ", ".join(f"{t:g}" for t in runs.failed)
                     ] if runs.failed else []
            extra += ["not run: " + ", ".join(f"{t:g}" for t in missing)] if missing else []
            if runs.row["status"] != "ok":
                extra.insert(0, f"the run at the study's tolerance failed: "
                                f"{runs.row['reason']}")
            if extra:
                notes.append(f"- {d.title}: " + "; ".join(extra) + ".")
    return lines + ([""] + notes if notes else [])


def _variables(designs: dict[str, CrossDesign]) -> tuple[list[str], list[str]]:
    rows = [d.row for d in designs.values() if d.row is not None]
    if not rows:
        return [], []
    return list(rows[0]["design"]["plant"]), list(rows[0]["design"]["controller"])


def design_table(designs: dict[str, CrossDesign]) -> list[str]:
    """The designs: study, status, evaluation, generation found, and every variable."""
    plant, controller = _variables(designs)
    heads = ["design", "study", "evaluation", "found in generation", *plant, *controller]
    lines = ["| " + " | ".join(f"`{h}`" if h in plant + controller else h for h in heads)
             + " |", "|" + "---|" * len(heads)]
    for d in designs.values():
        if d.row is None:
            why = "no successful evaluation" if d.exists else "not in the store"
            lines.append(f"| {d.title} | `{d.study}` | {why} |"
                         + " - |" * (len(heads) - 3))
            continue
        values = [number_cell(d.row["design"]["plant"].get(n)) for n in plant]
        values += [number_cell(d.row["design"]["controller"].get(n)) for n in controller]
        state = "" if d.finished else " (study not finished)"
        lines.append(f"| {d.title} | `{d.study}`{state} | `{d.row['key'][:12]}` | "
                     f"{d.row.get('first_generation', '-')} | " + " | ".join(values) + " |")
    return lines


def statements(designs: dict[str, CrossDesign], cycles: list[str]) -> list[str]:
    """The two closing statements (one line per cycle compared)."""
    sim, robust = designs["simultaneous"], designs["robust"]
    home = home_cycle(designs)
    for d in (sim, robust):
        if d.row is None:
            why = "has no successful evaluation" if d.exists else "is not in the store"
            return [f"- Not computed: study `{d.study}` {why}."]
    if home is None:
        return [f"- Not computed: study `{sim.study}` does not run on one cycle."]
    names = (f"the {home}-only design (study `{sim.study}`)",
             f"the robust design (study `{robust.study}`)")
    lines = []
    if sim.row["design"] == robust.row["design"]:
        lines.append(f"- The best designs of `{sim.study}` and `{robust.study}` are one design: "
                     "what follows compares it with itself.")
    for cycle in [c for c in cycles if c != home] + [home] * (home in cycles):
        a, b = sim.runs.get(cycle), robust.runs.get(cycle)
        if a is None or b is None or a.row["status"] != "ok" or b.row["status"] != "ok":
            lines.append(f"- On {cycle}: not run, or a run failed (`ccdmpc cross-evaluate`).")
        elif cycle != home:
            lines.append("- " + comparison(cycle, (names[0], a), (names[1], b),
                                           ("loses", "gains")))
        else:
            lines.append("- " + comparison(cycle, (names[1], b), (names[0], a),
                                           ("gives up", "gains")))
    if home not in cycles:
        lines.append(f"- On {home}: not run (`ccdmpc cross-evaluate`).")
    return lines


def _cut(designs: dict[str, CrossDesign]) -> float | None:
    for d in designs.values():
        if d.manifest_text:
            try:
                until = tomllib.loads(d.manifest_text).get("run", {}).get("until_s")
            except tomllib.TOMLDecodeError:
                continue
            return None if until is None else float(until)
    return None


def header(designs: dict[str, CrossDesign], cycles: list[str], store_path) -> list[str]:
    """Title, provenance, counts and cost of the runs."""
    rows = [r for d in designs.values() for runs in d.runs.values() if runs
            for r in (runs.row, *runs.reruns.values())]
    own = sorted({(r["rtol"], r["atol"]) for r in rows if r["study_tolerance"]})
    simulated = {r["key"]: r["wall_s"] for r in rows if r["source"] == "simulated"}
    versions = sorted({r["code_version"] for r in rows})
    expected = sum(d.row is not None for d in designs.values()) * len(cycles) * (
        1 + len(TOLERANCES))
    own_text = ", ".join(f"rtol {a:g}, atol {b:g}" for a, b in own) or "-"
    lines = [
        "# Cross-evaluation: the best designs on each drive cycle alone", "",
        f"From store `{store_path}` (`ccdmpc cross-evaluate`, `make cross-evaluation`; "
        "this report: `ccdmpc tables`), evaluation version "
        f"{', '.join(f'`{v}`' for v in versions) or '-'}. The best design of each study "
        "(lowest J_tot (m = 4), the objective its GA minimized) run on each cycle by "
        f"itself with its study's settings, the plant at the study's tolerance ({own_text})"
        f" and rerun at rtol = atol = {', '.join(f'{t:g}' for t in TOLERANCES)}. Each "
        "figure: the run at the study's tolerance, then [min, max] over it and the "
        f"successful reruns; \"{NOT_RUN}\" where the store holds that run but not its "
        "reruns, \"not run\" where it holds neither.", "",
        f"{len(rows)} runs stored of {expected} (designs x cycles x tolerances); "
        f"{len(rows) - sum(r['source'] == 'simulated' for r in rows)} of them copied from "
        "the store's rows of the same key (the studies' own evaluations and reruns on the "
        f"cycle they ran on); the {len(simulated)} closed loops simulated took "
        f"{sum(simulated.values()) / 60:.1f} min of worker time."]
    cut = _cut(designs)
    if cut is not None:
        lines += ["", f"**Every closed loop was cut at {cut:g} s of its cycle (the "
                  "studies' `until_s`): these are not the full cycles.**"]
    return lines


def cross_report(designs: dict[str, CrossDesign], store_path, figure: str | None) -> str:
    """The report's Markdown text."""
    cycles = report_cycles(designs)
    lines = [*header(designs, cycles, store_path), "", "## The designs", "",
             *design_table(designs), "", "## What holds over the cycles", "",
             *statements(designs, cycles)]
    if figure:
        lines += ["", f"![J_st and J_en of each design on each cycle]({figure})"]
    lines += ["", "## Scored over the robust study's cycles", "", *score_section(designs)]
    for cycle in cycles:
        lines += ["", f"## {cycle}", "", *cycle_table(designs, cycle)]
    if not any(d.runs for d in designs.values()):
        lines += ["", "No cross-evaluation run of these designs is stored: run `ccdmpc "
                      "cross-evaluate` (`make cross-evaluation`)."]
    return "\n".join(lines) + "\n"


def write_cross_report(store_path, out, names: dict | None = None) -> list[Path] | None:
    """Write ``out/robust.md`` and ``out/figures/robust_cross.png``; returns their paths,
    or None (nothing written) when the store has neither the robust study nor a
    cross-evaluation run of another design (the UDDS designs' runs are reported before the
    robust study is there)."""
    from ccdmpc.results.cross_figure import figure_cross

    designs = read_cross(store_path, names)
    if not designs["robust"].exists and not any(d.runs for d in designs.values()):
        return None
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    figure = figure_cross(designs, report_cycles(designs), out / "figures" /
                          "robust_cross.png")
    path = out / "robust.md"
    path.write_text(cross_report(designs, store_path, "figures/robust_cross.png"))
    return [path, figure]
