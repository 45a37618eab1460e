"""``ccdmpc tables``: the paper's Tables 3-5 and Figures 7a, 7b and Pareto plots from a store.

Designs (as in Sec. VI): see :func:`ccdmpc.study.reader.best_designs`. "Best" is the lowest
value of the objective the study's GA minimized (``J_tot_m4``, the compromise form of Eq. 4);
tables report ``J_tot`` with ``m = 1`` like the paper. The published figures of the problem
(its :class:`ccdmpc.problem.Reference`, if it has one) are printed beside ours; without one
those columns are "-". A study that is not in the store leaves its columns as "-". Pareto
plots show the non-dominated successful evaluations of the NSGA-II studies with the GA
designs marked. The store is only read (:mod:`ccdmpc.study.reader`); re-simulation is
:mod:`ccdmpc.study.trajectories`.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccdmpc.objectives import (  # noqa: E402
    MINIMIZED_TOTAL,
    metric_names,
    objective,
    objective_names,
)
from ccdmpc.problem import ProblemError, Reference, get_problem  # noqa: E402
from ccdmpc.study.reader import (  # noqa: E402
    DESIGNS,
    TITLES,
    StoredStudy,
    best_designs,
    read_studies,
)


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


def _plant_names(designs: dict) -> list[str]:
    for row in designs.values():
        if row is not None:
            return list(row["design"]["plant"])
    return []


def _controller_names(designs: dict, reference: Reference | None) -> list[str]:
    if reference is not None and reference.controller_symbols:
        return list(reference.controller_symbols)
    for row in designs.values():
        if row is not None:
            return list(row["design"]["controller"])
    return []


def design_table(title: str, roles: tuple[str, ...], designs: dict, studies: dict,
                 reference: Reference | None) -> str:
    """A Table 3/4-style markdown table: ours and the published figures side by side."""
    names = _plant_names(designs)
    symbols = reference.plant_symbols if reference is not None else ()
    with_theta = len(symbols) == len(names) and bool(names)
    published = reference.designs if reference is not None else {}
    header = ["", *[f"{TITLES[r]} ({who})" for r in roles for who in ("ours", "paper")]]
    lines = [f"**{title}**", "", "| " + " | ".join(header) + " |",
             "|" + "---|" * len(header)]

    def row(label, ours, paper):
        cells = [label]
        for r in roles:
            cells += [ours(designs[r]) if designs[r] is not None else "-",
                      paper(published[r]) if r in published else "-"]
        lines.append("| " + " | ".join(cells) + " |")

    for k, name in enumerate(names):
        label = f"{symbols[k]} `{name}`" if with_theta else f"`{name}`"
        row(label, lambda d, n=name: _fmt(d["design"]["plant"].get(n)),
            lambda p, k=k: _fmt(p["theta"][k]) if with_theta else "-")
    controller_symbols = reference.controller_symbols if reference is not None else {}
    for k, name in enumerate(_controller_names(designs, reference)):
        symbol = controller_symbols.get(name)
        row(f"{symbol} `{name}`" if symbol else f"`{name}`",
            lambda d, n=name: _fmt(d["design"]["controller"].get(n)),
            lambda p, k=k, known=bool(symbol): _fmt(p["phi"][k]) if known else "-")
    for name in objective_names():
        row(name, lambda d, n=name: _fmt(d["metrics"].get(n)),
            lambda p, n=name: _fmt(p.get(n)))
    row("J_tot (m = 1)", lambda d: _fmt(d["metrics"].get("J_tot_m1")),
        lambda p: _fmt(p["J_tot_m1"]))
    row("J_tot (m = 4, minimized)", lambda d: _fmt(d["metrics"].get(MINIMIZED_TOTAL)),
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
                         f"evaluation version `{study.record['code_version']}`.")
        else:
            lines.append(f"- {TITLES[r]}: study `{study.name}` is not in the store.")
    return "\n".join(lines) + "\n"


def reduction_table(designs: dict, reference: Reference | None) -> str:
    """Table 5: reductions against the initial design, ours and the published ones."""
    keys = (*objective_names(), "J_tot_m1")
    heads = (*(objective(n).title for n in objective_names()), "Total objective")
    header = ["", *[f"{h} ({who})" for h in heads for who in ("ours", "paper")]]
    lines = ["**Table 5. Reductions in objective function values as compared to the best "
             "initial design (ours beside the paper's).**", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    initial = designs["initial"]
    reference = reference or Reference()
    for role in ("plant_only", "sequential", "simultaneous"):
        cells = [TITLES[role]]
        for key in keys:
            ours = "-"
            if initial is not None and designs[role] is not None:
                ours = reduction(initial["metrics"].get(key), designs[role]["metrics"].get(key))
            cells += [ours, reference.reduction(role, key)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _weighted(row: dict | None, weights: dict) -> list[float] | None:
    if row is None:
        return None
    return [weights[n] * float(row["metrics"].get(n) or 0.0) for n in objective_names()]


def figure_total(designs: dict, reference: Reference | None, path: Path) -> Path:
    """Fig. 7(b): J_tot (m = 1) of the four designs, ours and the published ones."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.arange(len(DESIGNS))
    ours = [designs[d]["metrics"].get("J_tot_m1") if designs[d] else np.nan for d in DESIGNS]
    ax.bar(x - 0.2, [np.nan if v is None else v for v in ours], 0.4, label="ours")
    if reference is not None and reference.designs:
        paper = [reference.designs[d]["J_tot_m1"] if d in reference.designs else np.nan
                 for d in DESIGNS]
        ax.bar(x + 0.2, paper, 0.4, label="paper", alpha=0.6)
    ax.set_xticks(x, [TITLES[d] for d in DESIGNS], rotation=12, fontsize=8)
    ax.set_ylabel("J_tot (m = 1)")
    ax.set_title("Total objective of each design (Fig. 7b)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def figure_spider(designs: dict, weights: dict, reference: Reference | None,
                  path: Path) -> Path:
    """Fig. 7(a): spider plot of the weighted objectives w_i J_i (ours | published)."""
    names = objective_names()
    angles = np.linspace(0, 2 * np.pi, len(names), endpoint=False)
    closed = np.concatenate([angles, angles[:1]])
    published = reference.designs if reference is not None else {}
    panels = ("ours", "paper") if published else ("ours",)
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.6),
                             subplot_kw={"projection": "polar"}, squeeze=False)
    axes = axes[0]
    for ax, who in zip(axes, panels, strict=True):
        for d in DESIGNS:
            if who == "ours":
                values = _weighted(designs[d], weights)
            else:
                values = ([reference.weights[n] * published[d][n] for n in names]
                          if d in published and all(n in published[d] for n in names)
                          else None)
            if values is None:
                continue
            v = np.array(values + values[:1])
            ax.plot(closed, v, lw=1.4, label=TITLES[d])
            ax.fill(closed, v, alpha=0.08)
        ax.set_xticks(angles, [f"w·{n}" for n in names], fontsize=8)
        ax.set_title(f"weighted objectives ({who})", fontsize=10)
    axes[-1].legend(loc="upper right", bbox_to_anchor=(1.45, 1.1), fontsize=8)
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


def figure_pareto(study: StoredStudy, designs: dict, path: Path) -> Path | None:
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


def front_csv(study: StoredStudy, path: Path) -> Path | None:
    """The non-dominated designs of an NSGA-II study as CSV."""
    rows = study.unique_ok()
    if len(study.objectives) < 2 or not rows:
        return None
    front = nondominated(rows, study.objectives)
    names = [*front[0]["design"]["plant"], *front[0]["design"]["controller"]]
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*names, *metric_names(), "key"])
        for r in front:
            values = {**r["design"]["plant"], **r["design"]["controller"]}
            writer.writerow([*(repr(values[n]) for n in names),
                             *(r["metrics"].get(o) for o in metric_names()), r["key"]])
    return path


def problem_reference(problem: str | None) -> Reference | None:
    """The published figures of ``problem`` (None if it has none or cannot be loaded)."""
    if problem is None:
        return None
    try:
        return get_problem(problem).reference
    except (ProblemError, ImportError):
        return None


def write_tables(store_path, out, names: dict | None = None,
                 reference: Reference | None = None) -> list[Path]:
    """Write ``out/tables/table{3,4,5}.md`` and ``out/figures/*.png``; returns the paths.

    ``reference``: the published figures to print beside ours (default: those of the
    stored studies' problem).
    """
    out = Path(out)
    studies = read_studies(store_path, names)
    designs = best_designs(studies)
    problem = next((s.record["problem"] for s in studies.values() if s.exists), None)
    if reference is None:
        reference = problem_reference(problem)
    tables, figures = out / "tables", out / "figures"
    tables.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    written = []
    note = (f"From store `{store_path}`. Best = lowest J_tot (m = 4), the objective the GA "
            "minimizes; J_tot rows with m = 1 are what the paper reports.\n\n")
    t3 = tables / "table3.md"
    t3.write_text(note + design_table(
        "Table 3. Design variables and objective function values for the initial and "
        "plant-optimized systems.", ("initial", "plant_only"), designs, studies, reference))
    t4 = tables / "table4.md"
    t4.write_text(note + design_table(
        "Table 4. Design variables and objective function values for the sequential and "
        "simultaneous control co-design systems.", ("sequential", "simultaneous"), designs,
        studies, reference))
    t5 = tables / "table5.md"
    t5.write_text(note + reduction_table(designs, reference))
    written += [t3, t4, t5]
    weights = studies["plant_only"].weights
    written.append(figure_total(designs, reference, figures / "fig7b_total_objective.png"))
    written.append(figure_spider(designs, weights, reference,
                                 figures / "fig7a_weighted_objectives.png"))
    for role in ("pareto", "pareto_2obj"):
        study = studies[role]
        if not study.exists:
            continue
        fig = figure_pareto(study, designs, figures / f"{role}_front.png")
        csv_path = front_csv(study, tables / f"{role}_front.csv")
        written += [p for p in (fig, csv_path) if p is not None]
    return written
