"""A report of one stored study: its best design beside its initial one, with the spread.

For a system that has no published study to compare with (``problems/bev``), or a study
of one's own, ``ccdmpc report STUDY`` writes one Markdown file from a store:

* what ran: problem, algorithm and size, cycle, free variables, evaluation version, how
  many evaluations were stored and how many failed;
* **the initial design** (the best of generation 1, as Table 3 defines it) beside **the
  best design** of the study: every design variable, every objective and the mean speed
  error, each objective as the stored run then its [min, max] over the plant-tolerance
  reruns that ``ccdmpc reruns`` stored (:mod:`ccdmpc.results.spread`), and the change;
* whether "best < initial" in the minimized objective holds beyond that spread;
* the best value of each finished generation (the GA's convergence).

The store is only read (:class:`ccdmpc.study.reader.StoreReader`).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from ccdmpc.objectives import metric_names, minimized_objective
from ccdmpc.results.cells import number_cell, reduction
from ccdmpc.results.spread import design_runs, order_statement, rerun_note, spread_cell
from ccdmpc.study.reader import StoredStudy, StoreReader
from ccdmpc.study.reported import RERUN_TOLERANCES
from ccdmpc.study.store import StoreError

#: The mean speed error, reported beside the objectives [mph].
SPEED_ERROR = "mean_abs_speed_error_mph"


def write_study_report(store_path, study: str, out) -> Path:
    """Write the report of ``study`` in the store at ``store_path`` to ``out`` (a ``.md``
    file); raises :class:`~ccdmpc.study.store.StoreError` naming the study if the store
    does not hold it."""
    with StoreReader(store_path) as reader:
        stored = reader.stored_study(study)
        if not stored.exists:
            raise StoreError(f"study {study!r} is not in store {store_path} "
                             f"(it holds: {', '.join(reader.study_names()) or 'none'})")
        designs = {"initial": stored.best(generation=1), "best": stored.best()}
        runs = design_runs(designs, reader.reruns(r["key"] for r in designs.values() if r))
    metric = minimized_objective(stored.objectives)
    lines = [f"# Study `{study}` (problem `{stored.record['problem']}`)", "",
             *_setup_lines(store_path, stored), "",
             "## The best design beside the initial design", "",
             "Initial: the best design of generation 1. Best: the lowest "
             f"`{metric}` of the study. Each objective: the stored run, then [min, max] over "
             "it and its reruns with the plant at rtol = atol = "
             f"{', '.join(f'{t:g}' for t in RERUN_TOLERANCES)} (`ccdmpc reruns`). Change: "
             "of the stored runs, best against initial.", "",
             *_design_table(designs, runs), "",
             "- " + order_statement("best", "initial", runs["best"], runs["initial"], metric,
                                    f"`{metric}`"),
             *(f"- {role}: {rerun_note(runs[role], RERUN_TOLERANCES)}"
               for role in ("initial", "best") if runs[role] is not None), "",
             "## Convergence", "",
             f"| generation | evaluations so far | best `{metric}` |", "|---|---|---|",
             *(f"| {g['generation']} | {g['n_evaluations']} | {number_cell(g['best_value'], 4)} |"
               for g in stored.generations)]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    return out


def _setup_lines(store_path, stored: StoredStudy) -> list[str]:
    """What ran: the study's definition, its size and what the store holds of it."""
    record, definition = stored.record, stored.record["definition"]
    algorithm = definition.get("algorithm", {})
    run = tomllib.loads(record["manifest_text"]).get("run", {})
    cycle = run.get("cycle") or ", ".join(run.get("cycles", [])) or "-"
    ok = len(stored.unique_ok())
    failed = len({r["key"] for r in stored.members if r["status"] != "ok"})
    total = int(algorithm.get("pop_size", 0)) * int(algorithm.get("n_gen", 0))
    return [f"- From store `{store_path}`; the study is {record['status']}.",
            f"- {algorithm.get('name', '?')} population {algorithm.get('pop_size', '?')} x "
            f"{algorithm.get('n_gen', '?')} generations ({total} evaluations) over `{cycle}`; "
            f"objectives {', '.join(f'`{o}`' for o in stored.objectives)}.",
            f"- Free variables: {', '.join(f'`{v}`' for v in definition.get('free', []))}.",
            f"- Stored: {ok} distinct designs evaluated, {failed} failed.",
            f"- Evaluation version `{record['code_version']}`."]


def _design_table(designs: dict, runs: dict) -> list[str]:
    """Rows of every design variable, objective and the speed error: initial, best, change."""
    initial, best = designs["initial"], designs["best"]
    if initial is None or best is None:
        return ["(no successful evaluation stored yet)"]
    lines = ["|  | initial | best | change |", "|---|---|---|---|"]
    for part in ("plant", "controller"):
        for name in best["design"][part]:
            a, b = initial["design"][part][name], best["design"][part][name]
            lines.append(f"| {name} | {number_cell(a)} | {number_cell(b)} | "
                         f"{_relative(a, b)} |")
    for name in (*metric_names(), SPEED_ERROR):
        a, b = runs["initial"].value(name), runs["best"].value(name)
        lines.append(f"| {name} | {spread_cell(runs['initial'], name)} | "
                     f"{spread_cell(runs['best'], name)} | {reduction(a, b)} |")
    lines.append(f"| found in generation | {initial['first_generation']} | "
                 f"{best['first_generation']} | |")
    return lines


def _relative(initial: float, value: float) -> str:
    """The change of a design variable in % of its initial value."""
    if initial == 0:
        return "-"
    return f"{(value - initial) / abs(initial) * 100:+.1f}%"
