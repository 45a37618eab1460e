"""``ccdmpc explore``: the Pareto front of a stored NSGA-II study and its compromise choice.

Reads the store and never simulates (re-simulation is :mod:`ccdmpc.study.resimulate`):

* ``front.csv`` - the non-dominated successful evaluations (all study objectives minimized),
  sorted by the objectives in study order, ties by key; ``index`` is the row number;
* ``compromise.json`` - the row minimizing Eq. (4), ``J_tot = sum_i w_i J_i^m`` over the
  study's objectives, by :func:`ccdmpc.objectives.total_objective` (the J_i carry
  the internal normalizations of Eqs. 5-8; objectives outside the study weigh 0);
* ``front_pairs.png`` (pairwise objectives) and ``front_parallel.png`` (free design
  variables by their bounds - controller choices by position in the choice list - then the
  objectives by their range on the front), the compromise marked.

``--pool STUDY ...`` lets the successful evaluations of other studies of the same
evaluation (settings hash, model and code version) compete for the front, for example the
single-objective GA studies, whose designs an NSGA-II run of the same budget may not reach;
``front.csv`` then names the study each member comes from.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ccdmpc.objectives import metric_names, objective_names
from ccdmpc.problem import ProblemError, get_problem
from ccdmpc.study.front import compromise_index, front_rows, total
from ccdmpc.study.reader import StoreReader

FORMULA = "J_tot = sum_i w_i * J_i**m (Eq. 4; ccdmpc.objectives.total_objective)"


#: The study records that must agree for two studies' evaluations to share one front.
SAME_EVALUATION = ("settings_hash", "model_version", "code_version")


class ExploreError(ValueError):
    """Bad input to ``ccdmpc explore``: study, weights, m or front index."""


def number(text, kind):
    """``kind(text)``, or None when the text is not such a number."""
    try:
        return kind(str(text))
    except ValueError:
        return None


@dataclass(frozen=True)
class Front:
    """The non-dominated set of one stored multi-objective study.

    Attributes
    ----------
    study : str
    record : dict
        The study row of the store.
    objectives : tuple of str
        The study's NSGA-II objectives, in manifest order.
    default_weights : dict
        The manifest's outer weights (w_st, w_sc, w_en, w_size) by objective name.
    rows, evaluated : list of dict
        Front members in ``front.csv`` order; every successful evaluation, each once.
    pool : tuple of str
        The other studies whose evaluations competed for the front (``--pool``).
    sources : dict
        The study each evaluation key comes from (the first to hold it, ``study`` first).
    """

    study: str
    record: dict
    objectives: tuple[str, ...]
    default_weights: dict
    rows: list
    evaluated: list
    pool: tuple[str, ...] = ()
    sources: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        """How figures name the front: the study, and the pooled studies if any."""
        return repr(self.study) + (f" pooled with {', '.join(self.pool)}" if self.pool else "")


def pooled_rows(studies) -> tuple[list[dict], dict[str, str]]:
    """The successful evaluations of ``studies``, each key once, and the study each comes
    from (the first holding it)."""
    evaluated, sources = [], {}
    for study in studies:
        for row in study.unique_ok():
            if row["key"] not in sources:
                sources[row["key"]] = study.name
                evaluated.append(row)
    return evaluated, sources


def load_front(store_path, study: str, pool: Sequence[str] = ()) -> Front:
    """Read ``study`` (and the studies of ``pool``) from the store and compute the front
    of their successful evaluations in ``study``'s objectives (pymoo non-dominated
    sorting)."""
    with StoreReader(store_path) as reader:
        data = reader.stored_study(study)
        pooled = [reader.stored_study(name) for name in dict.fromkeys(pool) if name != study]
        names = reader.study_names()
    for s in (data, *pooled):
        if not s.exists:
            raise ExploreError(f"{store_path}: no study {s.name!r} (stored: "
                               f"{', '.join(names) or 'none'})")
    objectives = tuple(data.objectives)
    if data.record["algorithm"] != "nsga2" or len(objectives) < 2:
        raise ExploreError(f"study {study!r} is not multi-objective ({data.record['algorithm']}"
                           f" over {list(objectives)}); explore needs an NSGA-II study")
    for other in pooled:
        differs = [k for k in SAME_EVALUATION if other.record.get(k) != data.record.get(k)]
        if differs:
            raise ExploreError(f"--pool: study {other.name!r} was evaluated otherwise than "
                               f"{study!r} ({', '.join(differs)} differ); only studies of "
                               "the same evaluation can share a front")
    evaluated, sources = pooled_rows((data, *pooled))
    rows = front_rows(evaluated, objectives)
    if not rows:
        raise ExploreError(f"study {study!r} has no successful evaluations yet")
    return Front(study, data.record, objectives, dict(data.weights), rows, evaluated,
                 tuple(s.name for s in pooled), sources)


def parse_weights(texts, front: Front) -> dict[str, float]:
    """One weight per study objective (``["0.5,0.5"]`` or ``["0.5", "0.5"]``)."""
    others = [o for o in front.objectives if o not in objective_names()]
    if others:
        raise ExploreError(f"study {front.study!r} optimizes {others}: Eq. 4 combines only "
                           f"{list(objective_names())}")
    if not texts:
        return {o: front.default_weights[o] for o in front.objectives}
    items = [t for text in texts for t in str(text).split(",") if t.strip()]
    try:
        values = [float(t) for t in items]
    except ValueError:
        raise ExploreError(f"--weights: expected numbers, got {' '.join(texts)!r}") from None
    if len(values) != len(front.objectives):
        raise ExploreError(f"--weights: expected {len(front.objectives)} weights (one per "
                           f"objective {', '.join(front.objectives)}), got {len(values)}")
    for name, value in zip(front.objectives, values, strict=True):
        if not (math.isfinite(value) and value >= 0):
            raise ExploreError(f"--weights: the weight of {name} must be a number >= 0, "
                               f"got {value:g}")
    if not any(values):
        raise ExploreError("--weights: at least one weight must be > 0")
    return dict(zip(front.objectives, values, strict=True))


def parse_m(text) -> int:
    """The compromise-programming exponent m: an integer >= 1 (the paper uses 4)."""
    value = number(text, float)
    if value is None or not (math.isfinite(value) and value >= 1 and value == int(value)):
        raise ExploreError(f"--m: expected an integer >= 1 (the paper uses m = 4), got {text!r}")
    return int(value)


def compromise(front: Front, weights: dict, m: int) -> dict:
    """The front row minimizing Eq. (4) (lowest index on ties), as compromise.json."""
    totals = [total(row, weights, m) for row in front.rows]
    index = compromise_index(front.rows, weights, m)
    row = front.rows[index]
    pooled = {"pool": list(front.pool), "from_study": front.sources[row["key"]]} \
        if front.pool else {}
    return {"study": front.study, **pooled, "index": index, "key": row["key"],
            "objectives": {o: row["metrics"][o] for o in front.objectives},
            "J_tot": totals[index], "weights": dict(weights), "m": m, "formula": FORMULA,
            "design": row["design"], "first_generation": row["generation"],
            "other_metrics": {n: row["metrics"].get(n) for n in metric_names()
                              if n not in front.objectives},
            "J_tot_by_index": totals, "front_size": len(front.rows),
            "successful_evaluations": len(front.evaluated)}


def design_names(front: Front) -> list[str]:
    """Plant then controller design variable names, as stored."""
    design = front.rows[0]["design"]
    return [*design["plant"], *design["controller"]]


def write_front_csv(front: Front, path: Path) -> Path:
    """``front.csv``: index, design variables, study objectives, other J's, generation, key
    (and, for a pooled front, the study of each member)."""
    names = design_names(front)
    extra = [n for n in metric_names() if n not in front.objectives]
    source = ["study"] if front.pool else []
    with Path(path).open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["index", *names, *front.objectives, *extra, "first_generation",
                         "key", *source])
        for k, row in enumerate(front.rows):
            values = {**row["design"]["plant"], **row["design"]["controller"]}
            writer.writerow([k, *(repr(float(values[n])) for n in names),
                             *(repr(float(row["metrics"][o])) for o in front.objectives),
                             *(row["metrics"].get(n) for n in extra), row["generation"],
                             row["key"], *([front.sources[row["key"]]] if source else [])])
    return Path(path)


def normalizers(front: Front) -> dict:
    """Per free design variable ``value -> [0, 1]``, and its axis label."""
    import numpy as np

    free = set(front.record.get("definition", {}).get("free") or design_names(front))
    try:
        problem = get_problem(front.record["problem"])
        declared = problem.build_system().compose()
        bounds = {d.name: (float(d.lower), float(d.upper)) for d in declared.design_variables}
        controller_choices = problem.controller_choices
    except (ProblemError, ImportError):
        bounds, controller_choices = {}, {}
    out = {}
    for name in (n for n in design_names(front) if n in free):
        if name in controller_choices:
            choices = np.array(controller_choices[name])
            out[name] = (lambda v, c=choices: float(np.argmin(abs(c - v))) / (len(c) - 1),
                         f"{name}\n(choice #, {choices[0]:g}-{choices[-1]:g})")
            continue
        values = [r["design"]["plant"][name] for r in front.rows]
        lo, hi = bounds.get(name, (min(values), max(values)))
        where = "bounds" if name in bounds else "front range"
        out[name] = (lambda v, lo=lo, hi=hi: (v - lo) / (hi - lo) if hi > lo else 0.5,
                     f"{name}\n({where} {lo:g}-{hi:g})")
    return out


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def figure_pairs(front: Front, choice: dict, path: Path) -> Path:
    """Pairwise objective scatter: evaluated designs, the front, the compromise marked."""
    plt = _pyplot()
    objs = front.objectives
    pairs = [(a, b) for i, a in enumerate(objs) for b in objs[i + 1:]]
    cols = min(3, len(pairs))
    nrows = math.ceil(len(pairs) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.4 * cols, 4.0 * nrows), squeeze=False)
    chosen = front.rows[choice["index"]]
    for ax, (a, b) in zip(axes.flat, pairs, strict=False):
        every, best = ([[r["metrics"][o] for r in rows] for o in (a, b)]
                  for rows in (front.evaluated, front.rows))
        ax.scatter(*every, s=9, c="0.75", label="evaluated")
        ax.scatter(*best, s=18, c="C0", label="non-dominated")
        if len(objs) == 2:
            ax.plot(*best, c="C0", lw=0.8)
        ax.scatter([chosen["metrics"][a]], [chosen["metrics"][b]], marker="*", s=220,
                   c="C3", edgecolor="k", zorder=5, label=f"compromise (index {choice['index']})")
        for values, set_scale in zip(every, (ax.set_xscale, ax.set_yscale), strict=True):
            if min(values) > 0 and max(values) > 100 * min(values):  # > 2 decades: log
                set_scale("log")
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(pairs):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    weights = ", ".join(f"w({o}) = {w:g}" for o, w in choice["weights"].items())
    fig.suptitle(f"Study {front.label}: {len(front.rows)} non-dominated of "
                 f"{len(front.evaluated)} successful designs\ncompromise for {weights}, "
                 f"m = {choice['m']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def figure_parallel(front: Front, choice: dict, path: Path) -> Path:
    """Parallel coordinates of the front (normalized design variables, then objectives)."""
    plt = _pyplot()
    axes_def = normalizers(front)
    for o in front.objectives:
        values = [r["metrics"][o] for r in front.rows]
        lo, hi = min(values), max(values)
        axes_def[o] = (lambda v, lo=lo, hi=hi: (v - lo) / (hi - lo) if hi > lo else 0.5,
                       f"{o}\n(front {lo:.3g}-{hi:.3g})")
    names = list(axes_def)

    def line(row):
        values = {**row["design"]["plant"], **row["design"]["controller"], **row["metrics"]}
        return [axes_def[n][0](float(values[n])) for n in names]

    fig, ax = plt.subplots(figsize=(max(7.0, 1.1 * len(names)), 4.6))
    x = list(range(len(names)))
    for k, row in enumerate(r for j, r in enumerate(front.rows) if j != choice["index"]):
        ax.plot(x, line(row), c="C0", alpha=0.5, lw=1.0, marker="o", ms=3,
                label="non-dominated" if k == 0 else None)
    ax.plot(x, line(front.rows[choice["index"]]), c="C3", lw=2.6, marker="o", ms=5,
            label=f"compromise (index {choice['index']})", zorder=5)
    for xi in x:
        ax.axvline(xi, c="0.6", lw=0.6)
    ax.set_xticks(x, [axes_def[n][1] for n in names], fontsize=6.5, rotation=30, ha="right")
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("normalized value")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"Front of study {front.label} ({len(front.rows)} designs): design "
                 "variables by their bounds, objectives by their range", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def summary(front: Front, choice: dict) -> str:
    """What ``ccdmpc explore`` prints about the front and the compromise."""
    weights = ", ".join(f"{o}={w:g}" for o, w in choice["weights"].items())
    values = ", ".join(f"{o}={v:.4g}" for o, v in choice["objectives"].items())
    return (f"study {front.label}: {len(front.rows)} non-dominated of "
            f"{len(front.evaluated)} successful evaluations (objectives "
            f"{', '.join(front.objectives)})\ncompromise (weights {weights}; m={choice['m']}): "
            f"front index {choice['index']}, {values}, J_tot={choice['J_tot']:.4g}")


def write_explore(front: Front, choice: dict, out) -> list[Path]:
    """Write front.csv, compromise.json and the two figures into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compromise.json").write_text(json.dumps(choice, indent=2) + "\n")
    return [write_front_csv(front, out / "front.csv"), out / "compromise.json",
            figure_pairs(front, choice, out / "front_pairs.png"),
            figure_parallel(front, choice, out / "front_parallel.png")]
