"""Figures of closed-loop runs: one plotter for one run (paper Fig. 4 style) and several
overlaid (Figs. 5-6); the two differ only in their :class:`PanelStyle`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ccdmpc.closedloop.cycle import MPS_TO_MPH
from ccdmpc.closedloop.record import ClosedLoopResult
from ccdmpc.mpc.spec import ControlSpec


@dataclass(frozen=True)
class PanelStyle:
    """Line widths (points), panel height (inches) and labels of a run figure."""

    panel_height_in: float
    line_width: float
    reference_width: float
    bound_width: float
    legend_size: int
    band: bool              # shade the band between a state's bounds
    readable_labels: bool   # "battery soc" rather than "battery_soc"
    speed_label_size: float | None  # of the speed axis label (None: matplotlib's default)


ONE_RUN = PanelStyle(2.1, 1.2, 1.0, 0.8, 8, band=True, readable_labels=True,
                     speed_label_size=None)
OVERLAID = PanelStyle(2.0, 1.1, 0.8, 0.7, 7, band=False, readable_labels=False,
                      speed_label_size=8)


def plot_runs(runs: dict[str, ClosedLoopResult], spec: ControlSpec, states, path: str | Path,
              title: str = "", style: PanelStyle = OVERLAID) -> Path:
    """The tracked speed (mph, with the reference of the first run) and the chosen states of
    the runs (label -> run), with each state's bounds.

    Parameters
    ----------
    states : sequence of str, optional
        Bounded-state labels to show (None: every bound of ``spec``, at most five).
    """
    bounds = {b.state: b for b in spec.bounds}
    chosen = list(states) if states is not None else list(bounds)[:5]
    panels = [spec.tracked.state, *chosen]
    # a Figure of its own (no pyplot: nothing global, and its import is not needed)
    fig = Figure(figsize=(8, style.panel_height_in * len(panels)))
    axes = fig.subplots(len(panels), 1, sharex=True)
    axes = np.atleast_1d(axes)
    scale = spec.tracked.reference_per_cycle_unit
    first = next(iter(runs.values()))
    for ax, label in zip(axes, panels, strict=True):
        tracked = label == spec.tracked.state
        if tracked:
            ax.plot(first.times_s, first.reference / scale * MPS_TO_MPH, "k--",
                    lw=style.reference_width, label="reference")
        for name, result in runs.items():
            y = result.state(label)
            ax.plot(result.times_s, y / scale * MPS_TO_MPH if tracked else y,
                    lw=style.line_width, label=name)
        b = None if tracked else bounds.get(label)
        if b is not None:
            if style.band:
                ax.axhspan(b.lower, b.upper, color="tab:green", alpha=0.08)
            ax.axhline(b.lower, color="tab:red", lw=style.bound_width, ls=":")
            ax.axhline(b.upper, color="tab:red", lw=style.bound_width, ls=":")
        text = b.name if b is not None and b.name else label
        if tracked:
            ax.set_ylabel("speed [mph]", fontsize=style.speed_label_size)
        else:
            ax.set_ylabel(text.replace("_", " ") if style.readable_labels else text,
                          fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=style.legend_size)
    if title:
        axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    _fixed_margins(fig, title=bool(title))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _fixed_margins(fig: Figure, title: bool) -> None:
    """Margins in inches (labels left, the time axis below, the title above), set directly:
    ``tight_layout`` measures them by drawing the whole figure once more (0.1 s for a
    full-cycle run)."""
    width, height = fig.get_size_inches()
    top = 0.45 if title else 0.15
    fig.subplots_adjust(left=0.85 / width, right=1.0 - 0.15 / width, bottom=0.5 / height,
                        top=1.0 - top / height, hspace=0.12)


def plot_run(result: ClosedLoopResult, spec: ControlSpec, path: str | Path,
             states: tuple[str, ...] | None = None, title: str = "") -> Path:
    """One run (vehicle against the reference, bounded states in their bands)."""
    return plot_runs({"vehicle": result}, spec, states, path, title, style=ONE_RUN)
