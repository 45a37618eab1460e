"""The cross-evaluation figure: J_st and J_en of each design on each cycle, with whiskers
spanning [min, max] over the run at the study's plant tolerance and its reruns (read from
:func:`ccdmpc.results.cross_report.read_cross`; nothing here simulates)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: The figures plotted, one row of panels each: (metric key, axis label).
PLOTTED = (("J_st", "J_st"), ("J_en", "J_en"))


def _bars(designs: dict, cycle: str, metric: str):
    """Per design: the value at the study's tolerance (NaN: none) and the whisker
    lengths below and above it (0 without reruns)."""
    values, low, high = [], [], []
    for d in designs.values():
        runs = d.runs.get(cycle)
        value = runs.value(metric) if runs is not None and runs.row["status"] == "ok" else None
        span = runs.span(metric) if value is not None else None
        values.append(np.nan if value is None else value)
        low.append(0.0 if span is None else value - span[0])
        high.append(0.0 if span is None else span[1] - value)
    return np.array(values), np.array([low, high])


def figure_cross(designs: dict, cycles: list[str], path: Path) -> Path:
    """Write the figure: a column of panels per cycle, a row per :data:`PLOTTED` figure,
    one bar per design (no bar: not run or failed); returns ``path``."""
    columns = max(1, len(cycles))
    fig, axes = plt.subplots(len(PLOTTED), columns, figsize=(3.4 * columns + 0.6, 5.6),
                             squeeze=False)
    x = np.arange(len(designs))
    names = [d.title for d in designs.values()]
    colours = [f"C{k}" for k in range(len(designs))]
    for j, cycle in enumerate(cycles):
        for i, (metric, label) in enumerate(PLOTTED):
            ax = axes[i][j]
            values, whiskers = _bars(designs, cycle, metric)
            ax.bar(x, values, 0.7, color=colours, yerr=whiskers, capsize=4,
                   error_kw={"elinewidth": 1.2})
            ax.set_xticks(x, names if i == len(PLOTTED) - 1 else [""] * len(names),
                          rotation=25, ha="right", fontsize=7)
            ax.tick_params(axis="y", labelsize=7)
            if j == 0:
                ax.set_ylabel(label)
            if i == 0:
                ax.set_title(cycle, fontsize=10)
    if not cycles:
        axes[0][0].text(0.5, 0.5, "no cross-evaluation runs stored", ha="center",
                        va="center", transform=axes[0][0].transAxes)
    fig.suptitle("Best designs on each cycle alone: the run at the study's plant tolerance, "
                 "whiskers [min, max] over its reruns", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130, metadata={"Software": None})
    plt.close(fig)
    return Path(path)
