"""The paper's Fig. 7: the total objective of each design (7b) and the weighted individual
objectives as a spider plot (7a), ours beside the published ones."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccdmpc.objectives import objective_names  # noqa: E402
from ccdmpc.problem import Reference  # noqa: E402
from ccdmpc.study.reader import DESIGNS, TITLES  # noqa: E402


def _weighted(row: dict | None, weights: dict) -> list[float] | None:
    if row is None:
        return None
    return [weights[n] * float(row["metrics"].get(n) or 0.0) for n in objective_names()]


def figure_data_path(path: Path) -> Path:
    """Where the figure at ``path`` keeps the values it plots (a CSV beside the PNG), so a
    regenerated figure can be compared by its data."""
    return path.with_suffix(".csv")


def _write_data(path: Path, header: tuple[str, ...], rows: list[tuple]) -> None:
    """The plotted values, each float written exactly (``repr``); missing ones empty."""
    with figure_data_path(path).open("w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        for row in rows:
            writer.writerow(["" if v is None or (isinstance(v, float) and np.isnan(v))
                             else repr(float(v)) if isinstance(v, (float, np.floating))
                             else v for v in row])


def figure_total(designs: dict, reference: Reference | None, path: Path) -> Path:
    """Fig. 7(b): J_tot (m = 1) of the four designs, ours and the published ones; the bars'
    values also go to :func:`figure_data_path`."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.arange(len(DESIGNS))
    ours = [designs[d]["metrics"].get("J_tot_m1") if designs[d] else np.nan for d in DESIGNS]
    ax.bar(x - 0.2, [np.nan if v is None else v for v in ours], 0.4, label="ours")
    paper = [np.nan] * len(DESIGNS)
    if reference is not None and reference.designs:
        paper = [reference.designs[d]["J_tot_m1"] if d in reference.designs else np.nan
                 for d in DESIGNS]
        ax.bar(x + 0.2, paper, 0.4, label="paper", alpha=0.6)
    _write_data(path, ("design", "J_tot_m1_ours", "J_tot_m1_paper"),
                [(d, None if o is None else float(o), float(p))
                 for d, o, p in zip(DESIGNS, ours, paper, strict=True)])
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
    """Fig. 7(a): spider plot of the weighted objectives w_i J_i (ours | published); the
    plotted values also go to :func:`figure_data_path`."""
    names = objective_names()
    angles = np.linspace(0, 2 * np.pi, len(names), endpoint=False)
    closed = np.concatenate([angles, angles[:1]])
    published = reference.designs if reference is not None else {}
    panels = ("ours", "paper") if published else ("ours",)
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.6),
                             subplot_kw={"projection": "polar"}, squeeze=False)
    axes = axes[0]
    plotted = []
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
            plotted += [(who, d, n, float(value)) for n, value in zip(names, values,
                                                                       strict=True)]
            v = np.array(values + values[:1])
            ax.plot(closed, v, lw=1.4, label=TITLES[d])
            ax.fill(closed, v, alpha=0.08)
        ax.set_xticks(angles, [f"w·{n}" for n in names], fontsize=8)
        ax.set_title(f"weighted objectives ({who})", fontsize=10)
    axes[-1].legend(loc="upper right", bbox_to_anchor=(1.45, 1.1), fontsize=8)
    fig.suptitle("Weighted individual objectives (Fig. 7a); the utopia point is the centre")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    _write_data(path, ("panel", "design", "objective", "weighted_value"), plotted)
    plt.close(fig)
    return path


def figure_convergence(studies: dict, path: Path) -> Path:
    """The best value of the minimized objective after each generation, one line per
    stored study (log scale); the plotted values also go to :func:`figure_data_path`."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    plotted = []
    for study in studies.values():
        if not study.exists or not study.generations:
            continue
        points = [(g["generation"], g["best_value"]) for g in study.generations
                  if g["best_value"] is not None]
        plotted += [(study.name, g, float(v)) for g, v in points]
        if points:
            ax.plot(*zip(*points, strict=True), marker=".", lw=1.2, label=study.name)
    _write_data(path, ("study", "generation", "best_value"), plotted)
    ax.set_xlabel("generation")
    ax.set_ylabel("best J_tot (m = 4) so far")
    if plotted:
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    ax.set_title("Convergence of each study")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
