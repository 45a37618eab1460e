"""``ccdmpc tables``: the paper's Tables 3-5 and Figures 7a, 7b and Pareto plots from a store.

Designs (as in Sec. VI):

* **initial** - best design of generation 1 of the plant-only study (Table 3 "Initial");
* **plant-only**, **sequential**, **simultaneous** - best design of each study.

"Best" is the lowest value of the objective the study's GA minimized (``J_tot_m4``, the
compromise form of Eq. 4); tables report ``J_tot`` with ``m = 1`` like the paper. The
paper's numbers are printed beside ours. A study that is not in the store leaves its
columns as "-". Pareto plots show the non-dominated successful evaluations of the NSGA-II
studies with the GA designs marked.
"""

from __future__ import annotations

import csv
import math
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccdmpc.design.space import CONTROLLER_SYMBOLS  # noqa: E402
from ccdmpc.objectives.objectives import ObjectiveSettings  # noqa: E402
from ccdmpc.study.store import Store  # noqa: E402

ROLES = ("plant_only", "sequential", "simultaneous", "pareto", "pareto_2obj")
DESIGNS = ("initial", "plant_only", "sequential", "simultaneous")
TITLES = {"initial": "Initial design", "plant_only": "Optimized plant",
          "sequential": "Sequential CCD-MPC", "simultaneous": "Simultaneous CCD-MPC"}
OBJECTIVES = ("J_st", "J_sc", "J_en", "J_size")

#: The paper's Tables 3 and 4: theta_c1..6, phi_1..3, J_st, J_sc, J_en, J_size, J_tot (m=1),
#: mean tracking error (mph, from the text of Sec. VI) and the generation of the best design.
PAPER = {
    "initial": {"theta": (22.5, 7.91, 73.2, 29.7, 16.9, 7.28), "phi": (1, 0.25, 100),
                "J_st": 13.1, "J_sc": 0.0, "J_en": 1.48, "J_size": 15.0, "J_tot_m1": 14.8,
                "mph": 1.41, "generation": 1},
    "plant_only": {"theta": (38.2, 1.56, 0.639, 8.64, 13.7, 4.35), "phi": (1, 0.25, 100),
                   "J_st": 10.7, "J_sc": 0.0, "J_en": 1.25, "J_size": 6.28, "J_tot_m1": 9.10,
                   "mph": 1.27, "generation": 11},
    "sequential": {"theta": (38.2, 1.56, 0.639, 8.64, 13.7, 4.35), "phi": (1, 0.25, 1000),
                   "J_st": 7.69, "J_sc": 0.0, "J_en": 1.24, "J_size": 6.28, "J_tot_m1": 7.60,
                   "mph": None, "generation": 3},
    "simultaneous": {"theta": (20.2, 4.41, 11.6, 17.5, 2.89, 7.76), "phi": (0.5, 0.2, 1000),
                     "J_st": 5.58, "J_sc": 0.0752, "J_en": 1.32, "J_size": 5.66,
                     "J_tot_m1": 6.32, "mph": 0.99, "generation": None},
}
#: The paper's Table 5 (reductions against the initial design), as printed.
PAPER_TABLE5 = {
    "plant_only": ("18.7% reduction", "0.00% reduction", "15.3% reduction", "58.2% reduction",
                   "38.6% reduction"),
    "sequential": ("41.3% reduction", "0.00% reduction", "16.5% reduction", "58.2% reduction",
                   "48.6% reduction"),
    "simultaneous": ("57.4% reduction", "∞ increase", "11.0% reduction", "62.3% reduction",
                     "57.3% reduction"),
}
PAPER_WEIGHTS = {name: 0.5 for name in OBJECTIVES}


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    if value == 0:
        return "0"
    return f"{value:.{digits}g}"


def reduction(initial: float | None, value: float | None) -> str:
    """Table 5 wording: ``"18.7% reduction"``, ``"3.1% increase"``, ``"∞ increase"``."""
    if initial is None or value is None:
        return "-"
    if initial == 0:
        return "0.00% reduction" if value == 0 else "∞ increase"
    change = (initial - value) / abs(initial) * 100
    return f"{change:.1f}% reduction" if change >= 0 else f"{-change:.1f}% increase"


class StudyData:
    """What the tables need from one stored study."""

    def __init__(self, store: Store, name: str) -> None:
        self.name = name
        self.record = store.study(name)
        self.members = store.members(name) if self.record else []
        self.objectives = self.record["objectives"] if self.record else []
        self.weights = dict(PAPER_WEIGHTS)
        if self.record:
            try:
                table = tomllib.loads(self.record["manifest_text"]).get("objectives", {})
            except tomllib.TOMLDecodeError:
                table = {}
            defaults = ObjectiveSettings()
            self.weights = {n: float(table.get(f"w_{n[2:]}", getattr(defaults, f"w_{n[2:]}")))
                            for n in OBJECTIVES}

    @property
    def exists(self) -> bool:
        return self.record is not None

    def best(self, generation: int | None = None) -> dict | None:
        """Lowest GA objective among ok members (of one generation if given)."""
        if not self.exists:
            return None
        objective = self.objectives[0] if len(self.objectives) == 1 else "J_tot_m4"
        best, best_value = None, math.inf
        for row in self.members:
            if generation is not None and row["generation"] != generation:
                continue
            value = row["metrics"].get(objective)
            if row["status"] == "ok" and isinstance(value, (int, float)) and value < best_value:
                best, best_value = row, value
        if best is not None:
            first = min(r["generation"] for r in self.members if r["key"] == best["key"])
            best = {**best, "first_generation": first}
        return best

    def unique_ok(self) -> list[dict]:
        """Successful evaluations of the study, each once."""
        seen, out = set(), []
        for row in self.members:
            if row["status"] == "ok" and row["key"] not in seen:
                seen.add(row["key"])
                out.append(row)
        return out


def _design_rows(studies: dict[str, StudyData]) -> dict[str, dict | None]:
    plant = studies["plant_only"]
    return {"initial": plant.best(generation=1), "plant_only": plant.best(),
            "sequential": studies["sequential"].best(),
            "simultaneous": studies["simultaneous"].best()}


def _plant_names(designs: dict) -> list[str]:
    for row in designs.values():
        if row is not None:
            return list(row["design"]["plant"])
    return []


def _theta_labels(names: list[str], problem: str | None) -> list[str]:
    hev = problem in ("hev", "problems.hev") or (problem or "").rstrip("/").endswith("hev")
    if hev and len(names) == 6:
        return [f"θc,{k} `{n}`" for k, n in enumerate(names, start=1)]
    return [f"`{n}`" for n in names]


def design_table(title: str, roles: tuple[str, ...], designs: dict, studies: dict,
                 problem: str | None) -> str:
    """A Table 3/4-style markdown table: ours and the paper's side by side."""
    names = _plant_names(designs)
    hev_like = len(names) == 6 and _theta_labels(names, problem)[0].startswith("θ")
    header = ["", *[f"{TITLES[r]} ({who})" for r in roles for who in ("ours", "paper")]]
    lines = [f"**{title}**", "", "| " + " | ".join(header) + " |",
             "|" + "---|" * len(header)]

    def row(label, ours, paper):
        cells = [label]
        for r in roles:
            cells += [ours(designs[r]) if designs[r] is not None else "-", paper(PAPER[r])]
        lines.append("| " + " | ".join(cells) + " |")

    for k, (name, label) in enumerate(zip(names, _theta_labels(names, problem), strict=True)):
        row(label, lambda d, n=name: _fmt(d["design"]["plant"].get(n)),
            lambda p, k=k: _fmt(p["theta"][k]) if hev_like else "-")
    for k, name in enumerate(CONTROLLER_SYMBOLS):
        row(f"{CONTROLLER_SYMBOLS[name].replace('_', '')} `{name}`",
            lambda d, n=name: _fmt(d["design"]["controller"].get(n)),
            lambda p, k=k: _fmt(p["phi"][k]))
    for name in OBJECTIVES:
        row(name, lambda d, n=name: _fmt(d["metrics"].get(n)), lambda p, n=name: _fmt(p[n]))
    row("J_tot (m = 1)", lambda d: _fmt(d["metrics"].get("J_tot_m1")),
        lambda p: _fmt(p["J_tot_m1"]))
    row("J_tot (m = 4, minimized)", lambda d: _fmt(d["metrics"].get("J_tot_m4")),
        lambda p: "-")
    row("mean abs speed error [mph]",
        lambda d: _fmt(d["metrics"].get("mean_abs_speed_error_mph")), lambda p: _fmt(p["mph"]))
    row("found in generation", lambda d: str(d.get("first_generation", "-")),
        lambda p: _fmt(p["generation"]))
    lines.append("")
    for r in roles:
        study = studies["plant_only" if r == "initial" else r]
        if study.exists:
            n = len(study.members)
            lines.append(f"- {TITLES[r]}: study `{study.name}`, {n} evaluations"
                         + (" (generation 1 only)" if r == "initial" else "")
                         + f", model version `{study.record['model_version'][:12]}`, "
                         f"code version `{study.record['code_version']}`.")
        else:
            lines.append(f"- {TITLES[r]}: study `{study.name}` is not in the store.")
    return "\n".join(lines) + "\n"


def reduction_table(designs: dict) -> str:
    """Table 5: reductions against the initial design, ours and the paper's."""
    heads = ("State tracking error", "State constraint violations", "Energy used",
             "Heat exchanger size", "Total objective")
    keys = (*OBJECTIVES, "J_tot_m1")
    header = ["", *[f"{h} ({who})" for h in heads for who in ("ours", "paper")]]
    lines = ["**Table 5. Reductions in objective function values as compared to the best "
             "initial design (ours beside the paper's).**", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    initial = designs["initial"]
    for role in ("plant_only", "sequential", "simultaneous"):
        cells = [TITLES[role]]
        for k, key in enumerate(keys):
            ours = "-"
            if initial is not None and designs[role] is not None:
                ours = reduction(initial["metrics"].get(key), designs[role]["metrics"].get(key))
            cells += [ours, PAPER_TABLE5[role][k]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _weighted(row: dict | None, weights: dict) -> list[float] | None:
    if row is None:
        return None
    return [weights[n] * float(row["metrics"].get(n) or 0.0) for n in OBJECTIVES]


def figure_total(designs: dict, path: Path) -> Path:
    """Fig. 7(b): J_tot (m = 1) of the four designs, ours and the paper's."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.arange(len(DESIGNS))
    ours = [designs[d]["metrics"].get("J_tot_m1") if designs[d] else np.nan for d in DESIGNS]
    paper = [PAPER[d]["J_tot_m1"] for d in DESIGNS]
    ax.bar(x - 0.2, [np.nan if v is None else v for v in ours], 0.4, label="ours")
    ax.bar(x + 0.2, paper, 0.4, label="paper", alpha=0.6)
    ax.set_xticks(x, [TITLES[d] for d in DESIGNS], rotation=12, fontsize=8)
    ax.set_ylabel("J_tot (m = 1)")
    ax.set_title("Total objective of each design (Fig. 7b)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def figure_spider(designs: dict, weights: dict, path: Path) -> Path:
    """Fig. 7(a): spider plot of the weighted objectives w_i J_i (ours | paper)."""
    angles = np.linspace(0, 2 * np.pi, len(OBJECTIVES), endpoint=False)
    closed = np.concatenate([angles, angles[:1]])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), subplot_kw={"projection": "polar"})
    for ax, who in zip(axes, ("ours", "paper"), strict=True):
        for d in DESIGNS:
            values = (_weighted(designs[d], weights) if who == "ours" else
                      [PAPER_WEIGHTS[n] * PAPER[d][n] for n in OBJECTIVES])
            if values is None:
                continue
            v = np.array(values + values[:1])
            ax.plot(closed, v, lw=1.4, label=TITLES[d])
            ax.fill(closed, v, alpha=0.08)
        ax.set_xticks(angles, [f"w·{n}" for n in OBJECTIVES], fontsize=8)
        ax.set_title(f"weighted objectives ({who})", fontsize=10)
    axes[1].legend(loc="upper right", bbox_to_anchor=(1.45, 1.1), fontsize=8)
    fig.suptitle("Weighted individual objectives (Fig. 7a); the utopia point is the centre")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def nondominated(rows: list[dict], objectives: list[str]) -> list[dict]:
    """The non-dominated rows (minimization of every objective)."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    rows = [r for r in rows if all(isinstance(r["metrics"].get(o), (int, float))
                                   for o in objectives)]
    if not rows:
        return []
    F = np.array([[r["metrics"][o] for o in objectives] for r in rows], dtype=float)
    front = NonDominatedSorting().do(F, only_non_dominated_front=True)
    return [rows[i] for i in sorted(front)]


def figure_pareto(study: StudyData, designs: dict, path: Path) -> Path | None:
    """Pareto front of an NSGA-II study (pairwise for > 2 objectives), GA designs marked."""
    objectives = [o for o in study.objectives]
    rows = study.unique_ok()
    if len(objectives) < 2 or not rows:
        return None
    front = nondominated(rows, objectives)
    pairs = [(i, j) for i in range(len(objectives)) for j in range(i + 1, len(objectives))]
    cols = min(3, len(pairs))
    nrows = math.ceil(len(pairs) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(max(6.5, 4.2 * cols), 4.2 * nrows),
                             squeeze=False)
    markers = {"initial": "s", "plant_only": "^", "sequential": "D", "simultaneous": "*"}
    for ax, (i, j) in zip(axes.flat, pairs, strict=False):
        oi, oj = objectives[i], objectives[j]
        ax.scatter([r["metrics"][oi] for r in rows], [r["metrics"][oj] for r in rows],
                   s=8, c="0.75", label="evaluated")
        pts = sorted((r["metrics"][oi], r["metrics"][oj]) for r in front)
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=14, c="C0",
                   label="non-dominated")
        if len(objectives) == 2:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], c="C0", lw=0.8)
        for d in DESIGNS:
            row = designs[d]
            if row is not None and all(row["metrics"].get(o) is not None for o in (oi, oj)):
                ax.scatter([row["metrics"][oi]], [row["metrics"][oj]], marker=markers[d],
                           s=70, edgecolor="k", zorder=5, label=TITLES[d])
        ax.set_xlabel(oi)
        ax.set_ylabel(oj)
    for ax in list(axes.flat)[len(pairs):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"Pareto front of study {study.name!r}\n({len(front)} non-dominated of "
                 f"{len(rows)} successful designs; GA designs marked)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def front_csv(study: StudyData, path: Path) -> Path | None:
    """The non-dominated designs of an NSGA-II study as CSV."""
    rows = study.unique_ok()
    if len(study.objectives) < 2 or not rows:
        return None
    front = nondominated(rows, study.objectives)
    names = [*front[0]["design"]["plant"], *front[0]["design"]["controller"]]
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*names, *OBJECTIVES, "J_tot_m1", "J_tot_m4", "key"])
        for r in front:
            values = {**r["design"]["plant"], **r["design"]["controller"]}
            writer.writerow([*(repr(values[n]) for n in names),
                             *(r["metrics"].get(o) for o in (*OBJECTIVES, "J_tot_m1",
                                                            "J_tot_m4")), r["key"]])
    return path


def write_tables(store_path, out, names: dict | None = None) -> list[Path]:
    """Write ``out/tables/table{3,4,5}.md`` and ``out/figures/*.png``; returns the paths."""
    names = {role: role for role in ROLES} | {k: v for k, v in (names or {}).items() if v}
    out = Path(out)
    store = Store.open_readonly(store_path)
    try:
        studies = {role: StudyData(store, names[role]) for role in ROLES}
    finally:
        store.close()
    designs = _design_rows(studies)
    problem = next((s.record["problem"] for s in studies.values() if s.exists), None)
    tables, figures = out / "tables", out / "figures"
    tables.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    written = []
    note = (f"From store `{store_path}`. Best = lowest J_tot (m = 4), the objective the GA "
            "minimizes; J_tot rows with m = 1 are what the paper reports.\n\n")
    t3 = tables / "table3.md"
    t3.write_text(note + design_table(
        "Table 3. Design variables and objective function values for the initial and "
        "plant-optimized systems.", ("initial", "plant_only"), designs, studies, problem))
    t4 = tables / "table4.md"
    t4.write_text(note + design_table(
        "Table 4. Design variables and objective function values for the sequential and "
        "simultaneous control co-design systems.", ("sequential", "simultaneous"), designs,
        studies, problem))
    t5 = tables / "table5.md"
    t5.write_text(note + reduction_table(designs))
    written += [t3, t4, t5]
    weights = studies["plant_only"].weights
    written.append(figure_total(designs, figures / "fig7b_total_objective.png"))
    written.append(figure_spider(designs, weights, figures / "fig7a_weighted_objectives.png"))
    for role in ("pareto", "pareto_2obj"):
        study = studies[role]
        if not study.exists:
            continue
        fig = figure_pareto(study, designs, figures / f"{role}_front.png")
        csv_path = front_csv(study, tables / f"{role}_front.csv")
        written += [p for p in (fig, csv_path) if p is not None]
    return written


def _trajectory_figure(runs: dict, spec, states, path: Path, title: str) -> Path:
    """Figs. 5/6 style: the tracked speed and chosen states of several designs overlaid."""
    from ccdmpc.closedloop.cycle import MPS_TO_MPH

    bounds = {b.state: b for b in spec.bounds}
    panels = [spec.tracked.state, *states]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.0 * len(panels)), sharex=True)
    axes = np.atleast_1d(axes)
    scale = spec.tracked.reference_per_cycle_unit
    for ax, label in zip(axes, panels, strict=True):
        for k, (role, result) in enumerate(runs.items()):
            y = result.state(label)
            if label == spec.tracked.state:
                if k == 0:
                    ax.plot(result.times_s, result.reference / scale * MPS_TO_MPH, "k--",
                            lw=0.8, label="reference")
                y = y / scale * MPS_TO_MPH
            ax.plot(result.times_s, y, lw=1.1, label=TITLES[role])
        b = bounds.get(label)
        if b is not None:
            ax.axhline(b.lower, color="tab:red", lw=0.7, ls=":")
            ax.axhline(b.upper, color="tab:red", lw=0.7, ls=":")
        ax.set_ylabel("speed [mph]" if label == spec.tracked.state else
                      (b.name if b is not None and b.name else label), fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_trajectories(store_path, out, names: dict | None = None, log=print) -> list[Path]:
    """Re-simulate the four designs with their study's settings; CSVs and Figs. 5-6.

    Writes ``out/trajectories/<design>/{metrics.json,trajectories.csv,inputs.csv}`` and
    ``out/figures/fig5_initial_vs_plant.png``, ``fig6_plant_vs_simultaneous.png``. A design
    whose study manifest is gone or has other settings now is skipped with a message.
    """
    import dataclasses

    from ccdmpc.study.evaluate import _composed, evaluate_design
    from ccdmpc.study.manifest import ManifestError
    from ccdmpc.study.study_manifest import load_study_manifest

    names = {role: role for role in ROLES} | {k: v for k, v in (names or {}).items() if v}
    out = Path(out)
    store = Store.open_readonly(store_path)
    try:
        studies = {role: StudyData(store, names[role]) for role in ROLES}
    finally:
        store.close()
    designs = _design_rows(studies)
    runs, written, spec, states = {}, [], None, ()
    for role, row in designs.items():
        if row is None:
            continue
        record = studies["plant_only" if role == "initial" else role].record
        try:
            manifest = load_study_manifest(record["manifest_path"])
        except ManifestError as exc:
            log(f"skipped {role}: its manifest cannot be read now ({exc})")
            continue
        if manifest.settings_hash() != row["settings_hash"]:
            log(f"skipped {role}: {record['manifest_path']} has other settings than the run")
            continue
        controller = dataclasses.replace(manifest.controller, **row["design"]["controller"])
        result = evaluate_design(manifest.problem, row["design"]["plant"], manifest.cycle,
                                 controller, manifest.plant, manifest.objectives,
                                 manifest.limits)
        stored = row["metrics"].get("J_tot_m4")
        again = result.metrics.get("J_tot_m4")
        if stored != again:
            log(f"note: {role} re-simulated J_tot_m4 = {again} differs from the stored "
                f"{stored} (code version {record['code_version']} -> now)")
        written.append(result.save(out / "trajectories" / role) / "trajectories.csv")
        runs[role] = result
        module, _, spec = _composed(manifest.problem)
        states = tuple(getattr(module, "FIGURE_STATES", ()) or
                       [b.state for b in spec.bounds][:3])
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    for pair, name, title in ((("initial", "plant_only"), "fig5_initial_vs_plant.png",
                               "Best initial design and optimized plant (Fig. 5)"),
                              (("plant_only", "simultaneous"), "fig6_plant_vs_simultaneous.png",
                               "Optimized plant and simultaneous CCD (Fig. 6)")):
        chosen = {r: runs[r] for r in pair if r in runs and runs[r].times_s.size > 1}
        if len(chosen) == 2 and spec is not None:
            written.append(_trajectory_figure(chosen, spec, states, figures / name, title))
    return written
