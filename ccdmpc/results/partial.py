"""A report of the evaluations stored so far for one study (also an unfinished one).

``ccdmpc tables`` reports finished generations only; this lists every stored evaluation
of a study, so that a study run in parts shows what has run.
"""

from __future__ import annotations

import json
import statistics
from datetime import datetime, timedelta
from pathlib import Path

from ccdmpc.objectives import MINIMIZED_TOTAL, metric_names
from ccdmpc.study.reader import StoreReader


def partial_study_report(store: Path, study: str, out: Path) -> Path:
    """Write a Markdown table of ``study``'s stored evaluations (best ``J_tot_m4`` first)."""
    with StoreReader(store) as reader:
        rows = reader.first_evaluations(study)
        info = reader.study(study)
    columns = metric_names()
    ranked = columns.index(MINIMIZED_TOTAL)
    records, stamps = [], []
    for row in rows:
        stamps.append((datetime.fromisoformat(row["created_at"]), row["wall_s"]))
        records.append((row["design"], row["status"], row["reason"],
                        [row.get(c) for c in columns], row["metrics"] or {}, row["wall_s"]))
    ok = [r for r in records if r[1] == "ok" and r[3][ranked] is not None]
    ok.sort(key=lambda r: r[3][ranked])
    names = list(ok[0][0]["plant"]) if ok else []
    lines = [f"# Study `{study}`: the evaluations stored so far", "",
             f"From `{store}`: {len(records)} evaluations ({len(ok)} ok). The study runs in "
             "parts (`ccdmpc optimize ... --resume`); this table lists every stored evaluation, "
             "best J_tot (m = 4) first.", "", *_progress_lines(info, stamps), "",
             "| # | " + " | ".join(names) + " | " + " | ".join(columns)
             + " | mean error (mph) | wall (s) |",
             "|" + "---|" * (len(names) + len(columns) + 3)]
    for k, (d, _, _, obj, m, wall) in enumerate(ok, start=1):
        values = " | ".join(f"{d['plant'][n]:.3g}" for n in names)
        objs = " | ".join(f"{v:.4g}" for v in obj)
        err = m.get("mean_abs_speed_error_mph")
        lines.append(f"| {k} | {values} | {objs} | {err:.3g} | {wall:.0f} |")
    failed = [r for r in records if r[1] != "ok"]
    if failed:
        lines += ["", "Failed evaluations:", ""]
        lines += [f"- {json.dumps(r[0]['plant'])}: {r[2]}" for r in failed]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    return out


def _progress_lines(info, stamps: list[tuple[datetime, float]]) -> list[str]:
    """Study size, versions, the measured rate and what the rest would take at that rate."""
    if info is None:
        return []
    definition = info["definition"]
    code_version, model_version = info["code_version"], info["model_version"]
    algorithm = definition.get("algorithm", {})
    total = int(algorithm.get("pop_size", 0)) * int(algorithm.get("n_gen", 0))
    fixed = definition.get("fixed") or {}
    lines = [f"- Study size: {algorithm.get('name', '?')} population "
             f"{algorithm.get('pop_size', '?')} x {algorithm.get('n_gen', '?')} generations "
             f"= {total} evaluations; {len(stamps)} stored ({len(stamps) / max(total, 1):.1%})."
             + (f" Fixed: {', '.join(f'{k} = {v:g}' for k, v in fixed.items())}."
                if fixed else ""),
             f"- Evaluation version `{code_version}`, model version `{model_version[:12]}`."]
    if stamps:
        walls = [w for _, w in stamps]
        start = min(t - timedelta(seconds=w) for t, w in stamps)
        span_h = (max(t for t, _ in stamps) - start).total_seconds() / 3600.0
        line = f"- Wall time per evaluation: median {statistics.median(walls):.0f} s " \
               f"(range {min(walls):.0f}-{max(walls):.0f} s)."
        if span_h > 0:
            rate = len(stamps) / span_h
            line += f" Measured throughput: {rate:.0f} evaluations per hour of wall clock"
            if total > len(stamps):
                line += (f"; the remaining {total - len(stamps)} would take about "
                         f"{(total - len(stamps)) / rate:.0f} h at that rate (fewer if the "
                         "GA asks for designs already in the store).")
            else:
                line += "."
        lines.append(line)
    return lines
