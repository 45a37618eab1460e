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


@dataclass(frozen=True)
class Panel:
    """One panel of a run figure: a state's label, its name in the figure, its bounds (None:
    unbounded) and its values at the run's times."""

    label: str
    name: str
    bounds: tuple[float, float] | None
    values: np.ndarray


@dataclass(frozen=True)
class RunSeries:
    """What a run figure plots of one run: its times (s), the reference and the tracked
    speed (mph), and a :class:`Panel` per chosen state. Stored as JSON
    (:meth:`to_json`), a figure is drawn again without the run."""

    times_s: np.ndarray
    reference_mph: np.ndarray
    speed_mph: np.ndarray
    panels: tuple[Panel, ...]

    def to_json(self) -> dict:
        """A JSON-ready form (floats as Python floats, exactly as stored)."""
        return {"times_s": self.times_s.tolist(), "reference_mph": self.reference_mph.tolist(),
                "speed_mph": self.speed_mph.tolist(),
                "panels": [{"label": p.label, "name": p.name,
                            "bounds": None if p.bounds is None else list(p.bounds),
                            "values": p.values.tolist()} for p in self.panels]}

    @classmethod
    def from_json(cls, data: dict) -> RunSeries:
        """The series :meth:`to_json` wrote."""
        return cls(np.asarray(data["times_s"], float), np.asarray(data["reference_mph"], float),
                   np.asarray(data["speed_mph"], float),
                   tuple(Panel(p["label"], p["name"],
                               None if p["bounds"] is None else tuple(p["bounds"]),
                               np.asarray(p["values"], float)) for p in data["panels"]))


def run_series(result: ClosedLoopResult, spec: ControlSpec, states=None) -> RunSeries:
    """The series of ``result`` a run figure plots: the tracked speed and the chosen
    bounded states (None: every bound of ``spec``, at most five)."""
    bounds = {b.state: b for b in spec.bounds}
    chosen = list(states) if states is not None else list(bounds)[:5]
    scale = spec.tracked.reference_per_cycle_unit
    panels = []
    for label in chosen:
        b = bounds.get(label)
        panels.append(Panel(label, b.name if b is not None and b.name else label,
                            None if b is None else (b.lower, b.upper), result.state(label)))
    return RunSeries(result.times_s, result.reference / scale * MPS_TO_MPH,
                     result.state(spec.tracked.state) / scale * MPS_TO_MPH, tuple(panels))


def plot_runs(runs: dict[str, ClosedLoopResult], spec: ControlSpec, states, path: str | Path,
              title: str = "", style: PanelStyle = OVERLAID) -> Path:
    """The tracked speed (mph, with the reference of the first run) and the chosen states of
    the runs (label -> run), with each state's bounds.

    Parameters
    ----------
    states : sequence of str, optional
        Bounded-state labels to show (None: every bound of ``spec``, at most five).
    """
    return plot_series({name: run_series(r, spec, states) for name, r in runs.items()}, path,
                       title, style)


def plot_series(runs: dict[str, RunSeries], path: str | Path, title: str = "",
                style: PanelStyle = OVERLAID) -> Path:
    """:func:`plot_runs` of runs' stored series (name -> :class:`RunSeries`, all with the
    first one's panels)."""
    first = next(iter(runs.values()))
    # a Figure of its own (no pyplot: nothing global, and its import is not needed)
    fig = Figure(figsize=(8, style.panel_height_in * (1 + len(first.panels))))
    axes = np.atleast_1d(fig.subplots(1 + len(first.panels), 1, sharex=True))
    ax = axes[0]
    ax.plot(first.times_s, first.reference_mph, "k--", lw=style.reference_width,
            label="reference")
    for name, series in runs.items():
        ax.plot(series.times_s, series.speed_mph, lw=style.line_width, label=name)
    ax.set_ylabel("speed [mph]", fontsize=style.speed_label_size)
    ax.grid(alpha=0.3)
    for k, (ax, panel) in enumerate(zip(axes[1:], first.panels, strict=True)):
        for name, series in runs.items():
            ax.plot(series.times_s, series.panels[k].values, lw=style.line_width, label=name)
        if panel.bounds is not None:
            if style.band:
                ax.axhspan(*panel.bounds, color="tab:green", alpha=0.08)
            for bound in panel.bounds:
                ax.axhline(bound, color="tab:red", lw=style.bound_width, ls=":")
        ax.set_ylabel(panel.name.replace("_", " ") if style.readable_labels else panel.name,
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
