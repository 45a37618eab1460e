"""Each cross-evaluated design scored over the robust study's cycles, as that study scores.

The robust study scores a design by one closed loop per cycle of its manifest's
``[run] cycles`` and :func:`ccdmpc.study.cycle_set.aggregate_metrics` of them: J_st, J_sc
and J_en the weighted means ``sum_c w_c J_c / sum_c w_c`` of the per-cycle values, J_size
the design's own, J_tot (m = 1, 4) Eq. (4) of those with the study's outer weights. Here
the same function is applied to every reported design's single-cycle cross-evaluation
runs, at each plant tolerance at which the runs of all cycles are stored: the UDDS
designs get the score the robust study's GA would have given them, beside the robust
design's own. All objectives are dimensionless (scaled as in Eqs. 5-8).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ccdmpc.objectives import MINIMIZED_TOTAL, ObjectiveSettings
from ccdmpc.results.cells import number_cell
from ccdmpc.results.cross_compare import comparison
from ccdmpc.results.spread import DesignRuns, spread_cell
from ccdmpc.study.cross_evaluation import manifest_cycle_weights
from ccdmpc.study.cycle_set import aggregate_metrics

#: The score's figures: (metric key, column title).
SCORED = (("J_st", "J_st"), ("J_sc", "J_sc"), ("J_en", "J_en"), ("J_size", "J_size"),
          (MINIMIZED_TOTAL, "J_tot (m = 4)"))


def _aggregate(rows: list[dict], weights: Mapping[str, float],
               settings: ObjectiveSettings) -> dict:
    per_cycle = {c: r["metrics"] for c, r in zip(weights, rows, strict=True)}
    return aggregate_metrics(per_cycle, weights, settings)


def scored_runs(runs: Mapping[str, DesignRuns | None], weights: Mapping[str, float],
                settings: ObjectiveSettings) -> DesignRuns | None:
    """The design's score over the cycles of ``weights`` from its per-cycle ``runs``: the
    score at the study's tolerance as the stored run, one rerun per tolerance at which
    every cycle's rerun is stored (failed if one of them failed); None unless every cycle's
    run at the study's tolerance is stored and succeeded."""
    per_cycle = [runs.get(c) for c in weights]
    if any(r is None or r.row["status"] != "ok" for r in per_cycle):
        return None
    row = {"status": "ok", "metrics": _aggregate([r.row for r in per_cycle], weights,
                                                 settings)}
    reruns = {}
    for tolerance in sorted(set.intersection(*(set(r.reruns) for r in per_cycle))):
        rows = [r.reruns[tolerance] for r in per_cycle]
        ok = all(x["status"] == "ok" for x in rows)
        reruns[tolerance] = {"status": "ok" if ok else "failed",
                             "metrics": _aggregate(rows, weights, settings) if ok else {}}
    return DesignRuns(row, reruns)


def stored_total(design) -> float | None:
    """The robust design's J_tot (m = 4) as its study stored it (None: not finite)."""
    value = (design.row or {}).get(MINIMIZED_TOTAL)
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def convergence_lines(design) -> list[str]:
    """How the study's lowest J_tot (m = 4) fell: its value by every fifth generation and
    the last, and the last generation's change in % (none before two generations)."""
    stored = design.best_by_generation
    if len(stored) < 2:
        return []
    lowest, running = {}, math.inf
    for generation in sorted(stored):
        running = min(running, stored[generation])
        lowest[generation] = running
    last = max(lowest)
    marks = sorted({g for g in lowest if g % 5 == 0} | {last})
    text = (f"- Study `{design.study}`'s lowest J_tot (m = 4) by generation "
            f"{', '.join(map(str, marks))}: {', '.join(number_cell(lowest[g]) for g in marks)}")
    before = lowest.get(last - 1)
    if before:
        text += (f"; generation {last}, the last stored, changed it by "
                 f"{(lowest[last] - before) / abs(before) * 100:+.1f} %")
    return [text + "."]


def score_section(designs: dict) -> list[str]:
    """The section's lines: a table of every design's score over the robust study's
    cycles (``designs``: :class:`ccdmpc.results.cross_report.CrossDesign` by role), the
    check of the robust design's score against its stored evaluation, and per other
    design its J_tot (m = 4) against the robust design's."""
    robust = designs["robust"]
    weights = manifest_cycle_weights(robust.manifest_text)
    if robust.row is None or not weights:
        why = ("does not run over several cycles" if robust.row is not None else
               "has no successful evaluation" if robust.exists else "is not in the store")
        return [f"Not computed: study `{robust.study}` {why}."]
    settings = ObjectiveSettings(weights=robust.weights)
    names = ", ".join(weights)
    lines = [f"Each design scored as study `{robust.study}` scores its designs: its runs on "
             f"{names} (weights {', '.join(f'{w:g}' for w in weights.values())}) combined "
             "into weighted means of J_st, J_sc and J_en, J_size its own, J_tot (m = 4) "
             "Eq. (4) of those, the objective that study's GA minimized. Each figure: at the "
             "study's tolerance, then [min, max] over the tolerances at which every cycle's "
             "run is stored.", ""]
    heads = ["design", "study", *(title for _, title in SCORED)]
    lines += ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    scores = {}
    for role, d in designs.items():
        scores[role] = scored_runs(d.runs, weights, settings) if d.row else None
        cells = ([spread_cell(scores[role], m) for m, _ in SCORED] if scores[role] else
                 ["-" if d.row is None else "not run on every cycle"] * len(SCORED))
        lines.append(f"| {d.title} | `{d.study}` | " + " | ".join(cells) + " |")
    lines.append("")
    own, stored = scores["robust"], stored_total(robust)
    if own is not None and stored is not None:
        mine = own.value(MINIMIZED_TOTAL)
        lines.append(f"- Check: the robust design's J_tot (m = 4) from its single-cycle runs "
                     f"is {number_cell(mine, 6)}; its study stored "
                     f"{number_cell(stored, 6)} for it (relative difference "
                     f"{abs(mine - stored) / abs(stored):.1e}).")
    lines += convergence_lines(robust)
    label = f"{' + '.join(weights)} together"
    for role, d in designs.items():
        if role == "robust":
            continue
        if scores[role] is None or own is None:
            whose = d.title if scores[role] is None else "the robust design"
            lines.append(f"- {d.title} (`{d.study}`) against the robust design: not "
                         f"compared ({whose}'s run on one of {names} is missing or "
                         "failed).")
            continue
        lines.append("- " + comparison(label, (f"{d.title} (`{d.study}`)", scores[role]),
                                    (f"the robust design (`{robust.study}`)", own),
                                    ("loses", "gains")))
    return lines
