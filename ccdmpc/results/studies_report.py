"""``results/studies.md``: what the co-design studies found, as answers with numbers.

Written by ``ccdmpc tables`` from the store (and only from it). Four questions:

1. **Does the paper's ordering hold** (J_tot: simultaneous < sequential < plant-only <
   initial)? Each step is stated against the spread of the reruns
   (:func:`ccdmpc.results.spread.order_statement`).
2. **How much does co-design gain over plant-only optimization?** The reductions of the
   sequential and simultaneous designs against the optimized plant, each with its [min,
   max] over the plant tolerances both designs were rerun at.
3. **Which controller variables does the GA choose, and why?** The chosen φ beside the
   paper's, then, over every successful evaluation of the simultaneous study, each value of
   each controller variable with how often it was evaluated, its share of the last
   generation and the median objectives of its designs: what the value buys.
4. **Every difference from the paper's Tables 3-5 larger than 10 %**, each with its stated
   cause. The causes are the project's measurements, kept in a TOML file beside the results
   (``--causes``; :func:`read_causes`); a difference no cause covers says so.

Then, where the tables pass them, what the Pareto fronts add
(:mod:`ccdmpc.results.front_report`).
"""

from __future__ import annotations

import statistics
import tomllib
from pathlib import Path

from ccdmpc.objectives import MINIMIZED_TOTAL
from ccdmpc.problem import Reference
from ccdmpc.results.cells import number_cell, reduction
from ccdmpc.results.order_causes import order_cause_lines, order_step
from ccdmpc.results.paper_tables import ORDER, order_lines
from ccdmpc.results.reduction_differences import (
    DIFFERENCE_LIMIT,
    cause_numbers,
    reduction_difference_lines,
)
from ccdmpc.results.spread import reduction_span, spread_cell
from ccdmpc.results.total_shares import study_weights, term_shares
from ccdmpc.study.reader import DESIGNS, TITLES

#: The figures compared with the paper's (question 4), with their labels.
COMPARED = (("J_st", "J_st"), ("J_sc", "J_sc"), ("J_en", "J_en"), ("J_size", "J_size"),
            ("J_tot_m1", "J_tot (m = 1)"), ("mean_abs_speed_error_mph", "mean error (mph)"))
#: Where the paper's design entry keeps each compared figure.
PAPER_KEY = {"mean_abs_speed_error_mph": "mph"}
#: The compared figures whose reductions Table 5 prints.
REDUCTIONS = tuple(pair for pair in COMPARED if pair[0] != "mean_abs_speed_error_mph")
#: The figures of question 2 and of the controller-variable table.
GAINS = (("J_tot_m1", "J_tot (m = 1)"), (MINIMIZED_TOTAL, "J_tot (m = 4)"), ("J_st", "J_st"),
         ("J_en", "J_en"), ("J_size", "J_size"))


class CausesError(ValueError):
    """The causes file is malformed (the message names the file and the entry)."""


def read_causes(path: Path | None) -> list[dict]:
    """The ``[[cause]]`` entries of ``path``: ``figures`` (the compared figures it explains),
    optional ``designs`` (roles; default every design), optional ``orders`` (the steps of
    the paper's order it explains, :mod:`ccdmpc.results.order_causes`) and ``text``; an
    entry needs ``figures`` or ``orders``. None or a missing file: no causes."""
    if path is None or not Path(path).is_file():
        return []
    try:
        entries = tomllib.loads(Path(path).read_text()).get("cause", [])
    except tomllib.TOMLDecodeError as exc:
        raise CausesError(f"{path}: {exc}") from None
    known = {key for key, _ in COMPARED}
    for k, entry in enumerate(entries, start=1):
        unknown = set(entry.get("figures", ())) - known
        if not entry.get("text") or not (entry.get("figures") or entry.get("orders")) \
                or unknown:
            raise CausesError(f"{path}: cause {k}: needs 'figures' (of {sorted(known)}) or "
                              f"'orders', and 'text'" + (f"; unknown figures {sorted(unknown)}"
                                                         if unknown else ""))
        steps = [o for o in entry.get("orders", ()) if order_step(o) is None]
        if steps:
            raise CausesError(f"{path}: cause {k}: orders {steps} are not steps of the "
                              f"paper's order (write 'better < worse' with neighbours of "
                              f"{' < '.join(ORDER)})")
        bad = set(entry.get("designs", ())) - set(DESIGNS)
        if bad:
            raise CausesError(f"{path}: cause {k}: unknown designs {sorted(bad)} "
                              f"(of {list(DESIGNS)})")
    return entries


def studies_report(studies: dict, runs: dict, reference: Reference | None,
                   causes: list[dict], store_path, fronts: list[str] = ()) -> str:
    """The page's Markdown (``studies``: :func:`ccdmpc.study.reader.read_studies`;
    ``runs``: :func:`ccdmpc.results.spread.design_runs` of the four designs; ``fronts``:
    the lines of :func:`ccdmpc.results.front_report.front_lines`, a section of their own
    where given)."""
    reference = reference or Reference()
    lines = ["# The co-design studies: what they found", "",
             f"Regenerated by `make tables` from `{store_path}`; every figure is the stored "
             "run, with its [min, max] over the reruns at other plant tolerances where the "
             "store holds them.", "", *_study_lines(studies), "",
             "## Does the paper's ordering hold?", "",
             "| design | J_tot (m = 1), ours | J_tot (m = 1), paper | J_tot (m = 4), ours |",
             "|---|---|---|---|"]
    for role in DESIGNS:
        paper = reference.designs.get(role, {}).get("J_tot_m1")
        lines.append(f"| {TITLES[role]} | {spread_cell(runs.get(role), 'J_tot_m1')} | "
                     f"{number_cell(paper)} | {spread_cell(runs.get(role), MINIMIZED_TOTAL)} |")
    order_causes = order_cause_lines(runs, causes)
    lines += ["", *order_lines(runs, list(zip(ORDER, ORDER[1:], strict=False))),
              *(["", *order_causes] if order_causes else []), "",
              "## What co-design gains over plant-only optimization", "",
              *_gain_lines(runs), "",
              "## The controller variables the GA chooses", "",
              *_controller_lines(studies, runs, reference), "",
              *_share_lines(studies, runs), "",
              *(["## What the Pareto fronts add", "", *fronts, ""] if fronts else []),
              "## Differences from the paper larger than 10 %", "",
              *_difference_lines(runs, reference, causes)]
    return "\n".join(lines) + "\n"


def _study_lines(studies: dict) -> list[str]:
    out = []
    for role, study in studies.items():
        if not study.exists:
            out.append(f"- `{role}`: not in the store.")
            continue
        algorithm = study.record["definition"].get("algorithm", {})
        total = int(algorithm.get("pop_size", 0)) * int(algorithm.get("n_gen", 0))
        done = max((r["generation"] for r in study.members), default=0)
        out.append(f"- `{study.name}`: {study.record['status']}, {len(study.unique_ok())} "
                   f"distinct designs evaluated of {total}, generations stored: {done} of "
                   f"{algorithm.get('n_gen', '?')}.")
    return out


def _gain_lines(runs: dict) -> list[str]:
    base = runs.get("plant_only")
    lines = ["Reduction against the optimized plant (negative: an increase); the bracket: "
             "its [min, max] over the tolerances both designs ran at.", "",
             "| design | " + " | ".join(label for _, label in GAINS) + " |",
             "|---|" + "---|" * len(GAINS)]
    for role in ("sequential", "simultaneous"):
        design = runs.get(role)
        cells = []
        for key, _ in GAINS:
            if base is None or design is None:
                cells.append("-")
                continue
            span = reduction_span(base, design, key)
            text = reduction(base.value(key), design.value(key))
            cells.append(text if span is None else f"{text} [{span[0]:.1f}, {span[1]:.1f}]")
        lines.append(f"| {TITLES[role]} | " + " | ".join(cells) + " |")
    return lines


def _controller_lines(studies: dict, runs: dict, reference: Reference) -> list[str]:
    names = _controller_names(runs)
    if not names:
        return ["No design in the store yet."]
    lines = ["| design | " + " | ".join(f"{n} (ours)" for n in names) + " | φ (paper) |",
             "|---|" + "---|" * len(names) + "---|"]
    for role in DESIGNS:
        r = runs.get(role)
        ours = [number_cell(r.row["design"]["controller"].get(n)) if r else "-" for n in names]
        paper = reference.designs.get(role, {}).get("phi")
        lines.append(f"| {TITLES[role]} | " + " | ".join(ours) + " | "
                     f"{', '.join(number_cell(v) for v in paper) if paper else '-'} |")
    study = studies.get("simultaneous")
    if study is None or not study.exists:
        return lines
    rows = study.unique_ok()
    last = max((m["generation"] for m in study.members), default=0)
    last_keys = [m["key"] for m in study.members if m["generation"] == last]
    lines += ["", f"Over the {len(rows)} successful evaluations of `{study.name}`: each "
              "value of each controller variable, how many designs were evaluated with it, "
              f"its share of generation {last}, and the median of each figure over its "
              "designs.", "",
              "| variable | value | designs | share of the last generation | "
              + " | ".join(f"median {label}" for _, label in GAINS) + " |",
              "|---|---|---|---|" + "---|" * len(GAINS)]
    by_key = {r["key"]: r for r in study.members}
    for name in names:
        values = sorted({r["design"]["controller"][name] for r in rows})
        for value in values:
            chosen = [r for r in rows if r["design"]["controller"][name] == value]
            share = sum(1 for k in last_keys
                        if by_key[k]["design"]["controller"][name] == value) / max(
                            len(last_keys), 1)
            medians = [_median([r["metrics"].get(key) for r in chosen]) for key, _ in GAINS]
            lines.append(f"| {name} | {number_cell(value)} | {len(chosen)} | {share:.0%} | "
                         + " | ".join(number_cell(m) for m in medians) + " |")
    return lines


def _share_lines(studies: dict, runs: dict) -> list[str]:
    """Each design's J_tot (m = 4) split into its terms, with its study's weights."""
    rows = []
    for role in DESIGNS:
        r, study = runs.get(role), studies.get("plant_only" if role == "initial" else role)
        if r is None or study is None or not study.exists:
            continue
        weights = study_weights(study.record)
        shares = None if weights is None else term_shares(r.row["metrics"], weights)
        if shares is not None:
            rows.append((role, shares))
    if not rows:
        return ["No design in the store yet whose objectives can be split."]
    names = list(rows[0][1])
    lines = ["What the minimized J_tot (m = 4) is made of at each design: each term "
             "w_i J_i^4 as a share of their sum, with the study's weights. With m = 4 the "
             "largest objective outweighs the others, so this is the objective the GA was in "
             "effect minimizing there.", "",
             "| design | " + " | ".join(f"share of {n}" for n in names) + " |",
             "|---|" + "---|" * len(names)]
    for role, shares in rows:
        lines.append(f"| {TITLES[role]} | "
                     + " | ".join(f"{shares.get(n, 0.0):.1%}" for n in names) + " |")
    return lines


def _controller_names(runs: dict) -> list[str]:
    for r in runs.values():
        if r is not None:
            return list(r.row["design"]["controller"])
    return []


def _median(values) -> float | None:
    finite = [float(v) for v in values if isinstance(v, (int, float))]
    return statistics.median(finite) if finite else None


def _difference_lines(runs: dict, reference: Reference, causes: list[dict]) -> list[str]:
    rows = []
    for role in DESIGNS:
        paper_design, ours = reference.designs.get(role, {}), runs.get(role)
        for key, label in COMPARED:
            paper = paper_design.get(PAPER_KEY.get(key, key))
            value = ours.value(key) if ours is not None else None
            if paper is None or value is None:
                continue
            change = (value - paper) / abs(paper) if paper != 0 else (
                0.0 if value == 0 else float("inf"))
            if abs(change) > DIFFERENCE_LIMIT:
                rows.append((role, key, label, value, paper, change))
    reductions, uncovered = reduction_difference_lines(runs, reference, causes, REDUCTIONS)
    if not rows and not reductions:
        return ["None (or no design with a published counterpart in the store yet)."] + (
            ["", "Causes (measured):", "",
             *[f"{k}. {c['text'].strip()}" for k, c in enumerate(causes, start=1)]]
            if causes else [])
    lines = ["| design | figure | ours | paper | ours vs paper | cause |",
             "|---|---|---|---|---|---|"]
    for role, key, label, value, paper, change in rows:
        numbers = cause_numbers(causes, (role,), key)
        uncovered += not numbers
        ratio = "∞" if change == float("inf") else f"{change:+.0%}"
        lines.append(f"| {TITLES[role]} | {label} | {number_cell(value)} | "
                     f"{number_cell(paper)} | {ratio} | "
                     f"{', '.join(f'({k})' for k in numbers) or 'not stated yet'} |")
    lines += reductions
    if causes:
        lines += ["", "Causes (measured):", ""]
        lines += [f"{k}. {c['text'].strip()}" for k, c in enumerate(causes, start=1)]
    if uncovered:
        lines += ["", f"{uncovered} difference(s) above have no stated cause yet."]
    return lines
