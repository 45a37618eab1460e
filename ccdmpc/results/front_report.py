"""What the Pareto fronts add, for ``results/studies.md``.

For each NSGA-II study of the store (roles ``pareto`` and ``pareto_2obj``) with a
successful evaluation:

* the size of its front (:func:`ccdmpc.study.front.front_rows`) and each objective's
  [min, max] over it;
* its compromise pick (:func:`ccdmpc.study.reported.compromise_pick`) in J_tot against the
  simultaneous GA's best design, stated against the reruns' spread
  (:func:`ccdmpc.results.spread.order_statement`);
* the front against the GA studies: how many front members a design the GA studies
  evaluated dominates, and whether each GA study's best design is dominated by a front
  member or lies where the front does not reach, and the front of both pooled (what
  ``ccdmpc explore STUDY --pool ...`` draws) with its compromise pick. Only studies run
  with the same evaluation (settings hash, model and code version) are compared;
  dominance is between stored runs.
"""

from __future__ import annotations

from collections.abc import Sequence

from ccdmpc.objectives import MINIMIZED_TOTAL
from ccdmpc.results.cells import number_cell
from ccdmpc.results.explore import SAME_EVALUATION, pooled_rows
from ccdmpc.results.spread import order_statement
from ccdmpc.study.front import compromise_index, front_rows, total
from ccdmpc.study.reader import TITLES
from ccdmpc.study.reported import COMPROMISE_M, FRONTS

#: The single-objective GA studies a front is compared with.
GA_STUDIES = ("plant_only", "sequential", "simultaneous")


def dominates(a: dict, b: dict, objectives: Sequence[str]) -> bool:
    """Whether stored row ``a`` dominates row ``b`` in ``objectives`` (all minimized)."""
    x = [float(a["metrics"][o]) for o in objectives]
    y = [float(b["metrics"][o]) for o in objectives]
    return all(p <= q for p, q in zip(x, y, strict=True)) and x != y


def _pooled(study, ga: list, objectives: list) -> str:
    """The front of the study's and the GA studies' evaluations together, as ``ccdmpc
    explore STUDY --pool ...`` draws it, and its compromise pick."""
    evaluated, source = pooled_rows((study, *ga))
    front = front_rows(evaluated, objectives)
    weights = {o: study.weights[o] for o in objectives}
    pick = front[compromise_index(front, weights, COMPROMISE_M)]
    counts = ", ".join(f"{sum(source[r['key']] == s.name for r in front)} from "
                       f"`{s.name}`" for s in (study, *ga))
    return (f"Pooled with them (`ccdmpc explore {study.name} --pool "
            f"{' '.join(s.name for s in ga)}`), the front has {len(front)} members ({counts}); "
            f"its compromise pick comes from `{source[pick['key']]}`, with Eq. (4) at "
            f"{number_cell(total(pick, weights, COMPROMISE_M))}.")


def _same_evaluation(a, b) -> bool:
    return all(a.record.get(k) == b.record.get(k) for k in SAME_EVALUATION)


def front_lines(studies: dict, designs: dict, runs: dict) -> list[str]:
    """The section's Markdown lines (``studies``: :func:`ccdmpc.study.reader.read_studies`;
    ``designs``: :func:`ccdmpc.study.reader.best_designs`; ``runs``: the
    :func:`ccdmpc.results.spread.design_runs` of the reported designs, fronts' picks
    included)."""
    lines = []
    for role in FRONTS:
        study = studies.get(role)
        if study is None or not study.exists or not study.unique_ok():
            continue
        objectives = list(study.objectives)
        front = front_rows(study.unique_ok(), objectives)
        spans = ", ".join(
            f"{o} [{number_cell(min(r['metrics'][o] for r in front))}, "
            f"{number_cell(max(r['metrics'][o] for r in front))}]" for o in objectives)
        lines += [f"- `{study.name}` ({study.record['status']}; NSGA-II over "
                  f"{', '.join(objectives)}): {len(front)} non-dominated of "
                  f"{len(study.unique_ok())} successful designs. Over the front: {spans}."]
        lines += ["  - " + line for line in _progress(study)]
        pick, best = runs.get(role), runs.get("simultaneous")
        for metric, label in ((MINIMIZED_TOTAL, "J_tot (m = 4)"),
                              ("J_tot_m1", "J_tot (m = 1)")):
            lines.append("  - " + order_statement(
                f"the compromise pick of `{study.name}`", TITLES["simultaneous"], pick, best,
                metric, label) + ".")
        lines += ["  - " + line for line in _against_ga(study, studies, designs, front)]
    if not lines:
        return ["No NSGA-II study with a successful evaluation in the store yet."]
    return ["Each front's compromise pick is Eq. (4) with its manifest's weights and m = 4 "
            "(`ccdmpc explore`; each front's outputs are in `explore/` beside this page); "
            "dominance compares stored runs in the front's own objectives.", "", *lines]


def _progress(study) -> list[str]:
    """Each objective's lowest value evaluated by a quarter, half, three quarters and all of
    the stored generations: whether the front's ends were still moving."""
    last = max((r["generation"] for r in study.members), default=0)
    marks = sorted({max(1, round(last * q / 4)) for q in (1, 2, 3, 4)})
    if not marks:
        return []
    cells = []
    for o in study.objectives:
        lows = [min((float(r["metrics"][o]) for r in study.members
                     if r["status"] == "ok" and r["generation"] <= g
                     and isinstance(r["metrics"].get(o), (int, float))), default=None)
                for g in marks]
        cells.append(f"{o} " + ", ".join(number_cell(v) for v in lows))
    return [f"Lowest value evaluated by generation {', '.join(map(str, marks))}: "
            + "; ".join(cells) + "."]


def _against_ga(study, studies: dict, designs: dict, front: list[dict]) -> list[str]:
    objectives = list(study.objectives)
    ga = [studies[r] for r in GA_STUDIES
          if r in studies and studies[r].exists and _same_evaluation(studies[r], study)]
    if not ga:
        return ["No GA study of the same evaluation in the store to compare with."]
    pool = {row["key"]: row for s in ga for row in s.unique_ok()}
    beaten = sum(1 for f in front if any(dominates(p, f, objectives) for p in pool.values()))
    out = [f"{beaten} of its {len(front)} front members are dominated by one of the "
           f"{len(pool)} designs the GA studies ({', '.join(f'`{s.name}`' for s in ga)}) "
           "evaluated."]
    out.append(_pooled(study, ga, objectives))
    for role in GA_STUDIES:
        row = designs.get(role)
        if row is None or not _same_evaluation(studies[role], study):
            continue
        over = [f for f in front if dominates(f, row, objectives)]
        values = ", ".join(f"{o} {number_cell(row['metrics'][o])}" for o in objectives)
        out.append(f"{TITLES[role]} ({values}): " + (
            f"dominated by {len(over)} front members." if over else
            "no front member dominates it; the front does not reach it."))
    return out
